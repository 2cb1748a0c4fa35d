"""Bad scene input, each kind named: a SceneError saying the file, the key and the problem, raised
before anything is built from the value; never another exception, a hang or a silent acceptance.

Reading (``scenarios.read``) and writing (``scenarios.write``); the limits are io's and the
Scene's named constants (docs/scene-format.md, "Limits")."""

import gzip
import json
import math
import time

import numpy as np
import pytest

from scenarios import io
from scenarios.kinematics import VehicleLimits
from scenarios.scene import MAX_CONTROL_PERIOD, MAX_MAP_SIDE, Box, NPCScript, Polygon, Scene, Task

HUGE = 10**400  # no float holds it


def scene_dict() -> dict:
    """A valid 40 x 40 m scene with a box, a polygon and one task with one NPC."""
    return {"format": "polamp-scene", "version": 1, "name": "t", "size": [40.0, 40.0], "control_period": 10,
            "boxes": [[20.0, 35.0, 0.0, 10.0, 4.0]],
            "polygons": [[[30.0, 5.0], [36.0, 5.0], [36.0, 8.0], [30.0, 8.0]]],
            "tasks": [{"start": [5.0, 5.0, 0.0, 0.0, 0.0], "goal": [10.0, 20.0, 0.0, 0.0, 0.0],
                       "npcs": [{"state": [25.0, 20.0, 0.0, 1.0, 0.0], "controls": [[0.5, 0.0]]}]}],
            "meta": {"seed": 3}}


def refused(tmp_path, data, where, *words, text=None):
    """Read ``data`` (or the raw ``text``) from a file: a SceneError at ``where`` saying ``words``."""
    path = tmp_path / "s.json"
    path.write_text(text if text is not None else json.dumps(data))
    with pytest.raises(io.SceneError) as info:
        io.read(path)
    assert info.value.where == where, str(info.value)
    assert str(path) in str(info.value)
    for word in words:
        assert word in info.value.problem, str(info.value)
    return info.value


def test_the_valid_scene_reads(tmp_path):
    path = tmp_path / "s.json"
    path.write_text(json.dumps(scene_dict()))
    scene = io.read(path)
    assert len(scene.boxes) == len(scene.polygons) == len(scene.tasks) == 1


# ---------------------------------------------------------------------------- geometry outside the map
@pytest.mark.parametrize("box", [[60.0, 20.0, 0.0, 4.0, 2.0],        # right of the map
                                 [20.0, -3.0, 0.0, 4.0, 2.0],        # below it
                                 [42.0, 20.0, 0.0, 4.0, 2.0],        # touching its right edge from outside
                                 [-30.0, -30.0, 0.7, 10.0, 10.0]])   # beyond a corner, turned
def test_a_box_wholly_outside_the_map_is_refused(tmp_path, box):
    data = scene_dict()
    data["boxes"].append(box)
    refused(tmp_path, data, "boxes[1]", "wholly outside the map")


def test_a_box_partly_outside_the_map_reads(tmp_path):
    data = scene_dict()
    data["boxes"].append([40.0, 20.0, 0.0, 4.0, 2.0])  # half in
    path = tmp_path / "s.json"
    path.write_text(json.dumps(data))
    assert len(io.read(path).boxes) == 2


@pytest.mark.parametrize("polygon", [
    [[50.0, 50.0], [60.0, 50.0], [55.0, 58.0]],                                # beyond the corner
    [[-5.0, -5.0], [50.0, -5.0], [50.0, -1.0], [-1.0, -1.0], [-1.0, 50.0], [-5.0, 50.0]],  # an L round it
    [[40.0, 10.0], [45.0, 10.0], [45.0, 20.0], [40.0, 20.0]],                  # touching the edge
])
def test_a_polygon_wholly_outside_the_map_is_refused(tmp_path, polygon):
    data = scene_dict()
    data["polygons"].append(polygon)
    refused(tmp_path, data, "polygons[1]", "wholly outside the map")


# ---------------------------------------------------------------------------- duplicate keys
def test_a_repeated_top_level_key_is_refused(tmp_path):
    text = json.dumps(scene_dict())[:-1] + ', "boxes": []}'  # the second "boxes" would drop the first
    refused(tmp_path, None, "boxes", "appears twice", text=text)


def test_a_repeated_key_inside_a_task_is_named_by_its_path(tmp_path):
    text = json.dumps(scene_dict()).replace('"goal":', '"start": [1, 1, 0, 0, 0], "goal":')
    refused(tmp_path, None, "tasks[0].start", "appears twice", text=text)


def test_a_repeated_key_in_meta_is_refused(tmp_path):
    text = json.dumps(scene_dict()).replace('"meta": {"seed": 3}', '"meta": {"run": {"seed": 3, "seed": 4}}')
    refused(tmp_path, None, "meta.run.seed", "appears twice", text=text)


# ---------------------------------------------------------------------------- speeds and steering
@pytest.mark.parametrize("key, index, value, words", [
    ("start", 3, 100.0, ("v 100 is outside [v_min, v_max] = [0, 4]",)),
    ("start", 4, 3.0, ("gamma 3 is beyond gamma_max",)),
    ("goal", 3, -1.0, ("v -1 is outside", "v_min=")),
    ("goal", 4, -0.6, ("gamma -0.6",)),
])
def test_a_task_state_beyond_the_cars_limits_is_refused(tmp_path, key, index, value, words):
    data = scene_dict()
    data["tasks"][0][key][index] = value
    refused(tmp_path, data, f"tasks[0].{key}", *words)


@pytest.mark.parametrize("index, value, word", [(3, 9.0, "v 9"), (3, -0.5, "v -0.5"), (4, 1.2, "gamma 1.2")])
def test_an_npc_state_beyond_the_cars_limits_is_refused(tmp_path, index, value, word):
    data = scene_dict()
    data["tasks"][0]["npcs"][0]["state"][index] = value
    refused(tmp_path, data, "tasks[0].npcs[0].state", word)


def test_reverse_limits_allow_a_backing_start(tmp_path):
    data = scene_dict()
    data["tasks"][0]["start"][3] = -1.5
    path = tmp_path / "s.json"
    path.write_text(json.dumps(data))
    with pytest.raises(io.SceneError, match="v -1.5 is outside"):
        io.read(path)
    assert io.read(path, limits=VehicleLimits(v_min=-2.0)).tasks[0].start[3] == -1.5
    assert io.read(path, validate=False).tasks[0].start[3] == -1.5  # the checks of the tasks skipped


def test_the_limits_edges_are_accepted(tmp_path):
    data = scene_dict()
    data["tasks"][0]["start"][3:] = [4.0, math.pi / 6]  # v_max and gamma_max themselves
    path = tmp_path / "s.json"
    path.write_text(json.dumps(data))
    io.read(path)


# ---------------------------------------------------------------------------- writing
@pytest.mark.parametrize("meta, where, word", [
    ({"loss": math.nan}, "meta.loss", "not a finite number"),
    ({"runs": [1.0, math.inf]}, "meta.runs[1]", "not a finite number"),
    ({"deep": {"x": -math.inf}}, "meta.deep.x", "not a finite number"),
    ({"n": np.int64(3)}, "meta.n", "int64 cannot be written"),
    ({"seeds": {1, 2}}, "meta.seeds", "set cannot be written"),
    ({"big": HUGE}, "meta.big", "more than 100 digits"),
    ({1: "a"}, "meta", "not a string"),
])
def test_write_refuses_what_json_cannot_hold_naming_the_key(tmp_path, meta, where, word):
    scene = Scene("t", (40.0, 40.0), (Box(20.0, 20.0, 0.0, 2.0, 2.0),), meta=meta)
    path = tmp_path / "s.json"
    with pytest.raises(io.SceneError) as info:
        io.write(scene, path)
    assert info.value.where == where and word in info.value.problem, str(info.value)
    assert not path.exists()  # nothing half-written


def test_write_refuses_a_circular_meta(tmp_path):
    meta = {"a": []}
    meta["a"].append(meta)
    with pytest.raises(io.SceneError, match="meta.a\\[0\\]: holds itself"):
        io.write(Scene("t", (40.0, 40.0), meta=meta), tmp_path / "s.json")


def test_a_nan_in_meta_is_refused_on_reading_too(tmp_path):
    text = json.dumps(scene_dict()).replace('"seed": 3', '"seed": NaN')
    refused(tmp_path, None, "meta.seed", "finite", text=text)
    text = json.dumps(scene_dict()).replace('"seed": 3', '"seed": 1e400')  # json reads it as infinity
    refused(tmp_path, None, "meta.seed", "finite", text=text)


# ---------------------------------------------------------------------------- huge numbers and counts
@pytest.mark.parametrize("edit, where", [
    (lambda d: d["size"].__setitem__(0, HUGE), "size[0]"),
    (lambda d: d["boxes"][0].__setitem__(0, HUGE), "boxes[0][0]"),
    (lambda d: d["tasks"][0]["start"].__setitem__(1, -HUGE), "tasks[0].start[1]"),
    (lambda d: d["tasks"][0]["npcs"][0]["controls"][0].__setitem__(0, HUGE), "tasks[0].npcs[0].controls[0][0]"),
    (lambda d: d.__setitem__("control_period", HUGE), "control_period"),
    (lambda d: d["meta"].__setitem__("seed", HUGE), "meta.seed"),
    (lambda d: d.__setitem__("version", HUGE), "version"),
])
def test_400_digit_integers_are_refused(tmp_path, edit, where):
    data = scene_dict()
    edit(data)
    refused(tmp_path, data, where, "401 digits")
    with pytest.raises(io.SceneError) as info:  # the same without the parser's hook, from a dict
        io.scene_from_dict(data, "d")
    assert info.value.where == where and "401 digits" in info.value.problem, str(info.value)


def test_an_integer_beyond_pythons_digit_limit_is_refused(tmp_path):
    text = json.dumps(scene_dict()).replace('"seed": 3', '"seed": ' + "9" * 5000)
    refused(tmp_path, None, "meta.seed", "5000 digits", text=text)


@pytest.mark.parametrize("value, word", [(HUGE, "401 digits"), (10**7, "[1, 10000]"), (0, "[1, 10000]")],
                         ids=["10**400", "10**7", "0"])
def test_control_period_out_of_range_is_refused(tmp_path, value, word):
    data = scene_dict()
    data["control_period"] = value
    refused(tmp_path, data, "control_period", word)


@pytest.mark.parametrize("side, where, word", [(1e5, "size", "at most 10000 m"), (20_000, "size", "at most 10000 m"),
                                               (1e300, "size[0]", "beyond 1e+06"), (1e309, "size[0]", "finite")])
def test_huge_maps_are_refused(tmp_path, side, where, word):
    data = scene_dict()
    data["size"] = [side, 40.0]
    refused(tmp_path, data, where, word, text=json.dumps(data).replace("Infinity", "1e309"))


@pytest.mark.parametrize("box, where", [([20.0, 20.0, 1e300, 1.0, 1.0], "boxes[0][2]"),   # a heading
                                        ([20.0, 20.0, 0.0, 1e7, 1.0], "boxes[0][3]"),     # a length
                                        ([-3e6, 20.0, 0.0, 1.0, 1.0], "boxes[0][0]")])    # a position
def test_numbers_beyond_the_magnitude_limit_are_refused(tmp_path, box, where):
    data = scene_dict()
    data["boxes"] = [box]
    refused(tmp_path, data, where, "beyond 1e+06", "MAX_NUMBER")


def test_a_huge_box_count_is_refused_before_any_box_is_made(tmp_path):
    data = scene_dict()
    data["boxes"] = [[20.0, 35.0, 0.0, 10.0, 4.0]] * (io.MAX_BOXES + 1)
    started = time.process_time()
    refused(tmp_path, data, "boxes", f"{io.MAX_BOXES + 1} boxes", "MAX_BOXES")
    assert time.process_time() - started < 5.0


@pytest.mark.parametrize("limit, edit, where", [
    ("MAX_TASKS", lambda d: d["tasks"].extend(d["tasks"] * 3), "tasks"),
    ("MAX_NPCS", lambda d: d["tasks"][0]["npcs"].extend(d["tasks"][0]["npcs"] * 3), "tasks[0].npcs"),
    ("MAX_CONTROL_ROWS", lambda d: d["tasks"][0]["npcs"][0]["controls"].extend([[0.0, 0.0]] * 3),
     "tasks[0].npcs[0].controls"),
    ("MAX_POLYGONS", lambda d: d["polygons"].extend(d["polygons"] * 3), "polygons"),
    ("MAX_POLYGON_POINTS", lambda d: d["polygons"].append([[1.0, 1.0], [2.0, 1.0], [1.0, 2.0]]), "polygons"),
])
def test_every_count_has_its_limit(tmp_path, monkeypatch, limit, edit, where):
    monkeypatch.setattr(io, limit, 3 if limit != "MAX_POLYGON_POINTS" else 6)
    data = scene_dict()
    edit(data)
    refused(tmp_path, data, where, limit)


def test_a_gzip_bomb_is_refused_after_the_limit_is_read(tmp_path, monkeypatch):
    monkeypatch.setattr(io, "MAX_FILE_BYTES", 10_000)
    path = tmp_path / "bomb.json.gz"
    path.write_bytes(gzip.compress(b"[" + b" " * 10_000_000 + b"]"))
    with pytest.raises(io.SceneError, match="bomb.json.gz: file: holds more than 10000 bytes"):
        io.read(path)
    plain = tmp_path / "big.json"
    plain.write_text(" " * 10_001)
    with pytest.raises(io.SceneError, match="more than 10000 bytes"):
        io.read(plain)


@pytest.mark.parametrize("version", [True, 1.0, "1", 2])
def test_only_the_integer_version_1_reads(tmp_path, version):
    data = scene_dict()
    data["version"] = version
    refused(tmp_path, data, "version", "unsupported version")


# ---------------------------------------------------------------------------- the Scene itself
def test_the_scene_refuses_huge_maps_and_periods():
    with pytest.raises(ValueError, match="MAX_MAP_SIDE"):
        Scene("big", (MAX_MAP_SIDE * 10, 10.0))
    with pytest.raises(ValueError, match="size must be two positive numbers"):
        Scene("huge", (HUGE, 10.0))  # no float holds it: not an OverflowError
    with pytest.raises(ValueError, match="MAX_CONTROL_PERIOD"):
        Scene("slow", (40.0, 40.0), control_period=MAX_CONTROL_PERIOD + 1)
    Scene("edge", (MAX_MAP_SIDE, MAX_MAP_SIDE), control_period=MAX_CONTROL_PERIOD)


def test_a_scene_written_reads_back_with_its_npcs_and_polygons(tmp_path):
    npc = NPCScript([25.0, 20.0, 0.0, 1.0, 0.0], [[0.5, 0.0]])
    scene = Scene("t", (40.0, 40.0), (Box(20.0, 35.0, 0.0, 10.0, 4.0),),
                  (Task([5.0, 5.0, 0.0, 0.0, 0.0], [10.0, 20.0, 0.0, 0.0, 0.0], (npc,)),),
                  polygons=(Polygon([[30.0, 5.0], [36.0, 5.0], [36.0, 8.0]]),), meta={"x": [1, 2.5, None, "a"]})
    io.write(scene, tmp_path / "s.json.gz")
    back = io.read(tmp_path / "s.json.gz")
    assert back.meta == scene.meta and io.scene_to_dict(back) == io.scene_to_dict(scene)


def test_the_format_page_documents_every_limit():
    from pathlib import Path

    from scenarios import scene as scene_module

    page = (Path(__file__).resolve().parents[1] / "docs" / "scene-format.md").read_text()
    rows = {line.split("`")[1]: line for line in page.splitlines() if line.startswith(("| `io.MAX_", "| `scene.MAX_"))}
    limits = {f"io.{k}": v for k, v in vars(io).items() if k.startswith("MAX_") and not k.startswith(("MAX_MAP",
                                                                                                     "MAX_CONTROL_P"))}
    limits |= {f"scene.{k}": v for k, v in vars(scene_module).items() if k.startswith("MAX_")}
    assert set(rows) == set(limits)
    for name, value in limits.items():
        shown = {"io.MAX_FILE_BYTES": f"{value // 2**20} MiB", "io.MAX_NUMBER": f"{value:.0e}".replace("e+0", "e")}
        assert shown.get(name, f"{value:,.0f}") in rows[name], (name, value, rows[name])
