"""The forward-only feasibility check on corridors where a U-turn fits, or cannot (hand-computed:
a U-turn at the least radius L / tan(30 deg) = 4.33 m sweeps a band about 10.7 m wide)."""

from __future__ import annotations

import math

from planners.lattice import forward_path_exists
from planners.problem import Problem
from scenarios.scene import Scene


def u_turn(width: float) -> Problem:
    scene = Scene("corridor", (40.0, width))
    y = width / 2
    return Problem(scene, [10.0, y - 0.5, 0.0], [12.0, y + 0.5, math.pi])


def test_u_turn_fits_in_a_wide_corridor():
    found, _ = forward_path_exists(u_turn(16.0))
    assert found


def test_u_turn_does_not_fit_in_a_narrow_corridor():
    found, expansions = forward_path_exists(u_turn(9.0), max_expansions=50_000)
    assert not found and expansions > 10


def test_straight_ahead_is_found_fast():
    scene = Scene("open", (40.0, 20.0))
    found, expansions = forward_path_exists(Problem(scene, [5.0, 10.0, 0.0], [30.0, 10.0, 0.0]))
    assert found and expansions < 200
