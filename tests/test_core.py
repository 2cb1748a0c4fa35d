"""The simulation core's new parts against hand-computed values and an independent geometry.

- the predictive lidar and the nearest-cars channel: a car crossing the robot's path at a known
  constant speed gives known future ranges and a known relative state;
- the grid broad phase: collision against shapely polygons, lidar against a scan of every box.
"""

import math

import gymnasium as gym
import numpy as np
import pytest
import shapely

import polamp_env  # noqa: F401
from polamp_env import core
from polamp_env.batched import BatchedParkingEnv
from scenarios.kinematics import CarShape, VehicleLimits

NB = 39  # beams
PLAIN = NB + 10  # ranges + features: the optional channels start here
CENTER_OFFSET = 3.8 / 2 - 0.65  # body centre ahead of the rear axle, m


def crossing(v_robot=0.0, **channels):
    """The robot at rear axle (10, 20) heading east; an NPC car heading north along x = 25 at
    2.5 m/s, its body centre at y = 15 at t = 0 (its rear axle 1.25 m behind)."""
    npc = {"state": [25.0, 15.0 - CENTER_OFFSET, math.pi / 2, 2.5, 0.0], "controls": [[0.0, 0.0]]}
    return {"map_size": [40.0, 40.0], "start": [10.0, 20.0, 0.0, v_robot, 0.0], "goal": [30.0, 35.0, 0.0, 0.0, 0.0],
            "npcs": [npc], **channels}


def first_observations(config):
    """The reset observation of the pymunk env and of the batched env, for the same config."""
    env = gym.make("polamp-parking-v0", config=config)
    single = env.reset(seed=0)[0]
    env.close()
    batched = BatchedParkingEnv(1, config).reset(seed=0)[0][0]
    return single, batched


def test_predictive_lidar_sees_where_the_crossing_car_will_be():
    # beam 0 runs along y = 20 from the robot's centre x = 11.25; the NPC (2 m wide across the
    # beam, 3.8 m long along y) covers y = 20 once its centre is within 1.9 m of it:
    # centre y = 15 now (misses), 17.5 at +1 s (misses), 20 at +2 s: hit at 25 - 1 - 11.25 = 12.75 m
    for obs in first_observations(crossing(lidar={"predict": [1.0, 2.0]})):
        assert obs.shape == (PLAIN + 2 * NB,)
        assert obs[0] == pytest.approx(1.0)  # nothing within 20 m straight ahead now (the wall is 28.75 m off)
        assert obs[PLAIN] == pytest.approx(1.0)  # + 1 s
        assert obs[PLAIN + NB] == pytest.approx(12.75 / 20.0, abs=1e-6)  # + 2 s
        # the static scene is reused: beam 19 (3.06 rad, nearly straight back) meets the west wall
        # 11.25 m behind the centre, at every time
        back = 19
        expected = 11.25 / abs(math.cos(2 * math.pi * back / NB)) / 20.0
        assert obs[back] == pytest.approx(expected, abs=1e-6)
        assert obs[PLAIN + NB + back] == pytest.approx(expected, abs=1e-6)


@pytest.mark.parametrize("v_robot", [0.0, 1.0])
def test_nearest_car_channel_gives_the_crossing_cars_relative_state(v_robot):
    # relative centre (25 - 11.25, 15 - 20) / 20 m; velocity (0, 2.5) m/s minus the robot's (v, 0),
    # over v_max = 4; heading pi/2 relative to the robot's 0; the second slot is empty
    expected = [1.0, 13.75 / 20, -5.0 / 20, -v_robot / 4.0, 2.5 / 4.0, 0.0, 1.0] + [0.0] * 7
    for obs in first_observations(crossing(v_robot, nearest_cars=2)):
        assert obs.shape == (PLAIN + 14,)
        np.testing.assert_allclose(obs[PLAIN:], expected, atol=1e-6)


def test_nearest_cars_beyond_lidar_range_are_absent():
    config = crossing(nearest_cars=1, lidar={"range": 10.0})  # the NPC is 14.6 m away
    for obs in first_observations(config):
        np.testing.assert_array_equal(obs[PLAIN:], np.zeros(7))


def random_boxes(rng, n, size):
    return np.column_stack([rng.uniform(0, size[0], n), rng.uniform(0, size[1], n), rng.uniform(-math.pi, math.pi, n),
                            rng.uniform(1, 8, n), rng.uniform(1, 4, n)])


def polygon(rect):
    x, y, c, s, hl, hw = rect[:6]
    return shapely.Polygon([(x + a * hl * c - b * hw * s, y + a * hl * s + b * hw * c)
                            for a, b in ((1, 1), (-1, 1), (-1, -1), (1, -1))])


def test_grid_broad_phase_collision_matches_shapely_on_a_large_map():
    rng = np.random.default_rng(0)
    size = (1000.0, 600.0)
    boxes = random_boxes(rng, 3000, size)
    packed = core.pack_scenes([boxes], [size], border=False, cell=10.0)
    polys = [polygon(r) for r in core.rects(boxes)]
    tree = shapely.STRtree(polys)
    p = core.car_params(VehicleLimits(), CarShape())
    car = np.empty(core.RECT)
    hits = 0
    for _ in range(2000):
        state = np.array([rng.uniform(0, size[0]), rng.uniform(0, size[1]), rng.uniform(-math.pi, math.pi), 0, 0])
        core.car_rect(state, p, car)
        body = polygon(car)
        expected = any(polys[i].intersection(body).area > 1e-9 for i in tree.query(body))
        assert core.hits_static(car, packed, 0) == expected
        hits += expected
    assert 200 < hits < 1800  # both outcomes well represented


def test_grid_broad_phase_lidar_matches_a_scan_of_every_box():
    rng = np.random.default_rng(1)
    sizes = [(40.0, 40.0), (500.0, 300.0)]
    boxes = [random_boxes(rng, 30, sizes[0]), random_boxes(rng, 800, sizes[1])]
    packed = core.pack_scenes(boxes, sizes, border=True, cell=10.0)
    offsets = 2 * np.pi * np.arange(NB) / NB
    for s in (0, 1):
        every = core.rects(boxes[s])
        for _ in range(200):
            cx, cy, heading = rng.uniform(0, sizes[s][0]), rng.uniform(0, sizes[s][1]), rng.uniform(-math.pi, math.pi)
            cos_b, sin_b = np.cos(heading + offsets), np.sin(heading + offsets)
            got = np.empty(NB)
            core.static_ranges(cx, cy, heading, packed, s, 20.0, cos_b, sin_b, got)
            # the reference: every box, every beam (no culling, no grid), plus the walls
            want = np.full(NB, 20.0)
            for k in range(NB):
                for r in every:
                    want[k] = min(want[k], core.ray_rect(cx, cy, cos_b[k], sin_b[k], r))
                for c, o, extent in ((cos_b[k], cx, sizes[s][0]), (sin_b[k], cy, sizes[s][1])):
                    t = (extent - o) / c if c > 0 else -o / c if c < 0 else np.inf
                    want[k] = min(want[k], max(t, 0.0))
            np.testing.assert_allclose(got, want, atol=1e-9)
