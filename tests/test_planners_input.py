"""Bad input to the planners is a PlanningError that says what is wrong, raised before any
search: a bad setting, planner name, policy, steer, checkpoint or output folder."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.policy import STATIC
from planners import plan
from planners.policy import env_config_for, policy_net
from planners.problem import PlanningError, Problem
from planners.steer import RLSteer
from scenarios.scene import NPCScript, Scene

OPEN = Scene("open", (70.0, 40.0))
START, GOAL = [8.0, 20.0, 0.0], [60.0, 20.0, 0.0]
QUICK = {"time_limit": 2.0}  # bounds a search that (wrongly) runs instead of refusing


@pytest.fixture(scope="module")
def net():
    return policy_net(STATIC)  # the mechanics, with the plain 49-input static-stage policy


@pytest.fixture(scope="module")
def problem() -> Problem:
    return Problem(OPEN, START, GOAL)


@pytest.fixture(scope="module")
def crossing() -> Problem:
    """A car creeps across the straight line to the goal (as in test_planners): waiting pays."""
    creeper = NPCScript(np.array([20.0, 14.0, math.pi / 2, 1.0, 0.0]), np.zeros((40, 2)))
    return Problem(OPEN, [8.0, 20.0, 0.0], [30.0, 20.0, 0.0], (creeper,))


# ------------------------------------------------------------------ settings
@pytest.mark.parametrize("planner", ["rrt", "astar"], ids=["rrt", "astar"])
@pytest.mark.parametrize("name, value", [
    ("wait", -2), ("wait", math.inf), ("max_samples", -5), ("max_samples", 2.5), ("seed", -1),
    ("node_steps", 0), ("steer_steps", 0), ("tolerance", (0.0, 0.1)), ("node_tolerance", (1.0, -1.0)),
    ("goal_cone", (math.pi / 4,)), ("goal_distance", math.inf)])
def test_a_bad_shared_setting_is_refused(net, problem, planner, name, value):
    with pytest.raises(PlanningError, match=f"^{name} must be .*, got "):
        plan(problem, planner, net, **{name: value, **QUICK})


@pytest.mark.parametrize("name, value", [
    ("n_neighbors", 0), ("n_neighbors", 1.5), ("extend_radius", -10), ("extend_radius", math.nan),
    ("goal_bias", 1.5), ("max_bearing", 0.0), ("heading_weight", -1.0), ("turn_margin", 0.0), ("metric", "dubins")])
def test_a_bad_rrt_setting_is_refused(net, problem, name, value):
    with pytest.raises(PlanningError, match=f"^{name} must be .*, got "):
        plan(problem, "rrt", net, **{name: value, **QUICK})


@pytest.mark.parametrize("name, value", [
    ("n_steering", 0), ("speed", 0.0), ("horizon", -3.0), ("epsilon", -1.0), ("cell", 0.0),
    ("heading_cell", math.nan), ("heuristic", "manhattan"), ("heuristic", None)])
def test_a_bad_astar_setting_is_refused(net, problem, name, value):
    with pytest.raises(PlanningError, match=f"^{name} must be .*, got "):
        plan(problem, "astar", net, **{name: value, **QUICK})


def test_the_messages_say_the_rule(net, problem):
    for setting, message in [({"n_neighbors": 0}, "n_neighbors must be a whole number >= 1, got 0"),
                             ({"extend_radius": -10}, "extend_radius must be a positive number of metres, got -10"),
                             ({"wait": -2}, "wait must be a number of seconds >= 0 (0: never stand still), got -2"),
                             ({"max_samples": -5}, "max_samples must be a whole number >= 0, got -5")]:
        with pytest.raises(PlanningError) as caught:
            plan(problem, "rrt", net, **setting, **QUICK)
        assert str(caught.value) == message


# ------------------------------------------------------------ planners.plan
def test_plan_names_the_planners(net, problem):
    from planners import PLANNERS

    assert list(PLANNERS)[:5] == ["rrt", "astar", "rrt+wait", "astar+wait", "astar-cmp"]  # the baselines follow
    assert {"rrt-es", "rrt-dwa"} <= set(PLANNERS)
    with pytest.raises(PlanningError, match=r"unknown planner 'rrt-star'; the planners are rrt, astar, rrt\+wait, "
                                            r"astar\+wait, astar-cmp"):
        plan(problem, "rrt-star", net)


def test_plan_names_an_unknown_setting_and_the_valid_ones(net, problem):

    with pytest.raises(PlanningError, match=r"unknown setting 'n_neighbors' for astar; its settings are .*n_steering"):
        plan(problem, "astar", net, n_neighbors=3)
    with pytest.raises(PlanningError,
                       match=r"unknown settings 'colour', 'size' for rrt; its settings are .*n_neighbors"):
        plan(problem, "rrt", net, size=1, colour="red")


class Recorder:
    """RLSteer's interface around a real steer, writing down every hold's seconds."""

    def __init__(self, steer: RLSteer) -> None:
        self.inner, self.holds = steer, []

    @property
    def rollouts(self) -> int:
        return self.inner.rollouts

    def steer(self, starts, first_steps, targets, tolerance=None, max_steps=None):
        return self.inner.steer(starts, first_steps, targets, tolerance, max_steps)

    def hold(self, starts, first_steps, seconds):
        self.holds.append(seconds)
        return self.inner.hold(starts, first_steps, seconds)


@pytest.mark.parametrize("planner", ["rrt+wait", "astar+wait"])
def test_the_wait_forms_wait_two_seconds_unless_told(net, crossing, planner):

    two = Recorder(RLSteer(net, crossing))
    plan(crossing, planner, steer=two, max_samples=0)
    assert two.holds == [2.0]
    eight = Recorder(RLSteer(net, crossing))
    result = plan(crossing, planner, steer=eight, wait=8.0, max_samples=0)
    assert eight.holds == [8.0] and result.success, result.message
    with pytest.raises(PlanningError, match=r"rrt\+wait stands still before it steers: its wait must be > 0"):
        plan(crossing, "rrt+wait", net, wait=0.0)


def test_an_injected_steer_plans_as_the_policy_does(net, problem):
    """Same plan from a policy and from the steer the search would have built from it; the
    result counts only this search's rollouts, and the goal attempts use the planner's tolerance."""

    steer = RLSteer(net, problem, tolerance=(0.1, 0.01))  # not the planner's: it must not be used for the goal
    steer.rollouts = 1000
    a = plan(problem, "rrt", net, seed=3)
    b = plan(problem, "rrt", steer=steer, seed=3)
    assert a.success and b.success
    np.testing.assert_array_equal(a.trajectory, b.trajectory)
    assert a.rollouts == b.rollouts == steer.rollouts - 1000


def test_a_steer_without_the_interface_is_refused(net, problem):

    with pytest.raises(PlanningError, match=r"steer must have RLSteer's interface.*object lacks steer, hold, rollouts"):
        plan(problem, steer=object())
    with pytest.raises(PlanningError, match="a policy or a steer, not both"):
        plan(problem, policy=net, steer=RLSteer(net, problem))


# -------------------------------------------------------------------- policy
def test_a_policy_of_an_unknown_kind_is_refused(problem):
    with pytest.raises(PlanningError, match=r"policy must be a PolicyNet, an SB3 PPO model, a checkpoint path "
                                            r"or None .*, got int 42"):
        plan(problem, "rrt", 42, **QUICK)


@pytest.fixture(scope="module")
def foreign_checkpoints(tmp_path_factory) -> dict:
    """PPO zips trained on other envs: CartPole (Box(4) observation, 2 discrete actions) and
    Pendulum (Box(3) observation, one continuous action)."""
    from stable_baselines3 import PPO

    folder = tmp_path_factory.mktemp("foreign")
    paths = {}
    for env in ("CartPole-v1", "Pendulum-v1"):
        paths[env] = folder / f"{env}.zip"
        PPO("MlpPolicy", env, device="cpu").save(paths[env])
    return paths


@pytest.mark.parametrize("env", ["CartPole-v1", "Pendulum-v1"])
def test_a_foreign_checkpoint_is_a_clear_error(foreign_checkpoints, env):
    with pytest.raises(PlanningError, match="not a polamp-parking-v0 policy: it observes Box"):
        env_config_for(policy_net(foreign_checkpoints[env]))


def test_plan_with_a_foreign_checkpoint_says_so(foreign_checkpoints, tmp_path, capsys):
    from polamp.cli import main

    rc = main(["plan", "--checkpoint", str(foreign_checkpoints["CartPole-v1"]), "--out", str(tmp_path / "plan")])
    err = capsys.readouterr().err
    assert rc == 2 and "not a polamp-parking-v0 policy" in err and "Discrete(2)" in err


# ------------------------------------------------------------------- the CLI
def test_plan_checks_its_output_folder_before_planning(tmp_path, capsys):
    from polamp.cli import main

    taken = tmp_path / "plan"
    taken.write_text("a file, not a folder")
    rc = main(["plan", "--static", "--map", "map1", "--out", str(taken), "--max-samples", "1", "--time-limit", "1"])
    out, err = capsys.readouterr()
    assert rc == 2 and f"--out {taken}" in err and "not a folder" in err
    assert out == ""  # nothing planned, so no metrics printed


def test_plan_refuses_a_bad_setting_before_loading_anything(tmp_path, capsys):
    from polamp.cli import main

    assert main(["plan", "--max-samples", "-5", "--out", str(tmp_path / "p")]) == 2
    assert "max_samples must be a whole number >= 0, got -5" in capsys.readouterr().err
    assert main(["plan", "--planner", "dijkstra", "--out", str(tmp_path / "p")]) == 2
    assert "unknown planner 'dijkstra'" in capsys.readouterr().err
    assert main(["plan", "--node-speed", "-0.5", "--out", str(tmp_path / "p")]) == 2
    assert "node_speed must be a speed in m/s >= 0, or None (any speed), got -0.5" in capsys.readouterr().err
    assert main(["plan", "--planner", "astar-cmp", "--node-speed", "0.5", "--out", str(tmp_path / "p")]) == 2
    assert "node_speed" in capsys.readouterr().err
    assert main(["plan", "--metric", "dubins", "--out", str(tmp_path / "p")]) == 2
    assert "metric must be 'turn' or 'reeds_shepp', got 'dubins'" in capsys.readouterr().err
    assert main(["plan", "--planner", "astar", "--metric", "reeds_shepp", "--out", str(tmp_path / "p")]) == 2
    assert "metric" in capsys.readouterr().err


def test_a_start_beyond_the_car_limits_is_refused_not_clipped():
    import scenarios

    scene = scenarios.load("map1")
    task = scene.tasks[0]
    fast = task.start.copy()
    fast[3] = 50.0
    with pytest.raises(PlanningError, match="outside the car's limits"):
        Problem(scene, fast, task.goal)
    steered = task.goal.copy()
    steered[4] = 1.0
    with pytest.raises(PlanningError, match="outside the car's limits"):
        Problem(scene, task.start, steered)


def test_a_policy_with_other_than_two_actions_is_refused():
    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    from planners.steer import PolicyNet
    from polamp_env import config as env_config

    observation_space, _ = env_config.spaces(env_config.default_config())

    class ThreeActions(gym.Env):
        def __init__(self):
            self.observation_space = observation_space
            self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)

    model = PPO("MlpPolicy", DummyVecEnv([ThreeActions]), device="cpu", policy_kwargs={"net_arch": [8]})
    problem = Problem.from_scene("map1", 0)
    with pytest.raises(PlanningError, match="3 actions"):
        RLSteer(PolicyNet(model), problem)
