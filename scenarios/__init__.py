"""Maps, task sets and moving-car scripts of POLAMP, as data. Imports nothing of ours.

The paper: B. Angulo, A. Panov and K. Yakovlev, "Policy Optimization to Learn Adaptive
Motion Primitives in Path Planning With Dynamic Obstacles", IEEE Robotics and Automation
Letters, 2023.

``load(name)`` gives a shipped scene, ``available()`` lists the names; ``io`` reads and
writes scene files; ``generators`` makes new tasks, NPC scripts and parking lots; ``lots``
makes lots with stalls and their four kinds of tasks (``lot-stalls`` is one).
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

from scenarios.io import SceneError, read, write
from scenarios.kinematics import CarShape, VehicleLimits
from scenarios.scene import Box, NPCScript, Scene, Task

__all__ = ["Box", "CarShape", "NPCScript", "Scene", "SceneError", "Task", "VehicleLimits",
           "available", "load", "read", "source", "write"]

DATA = Path(__file__).parent / "data"
NPC_COUNTS = tuple(range(0, 71, 10))
_DYNAMIC = re.compile(r"(map[23])-dyn-(\d+)")
_FRAGMENT = re.compile(r"fragment(\d+)")


def _files() -> dict[str, Path]:
    return {p.name.split(".json")[0]: p for p in sorted(DATA.glob("*.json*"))}


def available() -> list[str]:
    """Names :func:`load` accepts: the shipped files, plus ``fragmentK`` (the map alone) and
    ``map2-dyn-N`` / ``map3-dyn-N`` for N in 0, 10, ..., 70 (the first N NPCs of each set)."""
    names = set(_files())
    names |= {f"fragment{m.group(1)}" for n in names if (m := re.fullmatch(r"fragment(\d+)-val", n))}
    names |= {f"{n[:-4]}-dyn-{k}" for n in names if n in ("map2-dyn", "map3-dyn") for k in NPC_COUNTS}
    return sorted(names, key=lambda n: [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", n)])


def source(name: str) -> Path:
    """The shipped file a scene name is read from (``map2-dyn-30`` from ``map2-dyn.json.gz``,
    ``fragment3`` from ``fragment3-val.json``): its bytes are the scene's version."""
    files = _files()
    if name in files:
        return files[name]
    if (m := _DYNAMIC.fullmatch(name)) and int(m.group(2)) in NPC_COUNTS and f"{m.group(1)}-dyn" in files:
        return files[f"{m.group(1)}-dyn"]
    if _FRAGMENT.fullmatch(name) and f"{name}-val" in files:
        return files[f"{name}-val"]
    raise KeyError(f"no shipped scene {name!r}; available: {', '.join(available())}")


def load(name: str) -> Scene:
    """A shipped scene by name (see :func:`available` and docs/scenarios.md)."""
    files = _files()
    if name in files:
        return read(files[name])
    if (m := _DYNAMIC.fullmatch(name)) and int(m.group(2)) in NPC_COUNTS and f"{m.group(1)}-dyn" in files:
        full, count = read(files[f"{m.group(1)}-dyn"]), int(m.group(2))
        tasks = tuple(Task(t.start, t.goal, t.npcs[:count]) for t in full.tasks)
        return dataclasses.replace(full, name=name, tasks=tasks, meta={**full.meta, "npcs_per_task": count})
    if (m := _FRAGMENT.fullmatch(name)) and f"{name}-val" in files:
        val = read(files[f"{name}-val"])
        return dataclasses.replace(val, name=name, tasks=(), meta={"source": val.meta.get("source", "")})
    raise KeyError(f"no shipped scene {name!r}; available: {', '.join(available())}")
