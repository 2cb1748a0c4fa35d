"""The Reeds-Shepp progress shaping (``progress: reeds_shepp``): the shipped table against
lengths worked out by hand and against OMPL itself, r_field on a goal straight behind, and the
pymunk env and the batched env giving the same rewards under it."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from polamp_env import core
from polamp_env.batched import BatchedParkingEnv
from polamp_env.config import default_config, resolve
from polamp_env.reeds_shepp import shaping, table, turning_radius
from polamp_env.tasks import ConfigError

CAR = default_config()
R = turning_radius(CAR["vehicle"]["wheelbase"], CAR["limits"]["gamma_max"])  # 2.5 / tan(pi/6), 4.33 m


def rs(goal, start=(0.0, 0.0, 0.0)) -> float:
    """rho from ``start`` to ``goal`` (x, y, theta) with the default car's table (m)."""
    return core.progress_distance(np.array([*start, 0.0, 0.0]), np.array([*goal, 0.0, 0.0]),
                                  shaping("reeds_shepp", CAR["vehicle"]["wheelbase"], CAR["limits"]["gamma_max"]))


def test_turning_radius_is_the_cars():
    assert R == pytest.approx(2.5 * math.sqrt(3), rel=1e-12)


@pytest.mark.parametrize("d", [0.7, 3.0, 10.0, 25.0])
def test_straight_ahead_and_straight_behind_are_d(d):
    assert rs((d, 0.0, 0.0)) == pytest.approx(d, abs=2e-3)
    assert rs((-d, 0.0, 0.0)) == pytest.approx(d, abs=2e-3)
    # the same from a car elsewhere, turned: the length is of the relative pose
    start = (12.0, -4.0, 2.0)
    ahead = (start[0] + d * math.cos(2.0), start[1] + d * math.sin(2.0), 2.0)
    assert rs(ahead, start) == pytest.approx(d, abs=2e-3)


@pytest.mark.parametrize("goal", [(R, R, math.pi / 2), (R, -R, -math.pi / 2), (-R, R, -math.pi / 2),
                                  (-R, -R, math.pi / 2)])
def test_a_quarter_turn_is_r_pi_over_2(goal):
    """A quarter of the least turning circle, left or right, forwards or backwards."""
    assert rs(goal) == pytest.approx(R * math.pi / 2, abs=5e-3)


def test_turning_round_on_the_spot_costs_more_than_nothing():
    """The same position, the opposite heading: Euclidean 0, the car needs manoeuvres."""
    assert rs((0.0, 0.0, math.pi)) > 2 * R


def test_the_table_is_continuous_at_the_grid_edge():
    lengths, step = table()
    extent = (lengths.shape[0] - 1) * step
    inside = core.reeds_shepp_length(extent - 1e-9, 3.0, 1.0, lengths, step)
    outside = core.reeds_shepp_length(extent + 1e-9, 3.0, 1.0, lengths, step)
    assert inside == pytest.approx(outside, abs=1e-6)


def test_unknown_progress_is_refused():
    with pytest.raises(ConfigError, match="progress must be one of"):
        resolve(default_config(), {"progress": "manhattan"})


# ---------------------------------------------------------------------------- against OMPL
@pytest.fixture(scope="module")
def ompl_length():
    pytest.importorskip("ompl")
    from planners.rs_table import ReedsSheppLength

    return ReedsSheppLength(1.0)


# (least, most) distance of the goal in turning radii: max and 99th-percentile error allowed (radii).
# Near the car the length is steep (a small sideways offset needs a back-and-forth); far beyond the
# grid the added straight line ignores how the turns' share shrinks
BANDS = {(0.0, 1.0): (0.25, 0.1), (1.0, 3.0): (0.05, 0.025), (3.0, 8.0): (0.04, 0.005), (8.0, 12.0): (0.1, 0.06)}


@pytest.mark.parametrize("band", list(BANDS))
def test_the_table_matches_ompl(ompl_length, band):
    lengths, step = table()
    rng = np.random.default_rng(7)
    errors = []
    for _ in range(1500):
        d, bearing, heading = rng.uniform(*band), rng.uniform(-math.pi, math.pi), rng.uniform(-math.pi, math.pi)
        x, y = d * math.cos(bearing), d * math.sin(bearing)
        got = core.reeds_shepp_length(x, y, heading, lengths, step)
        errors.append(abs(got - ompl_length((0, 0, 0), (x, y, heading))))
    worst, p99 = BANDS[band]
    assert max(errors) < worst and np.percentile(errors, 99) < p99


def test_ompl_at_radius_r_is_r_times_the_unit_table(ompl_length):
    from planners.rs_table import ReedsSheppLength

    scaled = ReedsSheppLength(R)
    for goal in ((7.0, 3.0, 1.0), (-5.0, 8.0, -2.5), (2.0, -1.0, 3.0)):
        assert rs(goal) == pytest.approx(scaled((0, 0, 0), goal), abs=0.05 * R)


def test_the_shipped_table_is_what_the_builder_makes(ompl_length):
    from planners.rs_table import QUANTUM, build

    lengths, step = table()
    rebuilt, rebuilt_step = build()
    assert rebuilt_step == step and rebuilt.shape == lengths.shape
    assert np.abs(rebuilt - lengths).max() <= QUANTUM


# ---------------------------------------------------------------------------- r_field
def straight_behind_env(progress: str) -> gym.Env:
    return gym.make("polamp-parking-v0", config={
        "map_size": [40.0, 40.0], "border": False, "reverse": True, "progress": progress,
        "start": [20.0, 20.0, 0.0], "goal": [12.0, 20.0, 0.0]})


@pytest.mark.parametrize("accel, sign", [(-1.0, 1.0), (1.0, -1.0)])
def test_r_field_rewards_backing_towards_a_goal_behind(accel, sign):
    """The goal 8 m straight behind: the Reeds-Shepp length is the distance along the line, so
    each step's r_field is the distance driven, positive backwards and negative forwards."""
    env = straight_behind_env("reeds_shepp")
    env.reset(seed=0)
    for _ in range(5):
        x_before = env.unwrapped.state[0]
        _, _, _, _, info = env.step(np.array([accel, 0.0]))
        moved = abs(env.unwrapped.state[0] - x_before)
        assert moved > 0
        assert info["r_field"] == pytest.approx(sign * moved, abs=1e-3)


def test_euclidean_stays_the_default():
    assert default_config()["progress"] == "euclidean"
    env = straight_behind_env("euclidean")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([-1.0, 0.3]))
    assert info["r_field"] == pytest.approx(8.0 - info["distance"], abs=1e-9)


def test_pymunk_and_batched_give_the_same_rewards():
    """The same config and actions in both simulators: rewards equal step by step (one kernel)."""
    config = {"scene": "fragment0-val", "reverse": True, "progress": "reeds_shepp", "max_steps": 60}
    n = 4
    batched = BatchedParkingEnv(n, config)
    batched.reset(seed=3)
    envs = [gym.make("polamp-parking-v0", config={**config, "start": list(batched.state[i]),
                                                   "goal": list(batched.goal[i])}) for i in range(n)]
    for env in envs:
        env.reset(seed=0)
    rng = np.random.default_rng(0)
    live = np.ones(n, dtype=bool)
    compared = 0
    for _ in range(60):
        actions = np.column_stack([rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)])
        _, rewards, terminated, truncated, infos = batched.step(actions)
        for i in np.flatnonzero(live):
            _, reward, term, trunc, info = envs[i].step(actions[i])
            assert reward == pytest.approx(rewards[i], abs=1e-9)
            assert info["r_field"] == pytest.approx(infos["r_field"][i], abs=1e-9)
            compared += 1
            if term or trunc:
                live[i] = False
    assert compared >= 100
