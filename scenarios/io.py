"""Reading and writing scenes: our JSON format and the authors' plain-text files.

The JSON format is documented in ``docs/scenarios.md``. In short::

    {"format": "polamp-scene", "version": 1, "name": "map1", "size": [100, 60],
     "control_period": 10,
     "boxes": [[x, y, theta, length, width], ...],          # centre, full sizes
     "polygons": [[[x, y], [x, y], [x, y], ...], ...],       # optional: simple polygons, any winding
     "tasks": [{"start": [x, y, theta, v, gamma], "goal": [...],
                "npcs": [{"state": [x, y, theta, v, gamma], "controls": [[a, omega], ...]}]}],
     "meta": {...}}

States are rear-axle states. A path ending in ``.gz`` is gzip-compressed. Every problem in
a file raises :class:`SceneError` naming the file, the key (or line) and what is wrong.
"""

from __future__ import annotations

import gzip
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from scenarios.geometry import convex_overlap, inside_map, rects_overlap
from scenarios.kinematics import CarShape, box_corners, footprint, rear_axle_pose
from scenarios.scene import Box, NPCScript, Polygon, Scene, Task

FORMAT = "polamp-scene"
VERSION = 1
SCENE_KEYS = ("format", "version", "name", "size", "control_period", "boxes", "polygons", "tasks",
              "meta")  # polygons and meta are optional; meta is free-form
TASK_KEYS = ("start", "goal", "npcs")
NPC_KEYS = ("state", "controls")


class SceneError(ValueError):
    """A scene file (or scene) is malformed or describes an impossible scene."""

    def __init__(self, source: Any, where: str, problem: str):
        self.source, self.where, self.problem = str(source), where, problem
        super().__init__(f"{source}: {where}: {problem}")

    def __reduce__(self):  # rebuilt from its parts, so it crosses process boundaries (multiprocessing)
        return type(self), (self.source, self.where, self.problem)


# ---------------------------------------------------------------- our JSON format

def write(scene: Scene, path: str | Path) -> None:
    """Write ``scene`` as JSON (gzip-compressed if ``path`` ends in ``.gz``)."""
    path = Path(path)
    text = json.dumps(scene_to_dict(scene), separators=(",", ":"))
    if path.suffix == ".gz":
        with gzip.open(path, "wt", encoding="utf-8", compresslevel=9) as f:
            f.write(text)
    else:
        path.write_text(text, encoding="utf-8")


def read(path: str | Path, validate: bool = True, shape: CarShape = CarShape()) -> Scene:
    """Read a scene file; with ``validate`` also check its geometry (see :func:`validate`)."""
    path = Path(path)
    try:
        if path.suffix == ".gz":
            with gzip.open(path, "rt", encoding="utf-8") as f:
                text = f.read()
        else:
            text = path.read_text(encoding="utf-8")
    except (OSError, EOFError, UnicodeDecodeError) as exc:  # gzip errors are OSError / EOFError
        raise SceneError(path, "file", f"cannot read: {exc}") from exc
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise SceneError(path, f"line {exc.lineno} column {exc.colno}", f"not valid JSON ({exc.msg})") from exc
    except RecursionError as exc:  # the parser recurses once per nesting level; no scene nests deeply
        raise SceneError(path, "file",
                         "nested too deeply to be a scene (arrays or objects inside one another)") from exc
    scene = scene_from_dict(data, path)
    if validate:
        check_scene(scene, path, shape)
    return scene


def scene_to_dict(scene: Scene) -> dict:
    """The JSON-ready form of a scene (plain lists and numbers)."""
    def task(t: Task) -> dict:
        out = {"start": t.start.tolist(), "goal": t.goal.tolist()}
        if t.npcs:
            out["npcs"] = [{"state": n.state.tolist(), "controls": n.controls.tolist()} for n in t.npcs]
        return out
    out = {"format": FORMAT, "version": VERSION, "name": scene.name, "size": list(scene.size),
           "control_period": scene.control_period, "boxes": [b.as_array().tolist() for b in scene.boxes]}
    if scene.polygons:  # only when there are any: a boxes-only scene writes as it always did
        out["polygons"] = [p.points.tolist() for p in scene.polygons]
    return {**out, "tasks": [task(t) for t in scene.tasks], "meta": scene.meta}


def _get(obj: Any, key: str, where: str, source: Any, kind: type | tuple) -> Any:
    if not isinstance(obj, dict):
        raise SceneError(source, where or "top level", f"expected an object, got {type(obj).__name__}")
    if key not in obj:
        raise SceneError(source, _join(where, key), "missing field")
    value = obj[key]
    if not isinstance(value, kind) or isinstance(value, bool):
        names = kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind)
        raise SceneError(source, _join(where, key), f"expected {names}, got {type(value).__name__}")
    return value


def _known_keys(obj: dict, known: tuple[str, ...], where: str, source: Any) -> None:
    """A key the reader does not know is an error: a typo (``npc`` for ``npcs``) would
    otherwise drop its value without a word."""
    for key in obj:
        if key not in known:
            raise SceneError(source, where or "top level",
                             f"unknown key {key!r}; known keys: {', '.join(sorted(known))}")


def _join(where: str, key: str | int) -> str:
    return f"{where}[{key}]" if isinstance(key, int) else (f"{where}.{key}" if where else key)


def _numbers(value: Any, length: int | None, where: str, source: Any) -> list[float]:
    if not isinstance(value, list) or (length is not None and len(value) != length):
        want = f"a list of {length} numbers" if length else "a list of numbers"
        got = f"{len(value)} items" if isinstance(value, list) else type(value).__name__
        raise SceneError(source, where, f"expected {want}, got {got}")
    for i, v in enumerate(value):
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
            raise SceneError(source, _join(where, i), f"expected a finite number, got {v!r}")
    return [float(v) for v in value]


def scene_from_dict(data: Any, source: Any = "<scene>") -> Scene:
    """Build a Scene from parsed JSON, checking every field's presence, type and length."""
    if not isinstance(data, dict):
        raise SceneError(source, "top level", f"expected an object, got {type(data).__name__}")
    if data.get("format") != FORMAT:
        raise SceneError(source, "format", f"expected {FORMAT!r}, got {data.get('format')!r}")
    if data.get("version") != VERSION:
        raise SceneError(source, "version",
                         f"unsupported version {data.get('version')!r} (this reader knows {VERSION})")
    _known_keys(data, SCENE_KEYS, "", source)
    name = _get(data, "name", "", source, str)
    size = _numbers(_get(data, "size", "", source, list), 2, "size", source)
    if min(size) <= 0:
        raise SceneError(source, "size", f"width and height must be positive, got {size}")
    period = _get(data, "control_period", "", source, int)
    if period < 1:
        raise SceneError(source, "control_period", f"must be >= 1, got {period}")
    boxes = []
    for i, raw in enumerate(_get(data, "boxes", "", source, list)):
        x, y, theta, length, width = _numbers(raw, 5, f"boxes[{i}]", source)
        if length <= 0 or width <= 0:
            raise SceneError(source, f"boxes[{i}]", f"length and width must be positive, got {length}, {width}")
        boxes.append(Box(x, y, theta, length, width))
    polygons = []
    for i, raw in enumerate(_get(data, "polygons", "", source, list) if "polygons" in data else []):
        where = f"polygons[{i}]"
        if not isinstance(raw, list):
            raise SceneError(source, where, f"expected a list of [x, y] points, got {type(raw).__name__}")
        points = [_numbers(pt, 2, f"{where}[{k}]", source) for k, pt in enumerate(raw)]
        try:
            polygons.append(Polygon(np.array(points, dtype=np.float64).reshape(-1, 2)))
        except ValueError as exc:
            raise SceneError(source, where, str(exc)) from exc
    tasks = []
    for i, raw in enumerate(_get(data, "tasks", "", source, list)):
        where = f"tasks[{i}]"
        if isinstance(raw, dict):
            _known_keys(raw, TASK_KEYS, where, source)
        start = _numbers(_get(raw, "start", where, source, list), 5, f"{where}.start", source)
        goal = _numbers(_get(raw, "goal", where, source, list), 5, f"{where}.goal", source)
        npcs = []
        for j, npc in enumerate(raw.get("npcs", [])) if isinstance(raw.get("npcs", []), list) else ():
            w = f"{where}.npcs[{j}]"
            if isinstance(npc, dict):
                _known_keys(npc, NPC_KEYS, w, source)
            state = _numbers(_get(npc, "state", w, source, list), 5, f"{w}.state", source)
            rows = _get(npc, "controls", w, source, list)
            controls = [_numbers(row, 2, f"{w}.controls[{k}]", source) for k, row in enumerate(rows)]
            npcs.append(NPCScript(state, np.array(controls, dtype=np.float64).reshape(-1, 2)))
        if not isinstance(raw.get("npcs", []), list):
            raise SceneError(source, f"{where}.npcs", f"expected list, got {type(raw['npcs']).__name__}")
        tasks.append(Task(start, goal, tuple(npcs)))
    meta = data.get("meta", {})
    if not isinstance(meta, dict):
        raise SceneError(source, "meta", f"expected an object, got {type(meta).__name__}")
    return Scene(name, (size[0], size[1]), tuple(boxes), tuple(tasks), period, meta, tuple(polygons))


# ---------------------------------------------------------------- geometric checks

def task_problems(scene: Scene, index: int, shape: CarShape = CarShape()) -> list[tuple[str, str]]:
    """``(key, problem)`` pairs for what is wrong with task ``index`` of ``scene``; empty if valid.

    Start and goal must lie inside the map and off every box and polygon; each NPC must start
    inside the map, off every box and polygon, off the robot's start and goal and off every other NPC.
    """
    task = scene.tasks[index]
    boxes = scene.box_array()
    box_c = box_corners(boxes[:, 0], boxes[:, 1], boxes[:, 2], boxes[:, 3], boxes[:, 4])
    where = f"tasks[{index}]"
    problems = []
    robot = {"start": footprint(task.start, shape), "goal": footprint(task.goal, shape)}
    for key, car in robot.items():
        if not inside_map(car, scene.size):
            problems.append((f"{where}.{key}", f"car at {_pose(getattr(task, key))} leaves the map {scene.size}"))
        hit = np.flatnonzero(rects_overlap(car[None], box_c)) if len(box_c) else []
        if len(hit):
            problems.append((f"{where}.{key}", f"car at {_pose(getattr(task, key))} overlaps box {int(hit[0])}"))
        poly = _polygon_hit(scene, car)
        if poly is not None:
            problems.append((f"{where}.{key}", f"car at {_pose(getattr(task, key))} overlaps polygon {poly}"))
    if task.npcs:
        npcs = footprint(np.array([n.state for n in task.npcs]), shape)
        for j, car in enumerate(npcs):
            w = f"{where}.npcs[{j}].state"
            if not inside_map(car, scene.size):
                problems.append((w, f"NPC at {_pose(task.npcs[j].state)} leaves the map {scene.size}"))
            hit = np.flatnonzero(rects_overlap(car[None], box_c)) if len(box_c) else []
            if len(hit):
                problems.append((w, f"NPC at {_pose(task.npcs[j].state)} overlaps box {int(hit[0])}"))
            poly = _polygon_hit(scene, car)
            if poly is not None:
                problems.append((w, f"NPC at {_pose(task.npcs[j].state)} overlaps polygon {poly}"))
            for key, rc in robot.items():
                if rects_overlap(car, rc):
                    problems.append((w, f"NPC at {_pose(task.npcs[j].state)} overlaps the robot's {key}"))
            others = np.flatnonzero(rects_overlap(car[None], npcs[:j])) if j else []
            if len(others):
                problems.append((w, f"NPC start overlaps the start of NPC {int(others[0])}"))
    return problems


def _polygon_hit(scene: Scene, corners: np.ndarray) -> int | None:
    """The index of the first of ``scene``'s polygons the rectangle ``corners`` (4, 2) overlaps."""
    for i, polygon in enumerate(scene.polygons):
        if any(convex_overlap(corners, part) for part in polygon.parts):
            return i
    return None


def check_scene(scene: Scene, source: Any = None, shape: CarShape = CarShape()) -> None:
    """Raise :class:`SceneError` for the first invalid task of ``scene``."""
    for i in range(len(scene.tasks)):
        problems = task_problems(scene, i, shape)
        if problems:
            key, problem = problems[0]
            raise SceneError(source if source is not None else scene.name, key, problem)


def _pose(state: np.ndarray) -> str:
    return f"({state[0]:.2f}, {state[1]:.2f}, {state[2]:.3f})"


# ---------------------------------------------------------------- the authors' text files

def _text_rows(path: Path, widths: tuple[int, ...]) -> list[list[float]]:
    """Rows of numbers of an authors' file: a count line, then that many rows."""
    try:
        lines = Path(path).read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(path, "file", f"cannot read: {exc}") from exc
    if not lines or not lines[0].strip():
        raise SceneError(path, "line 1", "empty file: expected the number of rows")
    try:
        count = int(lines[0].split()[0])
    except ValueError as exc:
        raise SceneError(path, "line 1", f"expected the number of rows, got {lines[0].strip()!r}") from exc
    rows = []
    for n, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        try:
            values = [float(v) for v in line.split()]
        except ValueError as exc:
            raise SceneError(path, f"line {n}", f"not a number ({exc})") from exc
        if len(values) not in widths:
            raise SceneError(path, f"line {n}", f"expected {' or '.join(map(str, widths))} numbers, got {len(values)}")
        if not all(math.isfinite(v) for v in values):
            raise SceneError(path, f"line {n}", "numbers must be finite")
        rows.append(values)
    if len(rows) != count:
        raise SceneError(path, f"line {len(lines)}", f"file announces {count} rows but holds {len(rows)} (truncated?)")
    return rows


def read_authors_boxes(path: str | Path) -> tuple[Box, ...]:
    """Boxes of an ``obstacle_map*.txt`` / ``obstacles.txt`` file (``x y theta half_width half_length``)."""
    boxes = []
    for n, (x, y, theta, half_width, half_length) in enumerate(_text_rows(Path(path), (5,)), start=2):
        if half_width <= 0 or half_length <= 0:
            raise SceneError(path, f"line {n}", f"half sizes must be positive, got {half_width}, {half_length}")
        boxes.append(Box(x, y, theta, 2.0 * half_length, 2.0 * half_width))
    return tuple(boxes)


def _from_center(values: list[float], shape: CarShape) -> np.ndarray:
    """A rear-axle state from an authors' body-centre state ``x y theta v gamma``."""
    return np.concatenate([rear_axle_pose(np.array(values[:3]), shape), values[3:5]])


def read_authors_tasks(path: str | Path,
                       shape: CarShape = CarShape()) -> list[tuple[np.ndarray, np.ndarray, np.ndarray | None]]:
    """``(start, goal, obstacle)`` rear-axle states of a ``*_map*.txt`` / ``tasks.txt`` file.

    The authors' poses name the body centre (see the reference README); ``obstacle`` is the
    moving car's initial state in the ``dyn_*`` files and None elsewhere.
    """
    out = []
    for values in _text_rows(Path(path), (10, 15)):
        start, goal = _from_center(values[0:5], shape), _from_center(values[5:10], shape)
        obstacle = _from_center(values[10:15], shape) if len(values) == 15 else None
        out.append((start, goal, obstacle))
    return out
