"""Scene files: round trips, and every kind of bad input names the file, the key and the problem."""

import json
import math
import time

import numpy as np
import pytest

from scenarios import io
from scenarios.scene import Box, NPCScript, Scene, Task


def good_scene() -> Scene:
    npc = NPCScript([30.0, 30.0, 0.5, 1.0, 0.0], [[0.5, 0.1], [-5.0, 0.0]])
    npc2 = NPCScript([30.0, 10.0, 0.0, 0.0, 0.0], np.zeros((0, 2)))
    task = Task([5.0, 5.0, 0.0, 0.0, 0.0], [30.0, 20.0, math.pi / 2, 0.0, 0.0], (npc, npc2))
    return Scene("demo", (40.0, 40.0), (Box(20.0, 35.0, 0.0, 10.0, 4.0),), (task,), 10, {"seed": 3})


def scene_dict() -> dict:
    return io.scene_to_dict(good_scene())


def write_dict(tmp_path, data, name="s.json") -> str:
    path = tmp_path / name
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize("name", ["s.json", "s.json.gz"])
def test_write_read_round_trip(tmp_path, name):
    scene = good_scene()
    io.write(scene, tmp_path / name)
    back = io.read(tmp_path / name)
    assert back.name == scene.name and back.size == scene.size and back.control_period == 10
    assert back.boxes == scene.boxes and back.meta == scene.meta
    for a, b in zip(back.tasks, scene.tasks):
        assert np.array_equal(a.start, b.start) and np.array_equal(a.goal, b.goal)
        assert len(a.npcs) == len(b.npcs)
        for p, q in zip(a.npcs, b.npcs):
            assert np.array_equal(p.state, q.state) and np.array_equal(p.controls, q.controls)
            assert p.controls.shape == q.controls.shape


def expect(path, *words):
    with pytest.raises(io.SceneError) as err:
        io.read(path)
    message = str(err.value)
    assert str(path) in message
    for w in words:
        assert w in message, message
    assert isinstance(err.value, ValueError)


def test_malformed_json(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text('{"format": "polamp-scene",\n "size": [40, 40,\n}')
    expect(path, "line 3", "not valid JSON")


def test_truncated_json(tmp_path):
    path = tmp_path / "cut.json"
    path.write_text(json.dumps(scene_dict())[:57])
    expect(path, "not valid JSON")


def test_truncated_gzip(tmp_path):
    path = tmp_path / "cut.json.gz"
    io.write(good_scene(), path)
    path.write_bytes(path.read_bytes()[:40])
    expect(path, "cannot read")


def test_not_gzip(tmp_path):
    path = tmp_path / "plain.json.gz"
    path.write_text(json.dumps(scene_dict()))
    expect(path, "cannot read")


@pytest.mark.parametrize("key", ["name", "size", "boxes", "tasks", "control_period"])
def test_missing_top_level_field(tmp_path, key):
    data = scene_dict()
    del data[key]
    expect(write_dict(tmp_path, data), key, "missing field")


def test_missing_task_field(tmp_path):
    data = scene_dict()
    del data["tasks"][0]["goal"]
    expect(write_dict(tmp_path, data), "tasks[0].goal", "missing field")


def test_missing_npc_controls(tmp_path):
    data = scene_dict()
    del data["tasks"][0]["npcs"][1]["controls"]
    expect(write_dict(tmp_path, data), "tasks[0].npcs[1].controls", "missing field")


def test_wrong_lengths_and_types(tmp_path):
    data = scene_dict()
    data["boxes"][0] = [1, 2, 3]
    expect(write_dict(tmp_path, data), "boxes[0]", "5 numbers")
    data = scene_dict()
    data["tasks"][0]["start"][2] = "north"
    expect(write_dict(tmp_path, data), "tasks[0].start[2]", "finite number")
    data = scene_dict()
    data["tasks"][0]["npcs"][0]["controls"][1] = [1.0]
    expect(write_dict(tmp_path, data), "tasks[0].npcs[0].controls[1]", "2 numbers")
    data = scene_dict()
    data["format"] = "something"
    expect(write_dict(tmp_path, data), "format")
    data = scene_dict()
    data["size"] = [40, -1]
    expect(write_dict(tmp_path, data), "size", "positive")


def test_start_overlapping_a_box(tmp_path):
    data = scene_dict()
    data["tasks"][0]["start"] = [18.0, 35.0, 0.0, 0.0, 0.0]
    expect(write_dict(tmp_path, data), "tasks[0].start", "overlaps box 0")


def test_goal_leaving_the_map(tmp_path):
    data = scene_dict()
    data["tasks"][0]["goal"] = [38.5, 20.0, 0.0, 0.0, 0.0]   # the front bumper reaches x = 41.65
    expect(write_dict(tmp_path, data), "tasks[0].goal", "leaves the map")


def test_overlapping_npc_starts(tmp_path):
    data = scene_dict()
    data["tasks"][0]["npcs"][1]["state"] = [31.0, 30.5, 0.3, 0.0, 0.0]
    expect(write_dict(tmp_path, data), "tasks[0].npcs[1].state", "overlaps the start of NPC 0")


def test_npc_on_the_robot_start(tmp_path):
    data = scene_dict()
    data["tasks"][0]["npcs"][0]["state"] = [6.0, 5.5, 0.0, 0.0, 0.0]
    expect(write_dict(tmp_path, data), "tasks[0].npcs[0].state", "robot's start")


def test_npc_in_a_box(tmp_path):
    data = scene_dict()
    data["tasks"][0]["npcs"][0]["state"] = [20.0, 34.0, 0.0, 0.0, 0.0]
    expect(write_dict(tmp_path, data), "tasks[0].npcs[0].state", "overlaps box 0")


def test_validation_can_be_skipped(tmp_path):
    data = scene_dict()
    data["tasks"][0]["start"] = [18.0, 35.0, 0.0, 0.0, 0.0]
    scene = io.read(write_dict(tmp_path, data), validate=False)
    assert scene.tasks[0].start[0] == 18.0


# ---------------------------------------------------------------- the authors' text files

def test_authors_boxes_and_tasks(tmp_path):
    boxes = tmp_path / "obstacle_map.txt"
    boxes.write_text("1\n20 5 0 5 20\t\n")
    (box,) = io.read_authors_boxes(boxes)
    assert (box.x, box.y, box.length, box.width) == (20, 5, 40, 10)     # covers x 0..40, y 0..10
    tasks = tmp_path / "dyn.txt"
    tasks.write_text("1\n10 20 0 0 0.1  30 20 1.5707963267948966 2.5 0  15 15 3.14159 0.5 0\n")
    ((start, goal, obstacle),) = io.read_authors_tasks(tasks)
    offset = 3.8 / 2 - 0.65                                             # body centre -> rear axle
    assert np.allclose(start, [10 - offset, 20, 0, 0, 0.1])
    assert np.allclose(goal, [30, 20 - offset, math.pi / 2, 2.5, 0])
    assert np.allclose(obstacle[:2], [15 + offset, 15], atol=1e-4)


def test_authors_file_errors(tmp_path):
    path = tmp_path / "t.txt"
    path.write_text("3\n1 2 3 4 5 6 7 8 9 10\n1 2 3 4 5 6 7 8 9 10\n")
    with pytest.raises(io.SceneError, match=r"t\.txt.*announces 3 rows but holds 2"):
        io.read_authors_tasks(path)
    path.write_text("1\n1 2 3 x 5 6 7 8 9 10\n")
    with pytest.raises(io.SceneError, match=r"t\.txt: line 2: not a number"):
        io.read_authors_tasks(path)
    path.write_text("1\n1 2 3 4\n")
    with pytest.raises(io.SceneError, match=r"line 2: expected 10 or 15 numbers, got 4"):
        io.read_authors_tasks(path)
    path.write_text("")
    with pytest.raises(io.SceneError, match="line 1"):
        io.read_authors_boxes(path)
    path.write_text("1\n20 5 0 0 20\n")
    with pytest.raises(io.SceneError, match="line 2: half sizes must be positive"):
        io.read_authors_boxes(path)


# ---------------------------------------------------------------- the screening of large scenes

def test_check_scene_finds_the_first_task_task_problems_finds():
    # check_scene screens every car at once through spatial indexes; it must name the same task,
    # key and problem as task_problems asked task by task, whichever task comes first
    from scenarios.scene import Polygon

    rng = np.random.default_rng(4)
    for _ in range(6):
        boxes = tuple(Box(*rng.uniform(0, 60, 2), rng.uniform(-3, 3), *rng.uniform(1, 4, 2)) for _ in range(6))
        polygons = (Polygon([[40, 40], [50, 40], [50, 50], [45, 44]]), Polygon([[5, 50], [15, 52], [8, 58]]))

        def state():
            return [*rng.uniform(2, 58, 2), rng.uniform(-3, 3), rng.choice([0.0, 1.0, 4.5], p=[0.6, 0.35, 0.05]),
                    rng.choice([0.0, 0.6], p=[0.95, 0.05])]
        tasks = tuple(Task(state(), state(), tuple(NPCScript(state(), np.zeros((0, 2)))
                                                   for _ in range(int(rng.integers(0, 3))))) for _ in range(25))
        scene = Scene("r", (60.0, 60.0), boxes, tasks, polygons=polygons)
        found = [i for i in range(len(tasks)) if io.task_problems(scene, i)]
        assert 0 < len(found) < len(tasks)  # both kinds of task
        for k in range(len(tasks)):
            rest = Scene("r", (60.0, 60.0), boxes, tasks[k:], polygons=polygons)
            first = next((i for i in found if i >= k), None)
            if first is None:
                io.check_scene(rest)
                continue
            with pytest.raises(io.SceneError) as err:
                io.check_scene(rest)
            assert (err.value.where, err.value.problem) == io.task_problems(rest, first - k)[0]


def test_a_large_scene_reads_in_seconds(tmp_path):
    # checked task by task against every box, 20,000 boxes and 5,000 tasks took minutes
    rng = np.random.default_rng(0)
    boxes = [[*map(float, rng.uniform([0, 0], [480, 1000])), 0.0, 1.0, 1.0] for _ in range(20_000)]
    tasks = [{"start": [*map(float, p), 0.0, 0.0, 0.0], "goal": [*map(float, p), 1.0, 0.0, 0.0]}
             for p in rng.uniform([510, 5], [990, 995], (5_000, 2))]
    data = {**scene_dict(), "size": [1000.0, 1000.0], "boxes": boxes, "tasks": tasks}
    path = write_dict(tmp_path, data)
    started = time.process_time()
    scene = io.read(path)
    assert time.process_time() - started < 5.0
    assert len(scene.boxes) == 20_000 and len(scene.tasks) == 5_000
