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
import re
from pathlib import Path
from typing import Any

import numpy as np
import shapely

from scenarios.geometry import convex_overlap, corners_of, inside_map, rects_overlap
from scenarios.kinematics import CarShape, VehicleLimits, box_corners, footprint, rear_axle_pose
from scenarios.polygons import AREA_TOL
from scenarios.scene import MAX_CONTROL_PERIOD, MAX_MAP_SIDE, Box, NPCScript, Polygon, Scene, Task

FORMAT = "polamp-scene"
VERSION = 1
SCENE_KEYS = ("format", "version", "name", "size", "control_period", "boxes", "polygons", "tasks",
              "meta")  # polygons and meta are optional; meta is free-form
TASK_KEYS = ("start", "goal", "npcs")
NPC_KEYS = ("state", "controls")

# What a file may hold, checked before anything is built from it (docs/scene-format.md, "Limits");
# MAX_MAP_SIDE and MAX_CONTROL_PERIOD are the Scene's own (scenarios.scene).
MAX_FILE_BYTES = 32 * 2**20  # the JSON text, after gunzip (the largest shipped scene holds 1.6 MB)
MAX_NUMBER = 1e6             # the magnitude of any number in the scene's fields (m, rad, m/s, ...)
MAX_INT_DIGITS = 100         # digits of an integer anywhere in the file, meta included
MAX_BOXES = 100_000
MAX_POLYGONS = 10_000
MAX_POLYGON_POINTS = 100_000  # all polygons' points together
MAX_TASKS = 100_000
MAX_NPCS = 1_000             # moving cars of one task
MAX_CONTROL_ROWS = 100_000   # rows of one NPC's script

class SceneError(ValueError):
    """A scene file (or scene) is malformed or describes an impossible scene."""

    def __init__(self, source: Any, where: str, problem: str):
        self.source, self.where, self.problem = str(source), where, problem
        super().__init__(f"{source}: {where}: {problem}")

    def __reduce__(self):  # rebuilt from its parts, so it crosses process boundaries (multiprocessing)
        return type(self), (self.source, self.where, self.problem)


# ---------------------------------------------------------------- our JSON format

def write(scene: Scene, path: str | Path) -> None:
    """Write ``scene`` as JSON (gzip-compressed if ``path`` ends in ``.gz``); a value JSON cannot
    hold (NaN, infinity, an object of another type, in ``meta`` say) is a :class:`SceneError`
    naming its key, and nothing is written."""
    path = Path(path)
    data = scene_to_dict(scene)
    bad = _unwritable(data["meta"], "meta")  # the rest is numbers the Scene checked
    if bad:
        raise SceneError(path, *bad)
    try:
        text = json.dumps(data, separators=(",", ":"), allow_nan=False)
    except (ValueError, TypeError, RecursionError) as exc:
        where, problem = _unwritable(data) or ("file", f"cannot be written as JSON: {exc}")
        raise SceneError(path, where, problem) from exc
    try:
        if path.suffix == ".gz":
            with gzip.open(path, "wt", encoding="utf-8", compresslevel=9) as f:
                f.write(text)
        else:
            path.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise SceneError(path, "file", f"cannot write: {exc}") from exc


def read(path: str | Path, validate: bool = True, shape: CarShape = CarShape(),
         limits: VehicleLimits = VehicleLimits()) -> Scene:
    """Read a scene file; with ``validate`` also check its tasks against the car (its ``shape``
    and ``limits``: pass ``VehicleLimits(v_min=...)`` for a scene whose cars back up), see
    :func:`task_problems`."""
    path = Path(path)
    text = _read_text(path)
    hooks = _Hooks()
    try:
        data = json.loads(text, object_pairs_hook=hooks.object, parse_int=hooks.integer,
                          parse_constant=hooks.constant)
    except json.JSONDecodeError as exc:
        raise SceneError(path, f"line {exc.lineno} column {exc.colno}", f"not valid JSON ({exc.msg})") from exc
    except RecursionError as exc:  # the parser recurses once per nesting level; no scene nests deeply
        raise SceneError(path, "file",
                         "nested too deeply to be a scene (arrays or objects inside one another)") from exc
    if hooks.suspect or _LARGE.search(text):  # only then is every value looked at
        if isinstance(data, dict):
            _known_keys(data, SCENE_KEYS, "", path)  # an unknown key's name before what it holds
        _check_values(data, path)
    scene = scene_from_dict(data, path)
    if validate:
        check_scene(scene, path, shape, limits)
    return scene


def _read_text(path: Path) -> str:
    """The file's text, refused beyond MAX_FILE_BYTES before more is read (a gzip bomb too)."""
    try:
        if path.suffix == ".gz":
            with gzip.open(path, "rb") as f:
                raw = f.read(MAX_FILE_BYTES + 1)
        else:
            with open(path, "rb") as f:
                raw = f.read(MAX_FILE_BYTES + 1)
        if len(raw) > MAX_FILE_BYTES:
            raise SceneError(path, "file", f"holds more than {MAX_FILE_BYTES} bytes of JSON (io.MAX_FILE_BYTES): "
                                           "too large to be a scene")
        return raw.decode("utf-8")
    except (OSError, EOFError, UnicodeDecodeError) as exc:  # gzip errors are OSError / EOFError
        raise SceneError(path, "file", f"cannot read: {exc}") from exc


_LARGE = re.compile(r"[eE]\+?\d{3}|\d{300}")  # a float literal that may overflow to infinity


class _Repeated(dict):
    """A parsed JSON object that repeated a key (``json`` keeps only its last value)."""

    def __init__(self, pairs: list, key: str):
        super().__init__(pairs)
        self.repeated = key


class _TooLong:
    """An integer literal of more than MAX_INT_DIGITS digits, not converted."""

    def __init__(self, digits: int):
        self.digits = digits


class _Hooks:
    """The parser's hooks: they mark what cannot be a scene's value, for :func:`_check_values`
    to name with its key; ``suspect`` says one was met."""

    def __init__(self) -> None:
        self.suspect = False

    def object(self, pairs: list) -> dict:
        obj = dict(pairs)
        if len(obj) == len(pairs):
            return obj
        self.suspect = True
        seen: set = set()
        return _Repeated(pairs, next(k for k, _ in pairs if k in seen or seen.add(k)))

    def integer(self, text: str) -> int | _TooLong:
        if len(text.lstrip("-")) > MAX_INT_DIGITS:
            self.suspect = True
            return _TooLong(len(text.lstrip("-")))
        return int(text)

    def constant(self, text: str) -> float:
        self.suspect = True
        return float(text)


def _check_values(data: Any, source: Any, where: str = "") -> None:
    """Raise SceneError for the first repeated key, overlong integer or non-finite number of the
    parsed ``data`` (at key ``where``), in the order of the file, naming its key (iterative: no
    recursion limit)."""
    stack = [(where, data)]
    while stack:
        where, value = stack.pop()
        if isinstance(value, _Repeated):
            raise SceneError(source, _join(where, value.repeated),
                             "the key appears twice in one object (JSON would keep only the last value)")
        if isinstance(value, _TooLong) or (isinstance(value, int) and abs(value) >= 10**MAX_INT_DIGITS):
            digits = value.digits if isinstance(value, _TooLong) else _digits(value)
            raise SceneError(source, where or "top level",
                             f"an integer of {digits} digits (at most {MAX_INT_DIGITS}, io.MAX_INT_DIGITS)")
        if isinstance(value, float) and not math.isfinite(value):
            raise SceneError(source, where or "top level", f"expected a finite number, got {value!r}")
        if isinstance(value, dict):
            stack.extend((_join(where, k), v) for k, v in reversed(value.items()))
        elif isinstance(value, list):
            stack.extend((_join(where, i), v) for i, v in reversed(list(enumerate(value))))


def _unwritable(data: Any, where: str = "") -> tuple[str, str] | None:
    """``(key, problem)`` for the first value of ``data`` (at key ``where``) that JSON cannot
    hold, or that :func:`read` would refuse, or None."""
    stack, open_ = [(where, data, False)], set()
    while stack:
        where, value, leaving = stack.pop()
        if leaving:
            open_.discard(id(value))
            continue
        if isinstance(value, float) and not math.isfinite(value):
            return where, f"{value!r} is not a finite number (JSON has no NaN or infinity)"
        if isinstance(value, int) and abs(value) >= 10 ** MAX_INT_DIGITS:
            return where, f"an integer of more than {MAX_INT_DIGITS} digits (io.MAX_INT_DIGITS)"
        if isinstance(value, (dict, list, tuple)):
            if id(value) in open_:
                return where, "holds itself (a circular reference)"
            open_.add(id(value))
            stack.append((where, value, True))
            items = value.items() if isinstance(value, dict) else enumerate(value)
            for key, item in reversed(list(items)):
                if isinstance(value, dict) and not isinstance(key, str):
                    return where, f"a key that is not a string: {key!r}"
                stack.append((_join(where, key), item, False))
        elif not (value is None or isinstance(value, (str, int, float))):
            return where, f"a {type(value).__name__} cannot be written as JSON ({value!r:.60})"
    return None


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
    if isinstance(key, int):
        return f"{where}[{key}]"
    if not _NAME.fullmatch(key):  # a key such as "" or "a.b" would make the path ambiguous
        return f"{where}[{key!r:.40}]"
    return f"{where}.{key}" if where else key


_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _numbers(value: Any, length: int | None, where: str, source: Any) -> list[float]:
    if not isinstance(value, list) or (length is not None and len(value) != length):
        want = f"a list of {length} numbers" if length else "a list of numbers"
        got = f"{len(value)} items" if isinstance(value, list) else type(value).__name__
        raise SceneError(source, where, f"expected {want}, got {got}")
    for i, v in enumerate(value):
        if not isinstance(v, (int, float)) or isinstance(v, bool) or (isinstance(v, float) and not math.isfinite(v)):
            raise SceneError(source, _join(where, i), f"expected a finite number, got {_short(v)}")
        if not -MAX_NUMBER <= v <= MAX_NUMBER:  # ints compared exactly: 10**400 is no float
            raise SceneError(source, _join(where, i),
                             f"{_short(v)} is beyond {MAX_NUMBER:g} in magnitude (io.MAX_NUMBER)")
    return [float(v) for v in value]


def _short(value: Any) -> str:
    """``value`` for a message: long integers by their digits, anything else cut at 60 characters."""
    if isinstance(value, int) and abs(value) >= 10**30:
        return f"an integer of {_digits(value)} digits"
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _digits(value: int) -> int:
    """How many decimal digits ``value`` has (str() refuses more than 4,300 of them)."""
    bits = abs(value).bit_length()
    return len(str(abs(value))) if bits < 14_000 else int(bits * math.log10(2)) + 1


def _count(items: list, most: int, where: str, source: Any, what: str, name: str) -> list:
    if len(items) > most:
        raise SceneError(source, where, f"{len(items)} {what}: at most {most} (io.{name})")
    return items


def scene_from_dict(data: Any, source: Any = "<scene>") -> Scene:
    """Build a Scene from parsed JSON, checking every field's presence, type, length and range
    (see the module's limits) before building anything from it; boxes and polygons must reach
    into the map."""
    if not isinstance(data, dict):
        raise SceneError(source, "top level", f"expected an object, got {type(data).__name__}")
    if data.get("format") != FORMAT:
        raise SceneError(source, "format", f"expected {FORMAT!r}, got {_short(data.get('format'))}")
    version = data.get("version")
    if not (isinstance(version, int) and not isinstance(version, bool) and version == VERSION):
        raise SceneError(source, "version", f"unsupported version {_short(version)} (this reader knows {VERSION})")
    _known_keys(data, SCENE_KEYS, "", source)
    name = _get(data, "name", "", source, str)
    size = _numbers(_get(data, "size", "", source, list), 2, "size", source)
    if min(size) <= 0:
        raise SceneError(source, "size", f"width and height must be positive, got {size}")
    if max(size) > MAX_MAP_SIDE:
        raise SceneError(source, "size", f"a map side is at most {MAX_MAP_SIDE:g} m (scenarios.scene.MAX_MAP_SIDE), "
                                         f"got {size}")
    period = _get(data, "control_period", "", source, int)
    if not 1 <= period <= MAX_CONTROL_PERIOD:
        raise SceneError(source, "control_period", f"must lie in [1, {MAX_CONTROL_PERIOD}] "
                                                   f"(scenarios.scene.MAX_CONTROL_PERIOD), got {_short(period)}")
    boxes = []
    for i, raw in enumerate(_count(_get(data, "boxes", "", source, list), MAX_BOXES, "boxes", source, "boxes",
                                   "MAX_BOXES")):
        x, y, theta, length, width = _numbers(raw, 5, f"boxes[{i}]", source)
        if length <= 0 or width <= 0:
            raise SceneError(source, f"boxes[{i}]", f"length and width must be positive, got {length}, {width}")
        boxes.append(Box(x, y, theta, length, width))
    _boxes_reach_the_map(boxes, size, source)
    polygons = _polygons(data, size, source) if "polygons" in data else []
    tasks = []
    for i, raw in enumerate(_count(_get(data, "tasks", "", source, list), MAX_TASKS, "tasks", source, "tasks",
                                   "MAX_TASKS")):
        where = f"tasks[{i}]"
        if isinstance(raw, dict):
            _known_keys(raw, TASK_KEYS, where, source)
        start = _numbers(_get(raw, "start", where, source, list), 5, f"{where}.start", source)
        goal = _numbers(_get(raw, "goal", where, source, list), 5, f"{where}.goal", source)
        npcs = []
        for j, npc in enumerate(_count(_get(raw, "npcs", where, source, list), MAX_NPCS, f"{where}.npcs", source,
                                       "NPCs", "MAX_NPCS") if "npcs" in raw else []):
            w = f"{where}.npcs[{j}]"
            if isinstance(npc, dict):
                _known_keys(npc, NPC_KEYS, w, source)
            state = _numbers(_get(npc, "state", w, source, list), 5, f"{w}.state", source)
            rows = _count(_get(npc, "controls", w, source, list), MAX_CONTROL_ROWS, f"{w}.controls", source,
                          "control rows", "MAX_CONTROL_ROWS")
            controls = [_numbers(row, 2, f"{w}.controls[{k}]", source) for k, row in enumerate(rows)]
            npcs.append(NPCScript(state, np.array(controls, dtype=np.float64).reshape(-1, 2)))
        tasks.append(Task(start, goal, tuple(npcs)))
    meta = data.get("meta", {})
    if not isinstance(meta, dict):
        raise SceneError(source, "meta", f"expected an object, got {type(meta).__name__}")
    _check_values(meta, source, "meta")
    return Scene(name, (size[0], size[1]), tuple(boxes), tuple(tasks), period, meta, tuple(polygons))


def _boxes_reach_the_map(boxes: list[Box], size: list[float], source: Any) -> None:
    """A box wholly outside the map (touching its edge at most) is a mistake, never an obstacle."""
    if not boxes:
        return
    w, h = size
    inside = rects_overlap(corners_of(boxes), np.array([[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]]))
    for i in np.flatnonzero(~inside)[:1]:
        b = boxes[i]
        raise SceneError(source, f"boxes[{i}]", f"the box at ({b.x:g}, {b.y:g}) of {b.length:g} x {b.width:g} m lies "
                                                f"wholly outside the map [0, {w:g}] x [0, {h:g}]")


def _polygons(data: dict, size: list[float], source: Any) -> list[Polygon]:
    """The file's polygons, each checked and split (``scenarios.polygons``), and each reaching
    into the map."""
    raws = _count(_get(data, "polygons", "", source, list), MAX_POLYGONS, "polygons", source, "polygons",
                  "MAX_POLYGONS")
    total = sum(len(raw) for raw in raws if isinstance(raw, list))
    if total > MAX_POLYGON_POINTS:
        raise SceneError(source, "polygons", f"{total} points in all: at most {MAX_POLYGON_POINTS} "
                                             "(io.MAX_POLYGON_POINTS)")
    area = shapely.box(0.0, 0.0, *size)
    polygons = []
    for i, raw in enumerate(raws):
        where = f"polygons[{i}]"
        if not isinstance(raw, list):
            raise SceneError(source, where, f"expected a list of [x, y] points, got {type(raw).__name__}")
        points = [_numbers(pt, 2, f"{where}[{k}]", source) for k, pt in enumerate(raw)]
        try:
            polygon = Polygon(np.array(points, dtype=np.float64).reshape(-1, 2))
        except ValueError as exc:
            raise SceneError(source, where, str(exc)) from exc
        if shapely.Polygon(polygon.points).intersection(area).area <= AREA_TOL:
            lo, hi = polygon.points.min(0), polygon.points.max(0)
            raise SceneError(source, where, f"the polygon within [{lo[0]:g}, {hi[0]:g}] x [{lo[1]:g}, {hi[1]:g}] lies "
                                            f"wholly outside the map [0, {size[0]:g}] x [0, {size[1]:g}]")
        polygons.append(polygon)
    return polygons


# ---------------------------------------------------------------- geometric checks

def task_problems(scene: Scene, index: int, shape: CarShape = CarShape(),
                  limits: VehicleLimits = VehicleLimits()) -> list[tuple[str, str]]:
    """``(key, problem)`` pairs for what is wrong with task ``index`` of ``scene``; empty if valid.

    Start and goal must lie inside the map and off every box and polygon; each NPC must start
    inside the map, off every box and polygon, off the robot's start and goal and off every other NPC.
    Every state's speed must lie in [v_min, v_max] of ``limits`` and its steering angle within
    gamma_max (as the env config refuses them).
    """
    task = scene.tasks[index]
    boxes = scene.box_array()
    box_c = box_corners(boxes[:, 0], boxes[:, 1], boxes[:, 2], boxes[:, 3], boxes[:, 4])
    where = f"tasks[{index}]"
    problems = []
    robot = {"start": footprint(task.start, shape), "goal": footprint(task.goal, shape)}
    for key, car in robot.items():
        problems += _motion_problems(f"{where}.{key}", getattr(task, key), limits)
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
            problems += _motion_problems(w, task.npcs[j].state, limits)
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


def _motion_problems(key: str, state: np.ndarray, limits: VehicleLimits) -> list[tuple[str, str]]:
    """A state's speed and steering angle against the car's limits, worded as the env config's."""
    v, gamma = float(state[3]), float(state[4])
    out = []
    if not limits.v_min <= v <= limits.v_max:
        hint = " (for a scene whose cars back up, pass limits=VehicleLimits(v_min=...))" if v < 0 else ""
        out.append((key, f"v {v:g} is outside [v_min, v_max] = [{limits.v_min:g}, {limits.v_max:g}]{hint}"))
    if not abs(gamma) <= limits.gamma_max:
        out.append((key, f"gamma {gamma:g} is beyond gamma_max = {limits.gamma_max:.4g} (limits.gamma_max)"))
    return out


def _polygon_hit(scene: Scene, corners: np.ndarray) -> int | None:
    """The index of the first of ``scene``'s polygons the rectangle ``corners`` (4, 2) overlaps;
    only parts whose boxes overlap the rectangle's are tested (the others are apart)."""
    lo, hi = corners.min(0), corners.max(0)
    for i, polygon in enumerate(scene.polygons):
        b = polygon.bounds
        near = np.flatnonzero((b[:, 0] < hi[0]) & (b[:, 2] > lo[0]) & (b[:, 1] < hi[1]) & (b[:, 3] > lo[1]))
        if any(convex_overlap(corners, polygon.parts[k]) for k in near):
            return i
    return None


def check_scene(scene: Scene, source: Any = None, shape: CarShape = CarShape(),
                limits: VehicleLimits = VehicleLimits()) -> None:
    """Raise :class:`SceneError` for the first invalid task of ``scene`` (see :func:`task_problems`).

    Every car of every task is screened at once (spatial indexes find the boxes, polygon parts
    and other cars near each, so a large scene takes O(n log n)); the first task screened out is
    then described by :func:`task_problems`."""
    for i in _suspect_tasks(scene, shape, limits):
        problems = task_problems(scene, i, shape, limits)
        if problems:
            key, problem = problems[0]
            raise SceneError(source if source is not None else scene.name, key, problem)


def _suspect_tasks(scene: Scene, shape: CarShape, limits: VehicleLimits) -> np.ndarray:
    """The tasks :func:`task_problems` has something to say about, in order, by the same tests
    (only pairs whose bounding boxes meet are tested)."""
    states, task, npc = [], [], []
    for i, t in enumerate(scene.tasks):
        states += [t.start, t.goal, *(n.state for n in t.npcs)]
        task += [i] * (2 + len(t.npcs))
        npc += [False, False] + [True] * len(t.npcs)
    if not states:
        return np.zeros(0, dtype=int)
    states, task, npc = np.array(states), np.array(task), np.array(npc)
    cars = footprint(states, shape)
    inside = inside_map(cars, scene.size)
    v, gamma = states[:, 3], states[:, 4]
    bad = ~inside | ~((limits.v_min <= v) & (v <= limits.v_max) & (np.abs(gamma) <= limits.gamma_max))
    lo, hi = cars.min(1), cars.max(1)
    outlines = shapely.polygons(cars)
    if scene.boxes:  # GEOS's exact intersects (touching included) first, then the test with its tolerance
        b = scene.box_array()
        corners = box_corners(b[:, 0], b[:, 1], b[:, 2], b[:, 3], b[:, 4])
        tree = shapely.STRtree(shapely.polygons(corners))
        bad |= _hits(tree, outlines, lambda i, k: rects_overlap(cars[i], corners[k]))
    if scene.polygons:
        parts = [part for polygon in scene.polygons for part in polygon.parts]
        tree = shapely.STRtree([shapely.Polygon(part) for part in parts])
        bad |= _hits(tree, outlines,
                     lambda i, k: np.array([convex_overlap(cars[c], parts[p]) for c, p in zip(i, k)], dtype=bool))
    # cars against cars of their own task: each task's (in the map) moved to its own stretch of x
    ids = np.flatnonzero(inside)
    shift = task[ids] * (scene.size[0] + 10.0)
    boxes = shapely.box(lo[ids, 0] + shift, lo[ids, 1], hi[ids, 0] + shift, hi[ids, 1])

    def meet(i: np.ndarray, k: np.ndarray) -> np.ndarray:
        i, k = ids[i], ids[k]
        out = (i != k) & (task[i] == task[k]) & (npc[i] | npc[k])  # an NPC and the robot, or two NPCs
        out[out] = rects_overlap(cars[i[out]], cars[k[out]])
        return out
    bad[ids] |= _hits(shapely.STRtree(boxes), boxes, meet)
    return np.unique(task[bad])


def _hits(tree: shapely.STRtree, shapes: np.ndarray, test) -> np.ndarray:
    """Which of ``shapes`` intersects an item ``k`` of ``tree`` for which ``test(i, k)`` holds,
    asked a few hundred shapes and tens of thousands of pairs at a time: memory stays bounded
    however many items crowd one place."""
    hit = np.zeros(len(shapes), dtype=bool)
    for start in range(0, len(shapes), 256):
        near, item = tree.query(shapes[start:start + 256], predicate="intersects")
        near += start
        for s in range(0, len(near), 1 << 16):
            i, k = near[s:s + (1 << 16)], item[s:s + (1 << 16)]
            todo = ~hit[i]
            hit[i[todo][test(i[todo], k[todo])]] = True
    return hit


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
