"""Stall lots (scenarios.lots): geometry checked by hand and with shapely, tasks, seeds, bad input."""

import json
import math

import numpy as np
import pytest
from shapely.geometry import Polygon, box as shapely_box

import scenarios
from polamp_env.config import default_config
from scenarios import lots
from scenarios.io import scene_to_dict, write
from test_scenarios_checks import box_polygon, car_polygon, overlaps, task_violations

TOUCH = 1e-6


def stall_polygon(stall, width=2.5, depth=5.0) -> Polygon:
    x, y, theta = stall
    c, s = math.cos(theta), math.sin(theta)
    corners = [(-depth / 2, -width / 2), (depth / 2, -width / 2), (depth / 2, width / 2), (-depth / 2, width / 2)]
    return Polygon([(x + c * u - s * v, y + s * u + c * v) for u, v in corners])


def small_lot(seed=0, **kwargs):
    args = {"rows": 2, "stalls_per_row": 3, "aisle": 6.0, "lane": 6.0, "occupancy": 0.0, "tasks": {}} | kwargs
    return lots.stall_lot(np.random.default_rng(seed), **args)


def test_hand_checked_geometry_of_a_small_lot():
    # x: wall 0.3 | lane 6 | 3 stalls of 2.5 | lane 6 | wall 0.3; y: wall | stalls 5 | aisle 6 | stalls 5 | wall
    scene = small_lot()
    assert scene.size == (20.1, 16.6)
    assert np.allclose(scene.meta["stalls"], [[7.55, 2.8, -math.pi / 2], [10.05, 2.8, -math.pi / 2],
                                              [12.55, 2.8, -math.pi / 2], [7.55, 13.8, math.pi / 2],
                                              [10.05, 13.8, math.pi / 2], [12.55, 13.8, math.pi / 2]])
    assert np.allclose(scene.meta["aisles"], [[8.3, 0.3, 19.8]])
    assert scene.meta["walls"] == 4 and len(scene.boxes) == 4     # one aisle: no kerb; occupancy 0: no cars
    outline = shapely_box(0.3, 0.3, 19.8, 16.3)                     # the walls' inner faces
    walls = [box_polygon(b) for b in scene.boxes]
    assert all(w.intersection(outline).area < TOUCH for w in walls)
    assert abs(sum(w.area for w in walls) - (20.1 * 16.6 - outline.area)) < 1e-6


def test_stalls_are_2_5_by_5_m_and_aisles_6_5_m_on_the_shipped_lot():
    scene = scenarios.load("lot-stalls")
    stalls = [stall_polygon(s) for s in scene.meta["stalls"]]
    assert len(stalls) == 40
    for poly in stalls:
        lo_x, lo_y, hi_x, hi_y = poly.bounds
        assert sorted([round(hi_x - lo_x, 9), round(hi_y - lo_y, 9)]) == [2.5, 5.0]
    for i, a in enumerate(stalls):                                   # stalls do not overlap one another
        for b in stalls[i + 1:]:
            assert a.intersection(b).area < TOUCH
    area = shapely_box(0, 0, *scene.size)
    walls = [box_polygon(b) for b in scene.boxes[:scene.meta["walls"]]]
    for poly in stalls:                                              # ... nor the walls and kerbs
        assert area.contains(poly) and all(poly.intersection(w).area < TOUCH for w in walls)
    # each aisle: the open edges of the rows on both sides lie 6.5 m apart, and no box lies between them
    rows = np.array(scene.meta["stall_rows"])
    for a, (y, x_lo, x_hi) in enumerate(scene.meta["aisles"]):
        below = [stalls[i].bounds[3] for i in np.flatnonzero(rows == 2 * a)]
        above = [stalls[i].bounds[1] for i in np.flatnonzero(rows == 2 * a + 1)]
        assert np.allclose(below, y - 3.25) and np.allclose(above, y + 3.25)
        strip = shapely_box(x_lo, y - 3.25, x_hi, y + 3.25)
        assert all(box_polygon(b).intersection(strip).area < TOUCH for b in scene.boxes)


def test_parked_cars_have_the_cars_size_and_lie_inside_their_stalls():
    scene = scenarios.load("lot-stalls")
    vehicle = default_config()["vehicle"]
    cars = scene.boxes[scene.meta["walls"]:]
    assert len(cars) == len(scene.meta["parked"]) == 24              # 60 % of 40 stalls
    for car, stall in zip(cars, scene.meta["parked"]):
        assert (car.length, car.width) == (vehicle["length"], vehicle["width"])
        assert stall_polygon(scene.meta["stalls"][stall]).buffer(TOUCH).contains(box_polygon(car))


def test_tasks_of_each_kind_are_free_and_where_their_kind_says():
    scene = scenarios.load("lot-stalls")
    kinds = [t["kind"] for t in scene.meta["tasks"]]
    assert kinds == [k for k in lots.KINDS for _ in range(5)]
    stalls, parked = scene.meta["stalls"], set(scene.meta["parked"])
    aisles = [shapely_box(x_lo, y - 3.25, x_hi, y + 3.25) for y, x_lo, x_hi in scene.meta["aisles"]]
    used = []
    for task, info in zip(scene.tasks, scene.meta["tasks"]):
        assert task_violations(scene, task) == []                  # inside the map, off every box (shapely)
        assert not any(overlaps(car_polygon(p), box_polygon(b)) for p in (task.start, task.goal)
                       for b in scene.boxes)
        assert np.all(task.start[3:] == 0) and np.all(task.goal[3:] == 0)
        kind = info["kind"]
        in_stall = {"head-in": task.goal, "reverse-in": task.goal, "out-of-stall": task.start}.get(kind)
        in_aisle = [p for p in (task.start, task.goal) if p is not in_stall]
        for pose in in_aisle:
            assert any(a.contains(car_polygon(pose)) for a in aisles)
            assert abs(math.sin(pose[2])) < 1e-12                   # along the aisle
        if in_stall is None:
            continue
        stall = stalls[info["stall"]]
        assert info["stall"] not in parked
        used.append(info["stall"])
        assert stall_polygon(stall).contains(car_polygon(in_stall))
        facing_in = kind == "head-in" or (kind == "out-of-stall" and info["parked"] == "head-in")
        into = stall[2] if facing_in else stall[2] + math.pi
        assert abs(math.remainder(in_stall[2] - into, 2 * math.pi)) < 1e-9
        assert math.dist(task.start[:2], task.goal[:2]) >= lots.MIN_TASK_DISTANCE
    assert len(set(used)) == len(used) == 15                        # 16 free stalls: one each
    assert {"head-in", "reverse-in"} == {t["parked"] for t in scene.meta["tasks"] if "parked" in t}


def test_the_vehicle_is_the_envs():
    vehicle = default_config()["vehicle"]
    shape = scenarios.CarShape()
    assert (shape.length, shape.width, shape.wheelbase, shape.rear_overhang) == \
        (vehicle["length"], vehicle["width"], vehicle["wheelbase"], vehicle["rear_overhang"])


def test_same_seed_same_lot_other_seed_other_lot():
    a, b = (scene_to_dict(small_lot(3, rows=4, stalls_per_row=8, occupancy=0.5, tasks=None)) for _ in range(2))
    assert a == b and len(json.loads(json.dumps(a))["tasks"]) == 20
    assert scene_to_dict(small_lot(4, rows=4, stalls_per_row=8, occupancy=0.5, tasks=None)) != a


def test_occupancy_is_a_share_of_the_stalls():
    for share, parked in ((0.0, 0), (0.5, 3), (1.0, 6)):
        scene = small_lot(occupancy=share)
        assert len(scene.meta["parked"]) == parked == len(scene.boxes) - scene.meta["walls"]


def test_shipped_file_equals_a_fresh_generation(tmp_path):
    fresh = lots.lot_stalls()
    shipped = scenarios.DATA / "lot-stalls.json"
    assert json.loads(shipped.read_text()) == scene_to_dict(fresh)
    write(fresh, tmp_path / "lot-stalls.json")
    assert (tmp_path / "lot-stalls.json").read_bytes() == shipped.read_bytes()


@pytest.mark.parametrize("kwargs, message", [
    ({"aisle": 3.0}, "aisle of 3 m is narrower than the car"),
    ({"lane": 2.0}, "lane of 2 m is narrower than the car"),
    ({"rows": -2}, "rows must be a whole number >= 1"),
    ({"rows": 3}, "rows must be even"),
    ({"stalls_per_row": 0}, "stalls_per_row must be a whole number >= 1"),
    ({"stalls_per_row": 2.5}, "stalls_per_row must be a whole number"),
    ({"occupancy": 1.5}, r"occupancy .* must lie in \[0, 1\]"),
    ({"occupancy": -0.1}, r"occupancy .* must lie in \[0, 1\]"),
    ({"occupancy": float("nan")}, "occupancy must be a finite number"),
    ({"tasks": {"head-in": -1}}, r"tasks\['head-in'\] must be a whole number >= 0"),
    ({"tasks": {"parallel": 1}}, "unknown task kinds"),
    ({"stall_width": 2.1}, "does not hold the"),
    ({"occupancy": 1.0, "tasks": {"out-of-stall": 1}}, "leaves no free stall"),
    ({"tasks": {"head-in": 1}}, "the lot is too small"),
])
def test_bad_input_says_what_is_wrong(kwargs, message):
    with pytest.raises(ValueError, match=message):
        small_lot(**kwargs)


def test_a_lot_runs_in_the_env_and_the_planners_take_its_tasks():
    import gymnasium as gym

    from planners import Problem
    scene = scenarios.load("lot-stalls")
    env = gym.make("polamp-parking-v0", config={"scene": "lot-stalls", "task_index": 15})
    env.reset(seed=0)
    assert np.allclose(env.unwrapped.task.start, scene.tasks[15].start)
    for k in range(len(scene.tasks)):
        Problem.from_scene(scene, k)   # refuses a start or goal in collision or off the map
