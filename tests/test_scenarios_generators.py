"""Generators follow their rules, checked independently with shapely."""

import math

import numpy as np
import pytest
from shapely.geometry import Polygon, box as shapely_box

from scenarios import generators

L, W, OVERHANG = 3.8, 2.0, 0.65


def car_polygon(state) -> Polygon:
    """The car body from a rear-axle state, built from the raw numbers (not our code)."""
    x, y, th = state[0], state[1], state[2]
    c, s = math.cos(th), math.sin(th)
    pts = []
    for lx, ly in [(-OVERHANG, -W / 2), (L - OVERHANG, -W / 2), (L - OVERHANG, W / 2), (-OVERHANG, W / 2)]:
        pts.append((x + c * lx - s * ly, y + s * lx + c * ly))
    return Polygon(pts)


def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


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


def test_empty_task_reproducible_by_seed():
    a = [generators.sample_empty_task(np.random.default_rng(7)) for _ in range(3)]
    b = generators.sample_empty_task(np.random.default_rng(8))
    assert all(np.array_equal(t.start, a[0].start) and np.array_equal(t.goal, a[0].goal) for t in a)
    assert not np.array_equal(a[0].start, b.start)


def test_empty_task_impossible_rules_raise():
    with pytest.raises(ValueError):
        generators.sample_empty_task(np.random.default_rng(0), min_distance=10, max_distance=5)
