"""Property tests of the scene reader and writer (hypothesis): whatever a file holds, ``scenarios.read``
returns a Scene or raises a SceneError that names where the problem is (a field's path, a line of
bad JSON or the file itself), quickly; never another exception type, never a hang.

The documents are valid scenes, then perturbed: a value swapped for another type, NaN, an
infinity, a huge integer or a deep nesting; a key dropped or added; a box or polygon moved off
the map; a key repeated or the text cut, in the raw JSON."""

import json
import math
import re

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings, strategies as st

from scenarios import io
from scenarios.scene import MAX_MAP_SIDE, Scene

FIELD = re.compile(r"(file|top level|line \d+ column \d+|"
                   r"(format|version|name|size|control_period|boxes|polygons|tasks|meta)([.\[].*)?)")
SETTINGS = settings(max_examples=120, deadline=2000, suppress_health_check=[HealthCheck.too_slow])

coordinate = st.floats(1.0, 39.0)


@st.composite
def scenes(draw) -> dict:
    """A scene document of a 40 x 40 m map (its tasks may overlap its obstacles: then it is refused)."""
    def state():
        return [draw(coordinate), draw(coordinate), draw(st.floats(-4.0, 4.0)), draw(st.floats(0.0, 4.0)),
                draw(st.floats(-0.5, 0.5))]
    boxes = [[draw(coordinate), draw(coordinate), draw(st.floats(-3.0, 3.0)), draw(st.floats(0.5, 6.0)),
              draw(st.floats(0.5, 6.0))] for _ in range(draw(st.integers(0, 3)))]
    polygons = []
    for _ in range(draw(st.integers(0, 2))):
        x, y, r = draw(coordinate), draw(coordinate), draw(st.floats(0.5, 4.0))
        n = draw(st.integers(3, 9))
        polygons.append([[x + r * (1 + k % 2) * math.cos(2 * math.pi * k / n),
                          y + r * (1 + k % 2) * math.sin(2 * math.pi * k / n)] for k in range(n)])
    tasks = []
    for _ in range(draw(st.integers(0, 2))):
        npcs = [{"state": state(), "controls": [[draw(st.floats(-5, 5)), draw(st.floats(-0.3, 0.3))]
                                                for _ in range(draw(st.integers(0, 3)))]}
                for _ in range(draw(st.integers(0, 2)))]
        tasks.append({"start": state(), "goal": state(), **({"npcs": npcs} if npcs else {})})
    data = {"format": "polamp-scene", "version": 1, "name": draw(st.text(max_size=8)), "size": [40.0, 40.0],
            "control_period": draw(st.integers(1, 20)), "boxes": boxes, "tasks": tasks,
            "meta": draw(st.dictionaries(st.text(max_size=4), st.integers(-5, 5) | st.text(max_size=4), max_size=3))}
    if polygons:
        data["polygons"] = polygons
    return data


def paths(value, path=()):
    """Every path into a parsed document, the root's first."""
    yield path
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else ()
    for key, item in items:
        yield from paths(item, (*path, key))


def nested(depth: int):
    value = 0.0
    for _ in range(depth):
        value = [value]
    return value


weird = st.one_of(
    st.none(), st.booleans(), st.text(max_size=5),
    st.integers(), st.integers(min_value=10**20, max_value=10**500), st.sampled_from([10**400, -(10**400), 2**63]),
    st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([math.nan, math.inf, -math.inf, 1e300, 1e5]),
    st.lists(st.floats(-50, 90) | st.integers(-3, 3), max_size=6), st.dictionaries(st.text(max_size=3), st.integers()),
    st.integers(1, 400).map(nested),
)


def replace(data, path, value):
    if not path:
        return value
    target = data
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    return data


@st.composite
def perturbed(draw) -> str:
    """The raw text of a scene document with one to three things wrong (or none)."""
    data = draw(scenes())
    for _ in range(draw(st.integers(0, 3))):
        where = draw(st.sampled_from(list(paths(data))))
        action = draw(st.sampled_from(["replace", "replace", "drop", "add", "off the map"]))
        if action == "replace":
            data = replace(data, where, draw(weird))
        elif action == "drop" and where:
            parent = data
            for key in where[:-1]:
                parent = parent[key]
            del parent[where[-1]]
        elif action == "add":
            target = data
            for key in where:
                target = target[key]
            if isinstance(target, dict):
                target[draw(st.sampled_from(["npc", "extra", "start", "size", "meta"]))] = draw(weird)
            elif isinstance(target, list):
                target.append(draw(weird))
        elif action == "off the map" and isinstance(data, dict):
            shift = draw(st.sampled_from([45.0, -45.0, 1e4, 2e6]))
            for box in data.get("boxes", []) if isinstance(data.get("boxes"), list) else []:
                if isinstance(box, list) and box and isinstance(box[0], float):
                    box[0] += shift
            for polygon in data.get("polygons", []) if isinstance(data.get("polygons"), list) else []:
                for point in polygon if isinstance(polygon, list) else []:
                    if isinstance(point, list) and point and isinstance(point[0], float):
                        point[0] += shift
    text = json.dumps(data)
    edit = draw(st.sampled_from(["none", "none", "repeat", "cut", "nest"]))
    if edit == "repeat" and text.startswith("{") and len(text) > 2:
        key = draw(st.sampled_from(["format", "size", "boxes", "tasks", "meta"]))
        text = '{"%s": %s, ' % (key, json.dumps(draw(weird))) + text[1:]
    elif edit == "repeat":
        text = text.replace('"goal":', '"goal": [1, 1, 0, 0, 0], "goal":', 1)
    elif edit == "cut":
        text = text[:draw(st.integers(0, len(text)))]
    elif edit == "nest":
        depth = draw(st.integers(100, 100_000))
        text = text.replace('"meta":', '"meta": {"deep": %s}, "x":' % ("[" * depth + "]" * depth), 1)
    return text


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("scenes")


def repeats_a_key(text: str) -> bool:
    found = []
    json.loads(text, object_pairs_hook=lambda pairs: found.append(len(dict(pairs)) < len(pairs)) or dict(pairs))
    return any(found)


def check_accepted(scene: Scene, text: str, folder) -> None:
    """What a Scene read from a file must be, checked without our reader: nothing it silently
    accepted that the format refuses, and it writes and reads back as it is."""
    assert not repeats_a_key(text)
    assert all(0 < side <= MAX_MAP_SIDE for side in scene.size)
    area = shapely.box(0, 0, *scene.size)
    for b in scene.boxes:
        c, s = math.cos(b.theta), math.sin(b.theta)
        corners = [(b.x + c * u * b.length / 2 - s * v * b.width / 2, b.y + s * u * b.length / 2 + c * v * b.width / 2)
                   for u, v in ((1, 1), (-1, 1), (-1, -1), (1, -1))]
        assert shapely.Polygon(corners).intersection(area).area > 0
    for polygon in scene.polygons:
        assert shapely.Polygon(polygon.points).intersection(area).area > 0
    for task in scene.tasks:
        for state in (task.start, task.goal, *(n.state for n in task.npcs)):
            assert 0 <= state[3] <= 4.0 and abs(state[4]) <= math.pi / 6
    json.dumps(scene.meta, allow_nan=False)
    io.write(scene, folder / "again.json")
    assert io.scene_to_dict(io.read(folder / "again.json")) == io.scene_to_dict(scene)


def read_or_refuse(folder, text: str, name: str = "s.json"):
    """The Scene (a valid one), or the SceneError; it must name where."""
    path = folder / name
    path.write_text(text, encoding="utf-8")
    try:
        scene = io.read(path)
    except io.SceneError as err:
        assert FIELD.fullmatch(err.where), str(err)
        assert str(path) in str(err) and err.problem
        return err
    check_accepted(scene, text, folder)
    return scene


@SETTINGS
@given(scenes())
def test_valid_documents_read_or_name_a_task(folder, data):
    result = read_or_refuse(folder, json.dumps(data))
    if isinstance(result, io.SceneError):  # only a task's geometry may be wrong in a valid document
        assert result.where.startswith("tasks[") and ("overlaps" in result.problem or "leaves" in result.problem)
    else:
        assert isinstance(result, Scene) and len(result.tasks) == len(data["tasks"])


@SETTINGS
@given(perturbed())
def test_perturbed_documents_read_or_name_the_field(folder, text):
    read_or_refuse(folder, text)


@SETTINGS
@given(perturbed())
def test_the_same_through_gzip(folder, text):
    import gzip

    path = folder / "s.json.gz"
    path.write_bytes(gzip.compress(text.encode("utf-8")))
    try:
        scene = io.read(path)
    except io.SceneError as err:
        assert FIELD.fullmatch(err.where), str(err)
        return
    check_accepted(scene, text, folder)


json_values = st.recursive(
    st.none() | st.booleans() | st.text(max_size=4) | st.integers() | st.floats(allow_nan=True, allow_infinity=True)
    | st.sampled_from([10**400, math.nan]),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=3), inner, max_size=3),
    max_leaves=12,
)


@SETTINGS
@given(st.dictionaries(st.text(max_size=4), json_values, max_size=4))
def test_write_refuses_or_round_trips_any_meta(folder, meta):
    scene = Scene("m", (40.0, 40.0), meta=meta)
    path = folder / "w.json"
    path.unlink(missing_ok=True)
    try:
        io.write(scene, path)
    except io.SceneError as err:
        assert err.where.startswith("meta"), str(err)
        assert not path.exists()
        return
    assert io.read(path).meta == meta


def test_numpy_numbers_in_meta_are_named(folder):
    with pytest.raises(io.SceneError, match=r"meta\.x\[0\]: a float32 cannot be written"):
        io.write(Scene("m", (40.0, 40.0), meta={"x": [np.float32(1.0)]}), folder / "n.json")
