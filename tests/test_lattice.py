"""The forward-only feasibility check on corridors where a U-turn fits, or cannot (hand-computed:
a U-turn at the least radius L / tan(30 deg) = 4.33 m sweeps a band about 10.7 m wide)."""

from __future__ import annotations

import math

from planners.lattice import forward_path_exists
from planners.problem import Problem
from scenarios.scene import Box, Scene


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


def test_arc_is_free_stops_at_a_box_where_the_bumper_meets_it():
    """Box x in [18.1, 21.9]; the front bumper sits 3.8 - 0.65 = 3.15 m ahead of the rear axle,
    so driving straight from x = 5 it touches the box after 18.1 - 3.15 - 5 = 9.95 m."""
    scene = Scene("box", (40.0, 40.0), (Box(20.0, 20.0, 0.0, 3.8, 2.0),))
    problem = Problem(scene, [5.0, 20.0, 0.0], [30.0, 35.0, 0.0])
    assert problem.arc_is_free(problem.start, 0.0, 9.75)
    assert not problem.arc_is_free(problem.start, 0.0, 10.25)
    # quarter circles of radius 5 end at (10, 25) and (10, 15), the nose never past x = 14
    assert problem.arc_is_free(problem.start, 1 / 5, math.pi / 2 * 5)
    assert problem.arc_is_free(problem.start, -1 / 5, math.pi / 2 * 5)
    # heading south from y = 5, the bumper leaves the map after 5 - 3.15 = 1.85 m
    south = [5.0, 5.0, -math.pi / 2, 0.0, 0.0]
    assert problem.arc_is_free(south, 0.0, 1.75)
    assert not problem.arc_is_free(south, 0.0, 2.0)
