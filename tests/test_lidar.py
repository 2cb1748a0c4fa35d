"""Lidar ranges against hand-computed distances and against shapely ray casts."""

import math

import numpy as np
import pytest
from shapely.geometry import LineString, Point, Polygon

from tests.conftest import make_env

OFFSET = 1.25  # rear axle to body centre of the default car


def start_with_center(cx, cy, theta):
    return [cx - OFFSET * math.cos(theta), cy - OFFSET * math.sin(theta), theta, 0.0, 0.0]


def ranges(env):
    obs, _ = env.reset(seed=0)
    r = env.unwrapped.config["lidar"]["range"]
    return obs[:39].astype(np.float64) * r


def test_beam_count_and_direction_are_heading_relative():
    env = make_env(map_size=[100, 100], obstacles=[[60, 50, 0, 2, 4]],
                   start=start_with_center(50, 50, 0.0), goal=[20, 20, 0, 0, 0])
    r = ranges(env)
    assert r.shape == (39,)
    assert r[0] == pytest.approx(9.0, abs=1e-6)  # straight ahead: the box's face at x = 59
    assert np.all(r[5:34] == pytest.approx(20.0))  # nothing behind within 20 m
    # turn the robot by one beam spacing: the box is now seen by the last beam
    env = make_env(map_size=[100, 100], obstacles=[[60, 50, 0, 2, 4]],
                   start=start_with_center(50, 50, 2 * math.pi / 39), goal=[20, 20, 0, 0, 0])
    r = ranges(env)
    assert r[38] == pytest.approx(9.0, abs=1e-6)


def test_rotated_box_face():
    # a 2 x 2 square turned 45 deg, centred at (50.5, 40); the beam from (50, 50) straight
    # down meets its upper-left face at y = 40 + sqrt(2) - 0.5
    env = make_env(map_size=[100, 100], obstacles=[[50.5, 40, math.pi / 4, 2, 2]],
                   start=start_with_center(50, 50, -math.pi / 2), goal=[20, 80, 0, 0, 0])
    r = ranges(env)
    assert r[0] == pytest.approx(10 - math.sqrt(2) + 0.5, abs=1e-6)


def test_border_is_seen():
    env = make_env(map_size=[100, 60], start=start_with_center(88, 30, 0.0), goal=[20, 30, 0, 0, 0])
    r = ranges(env)
    assert r[0] == pytest.approx(12.0, abs=1e-6)
    # beam k at angle 2 pi k / 39 reaches the wall x = 100 at 12 / cos(angle) when that is < 20
    for k in (1, 2, 3, 38, 37):
        angle = 2 * math.pi * k / 39
        assert r[k] == pytest.approx(min(12 / math.cos(angle), 20.0), abs=1e-6)


def test_npc_car_is_seen():
    env = make_env(map_size=[100, 100], start=start_with_center(50, 50, 0.0), goal=[20, 20, 0, 0, 0],
                   npcs=[{"state": [57.0 - OFFSET, 50.0, 0.0, 0.0, 0.0], "controls": [[0.0, 0.0]]}])
    r = ranges(env)
    assert r[0] == pytest.approx(7.0 - 1.9, abs=1e-6)  # NPC centre 7 m ahead, half length 1.9 m


def _shapely_ranges(center, heading, polygons, max_range, n_beams=39):
    out = []
    origin = Point(center)
    for k in range(n_beams):
        angle = heading + 2 * math.pi * k / n_beams
        ray = LineString([center, (center[0] + max_range * math.cos(angle), center[1] + max_range * math.sin(angle))])
        hits = [ray.intersection(p.exterior) for p in polygons]
        out.append(min([max_range] + [origin.distance(h) for h in hits if not h.is_empty]))
    return np.array(out)


def test_lidar_equals_shapely_ray_casts_in_random_scenes(rng):
    for trial in range(12):
        boxes = np.column_stack([rng.uniform(10, 90, 12), rng.uniform(10, 50, 12), rng.uniform(-np.pi, np.pi, 12),
                                 rng.uniform(1, 6, 12), rng.uniform(1, 4, 12)])
        env = make_env(map_size=[100, 60], obstacles=boxes.tolist(), max_steps=50)
        env.reset(seed=trial)
        u = env.unwrapped
        polys = [Polygon(_corners(b)) for b in boxes]
        polys.append(Polygon([(0, 0), (100, 0), (100, 60), (0, 60)]))  # the border, seen from inside
        for _ in range(10):
            obs, *_ = env.step(rng.uniform(-1, 1, 2))
            x, y, th = u.state[:3]
            center = (x + OFFSET * math.cos(th), y + OFFSET * math.sin(th))
            expected = _shapely_ranges(center, th, polys, 20.0)
            np.testing.assert_allclose(obs[:39] * 20.0, expected, atol=1e-4)  # float32 observation
            np.testing.assert_allclose(u.lidar_ranges(), expected, atol=1e-9)
            if u.done:
                break


def _corners(box):
    x, y, th, length, width = box
    c, s = math.cos(th), math.sin(th)
    return [(x + c * lx - s * ly, y + s * lx + c * ly)
            for lx, ly in ((-length / 2, -width / 2), (length / 2, -width / 2),
                           (length / 2, width / 2), (-length / 2, width / 2))]
