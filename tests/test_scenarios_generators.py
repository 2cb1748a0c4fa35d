"""Generators follow their rules and are reproducible, checked independently with shapely."""

import math

import numpy as np
import pytest
from shapely.geometry import LineString, Point, box as shapely_box

from scenarios import generators, io
from scenarios.scene import Box, Scene
from test_scenarios_checks import box_polygon, car_polygon, npc_path_clear, simulate, task_violations, wrap

FRAGMENT_BOXES = (Box(20.0, 5.0, 0.0, 40.0, 10.0), Box(30.0, 25.0, 0.0, 20.0, 10.0))   # obstacle_map0
FAST = generators.NPCStyle(candidates=8, backtracks=2, lookahead=2.0)
MAP2_BOXES = tuple(Box(x, y, 0.0, 2 * hl, 10.0) for x, y, hl in
                   [(25, 45, 15), (25, 25, 15), (25, 5, 15), (70, 55, 20), (70, 35, 20), (70, 15, 20)])


def same(a, b) -> bool:
    return np.array_equal(a.start, b.start) and np.array_equal(a.goal, b.goal) and len(a.npcs) == len(b.npcs) and all(
        np.array_equal(p.state, q.state) and np.array_equal(p.controls, q.controls) for p, q in zip(a.npcs, b.npcs))


def test_empty_task_rules_over_1000_samples():
    rng = np.random.default_rng(0)
    inner = shapely_box(3.0, 3.0, 37.0, 37.0).buffer(1e-6)
    for _ in range(1000):
        task = generators.sample_empty_task(rng)
        for pose in (task.start, task.goal):
            assert inner.contains(car_polygon(pose))
            assert pose[3] == 0 and pose[4] == 0
        d = math.hypot(task.goal[0] - task.start[0], task.goal[1] - task.start[1])
        assert 15.0 - 1e-9 <= d <= 30.0 + 1e-9
        assert abs(wrap(task.goal[2] - task.start[2])) <= math.pi / 4 + 1e-9
        bearing = math.atan2(task.goal[1] - task.start[1], task.goal[0] - task.start[0])
        assert abs(wrap(bearing - task.start[2])) <= math.pi / 4 + 1e-9  # the goal lies ahead


def test_static_task_rules_over_1000_samples():
    rng = np.random.default_rng(1)
    scene = Scene("f", (40.0, 40.0), FRAGMENT_BOXES)
    for _ in range(1000):
        task = generators.sample_static_task(rng, FRAGMENT_BOXES)
        assert task_violations(scene, task) == []
        d = math.dist(task.start[:2], task.goal[:2])
        assert 15.0 - 1e-9 <= d <= 30.0 + 1e-9
        assert abs(wrap(task.goal[2] - task.start[2])) <= math.pi / 4 + 1e-9
        bearing = math.atan2(task.goal[1] - task.start[1], task.goal[0] - task.start[0])
        assert abs(wrap(bearing - task.start[2])) <= math.pi / 4 + 1e-9


def test_bearing_rule_can_be_lifted():
    rng = np.random.default_rng(5)
    bearings = []
    for _ in range(300):
        t = generators.sample_empty_task(rng, max_bearing=math.pi)
        bearings.append(wrap(math.atan2(t.goal[1] - t.start[1], t.goal[0] - t.start[0]) - t.start[2]))
    assert max(np.abs(bearings)) > 2.5  # goals behind the start occur
    with pytest.raises(ValueError, match="max_bearing"):
        generators.sample_empty_task(rng, max_bearing=4.0)


def test_evaluation_task_rules_over_1000_samples():
    rng = np.random.default_rng(2)
    scene = Scene("m", (100.0, 60.0), MAP2_BOXES)
    for _ in range(1000):
        task = generators.sample_evaluation_task(rng, MAP2_BOXES)
        assert task_violations(scene, task) == []
        assert math.dist(task.start[:2], task.goal[:2]) >= 50.0
        for pose in (task.start, task.goal):
            quarter = pose[2] / (math.pi / 2)
            assert abs(quarter - round(quarter)) < 1e-9


@pytest.mark.parametrize("make", [
    lambda rng: generators.sample_empty_task(rng),
    lambda rng: generators.sample_static_task(rng, FRAGMENT_BOXES),
    lambda rng: generators.sample_evaluation_task(rng, MAP2_BOXES),
    lambda rng: generators.sample_dynamic_task(rng, FRAGMENT_BOXES, duration=10.0, style=FAST),
])
def test_reproducible_by_seed(make):
    a, b, c = make(np.random.default_rng(7)), make(np.random.default_rng(7)), make(np.random.default_rng(8))
    assert same(a, b)
    assert not same(a, c)


def test_bad_rules_raise():
    with pytest.raises(ValueError):
        generators.sample_empty_task(np.random.default_rng(0), min_distance=10, max_distance=5)
    with pytest.raises(RuntimeError):       # no room: a 10 m map cannot hold 15 m tasks with a 3 m margin
        generators.MAX_TRIES, old = 200, generators.MAX_TRIES
        try:
            generators.sample_empty_task(np.random.default_rng(0), size=(10.0, 10.0))
        finally:
            generators.MAX_TRIES = old


def test_adversarial_npc_crosses_the_robot_line():
    rng = np.random.default_rng(3)
    scene = Scene("f", (40.0, 40.0), FRAGMENT_BOXES)
    n, crossing, on_time = 40, 0, 0
    for _ in range(n):
        task = generators.sample_dynamic_task(rng, FRAGMENT_BOXES, duration=15.0, style=FAST)
        assert len(task.npcs) == 1
        # the script ends braking, so checking until just after it covers every later step
        assert task_violations(scene, task, horizon_steps=(len(task.npcs[0].controls) + 1) * 10, stride=10) == []
        line = LineString([task.start[:2], task.goal[:2]])
        path, _ = simulate(task.npcs[0].state, task.npcs[0].controls, 300)
        centres = path[:, :2] + 1.25 * np.stack([np.cos(path[:, 2]), np.sin(path[:, 2])], 1)
        dist = np.array([line.distance(Point(p)) for p in centres])
        crossing += dist.min() <= 3.8
        # ... and it gets there while a robot driving the line at 2-3 m/s would
        t_lo, t_hi = (line.length * 0.3 / 3.0), (line.length * 0.8 / 2.0)
        k = np.arange(len(dist)) * 0.1
        on_time += bool(((dist <= 3.8) & (k >= t_lo - 1) & (k <= t_hi + 1)).any())
    assert crossing >= 0.9 * n
    assert on_time >= 0.9 * n


def test_placed_npcs_are_valid_and_clear_of_boxes():
    rng = np.random.default_rng(4)
    robot = [np.array([3.75, 5.0, math.pi / 2, 0, 0]), np.array([93.75, 55.0, math.pi / 2, 0, 0])]
    npcs, info = generators.place_npcs(rng, 4, (100.0, 60.0), MAP2_BOXES, robot, duration=15.0, style=FAST)
    scene = Scene("m", (100.0, 60.0), MAP2_BOXES)
    task = generators.Task(robot[0], robot[1], tuple(npcs))
    assert task_violations(scene, task, horizon_steps=1000, stride=10) == []
    assert all(npc_path_clear(scene, n, 300, stride=2) for n in npcs)
    assert info["npcs"] == 4 and 0 <= info["npcs_full_duration"] <= 4


def test_extended_npcs_keep_their_first_rows_and_drive_on():
    """extend_npcs: the old script's rows but its final brake are kept as given, the new rows
    drive to the new duration inside the map and off the boxes (checked with shapely), and the
    same seed gives the same scripts."""
    robot = [np.array([3.75, 5.0, math.pi / 2, 0, 0]), np.array([93.75, 55.0, math.pi / 2, 0, 0])]
    npcs, _ = generators.place_npcs(np.random.default_rng(4), 3, (100.0, 60.0), MAP2_BOXES, robot, duration=10.0,
                                    style=FAST)
    longer, info = generators.extend_npcs(np.random.default_rng(7), npcs, (100.0, 60.0), MAP2_BOXES, robot, 30.0,
                                          style=FAST)
    again, _ = generators.extend_npcs(np.random.default_rng(7), npcs, (100.0, 60.0), MAP2_BOXES, robot, 30.0,
                                      style=FAST)
    assert info["npcs"] == 3 and info["npcs_full_duration"] == 3 and info["npcs_with_rows_redrawn"] == 0
    scene = Scene("m", (100.0, 60.0), MAP2_BOXES)
    for old, new, same_again in zip(npcs, longer, again):
        np.testing.assert_array_equal(new.state, old.state)
        np.testing.assert_array_equal(new.controls[:len(old.controls) - 1], old.controls[:-1])
        assert len(new.controls) == 30 + 1                      # 1 s rows to 30 s, then the brake row
        np.testing.assert_array_equal(new.controls[-1], [-5.0, 0.0])
        np.testing.assert_array_equal(same_again.controls, new.controls)
        assert npc_path_clear(scene, new, 320, stride=2)
        path, _ = simulate(new.state, new.controls, 320, 10)
        assert ((path[:, 0] > 0) & (path[:, 0] < 100) & (path[:, 1] > 0) & (path[:, 1] < 60)).all()


def test_an_npc_with_no_way_on_gets_its_last_rows_drawn_again():
    """A car whose old script ends 3 m from the map's edge at 4 m/s cannot turn away (it brakes
    to a stand and has no reverse): its last 5 rows are drawn again, the first one kept."""
    from scenarios.scene import NPCScript

    npc = NPCScript(np.array([70.0, 30.0, 0.0, 4.0, 0.0]), np.array([[0.0, 0.0]] * 6 + [[-5.0, 0.0]]))
    robot = [np.array([5.0, 5.0, 0, 0, 0]), np.array([10.0, 55.0, 0, 0, 0])]
    (new,), info = generators.extend_npcs(np.random.default_rng(0), [npc], (100.0, 60.0), [], robot, 30.0)
    assert info == {"npcs": 1, "npcs_full_duration": 1, "npcs_with_rows_redrawn": 1}
    np.testing.assert_array_equal(new.controls[0], [0.0, 0.0])
    assert len(new.controls) == 31 and not np.array_equal(new.controls[1:6], npc.controls[1:6])
    path, _ = simulate(new.state, new.controls, 320, 10)
    assert ((path[:, 0] > 0) & (path[:, 0] < 100) & (path[:, 1] > 0) & (path[:, 1] < 60)).all()


def test_parking_lot():
    lot = generators.parking_lot(np.random.default_rng(5), n_tasks=6)
    again = generators.parking_lot(np.random.default_rng(5), n_tasks=6)
    assert lot.boxes == again.boxes and all(same(a, b) for a, b in zip(lot.tasks, again.tasks))
    assert 0.5 * lot.meta["slots"] < len(lot.boxes) < lot.meta["slots"]      # some slots are empty
    polys = [box_polygon(b) for b in lot.boxes]
    area = shapely_box(0, 0, *lot.size)
    assert all(area.contains(p) for p in polys)
    assert not any(polys[i].intersection(polys[j]).area > 1e-6 for i in range(len(polys)) for j in range(i))
    assert len(lot.tasks) == 6
    assert all(task_violations(lot, t) == [] for t in lot.tasks)
    # the entry and exit lanes are free of parked cars
    lanes = [shapely_box(0, 0, 7.0, lot.size[1]), shapely_box(lot.size[0] - 7.0, 0, *lot.size)]
    assert not any(p.intersects(lane) for p in polys for lane in lanes)
    io.check_scene(lot)
