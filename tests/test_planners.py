"""RL-Steer, POLAMP-RRT and POLAMP-A* with the shipped static-stage policy."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import scenarios
from agents.policy import STATIC, load_policy
from planners import env_config_for, plan, policy_net
from planners.problem import PlanningError, Problem
from planners.result import stitch
from planners.search import verify_trajectory
from planners.steer import PolicyNet, RLSteer
from planners.verify import verify_record
from polamp_env.batched import BatchedParkingEnv
from scenarios.scene import Box, Scene


@pytest.fixture(scope="module")
def model():
    return load_policy(STATIC)


@pytest.fixture(scope="module")
def net(model) -> PolicyNet:
    return PolicyNet(model)


OPEN = Scene("open", (70.0, 40.0))
WALLED = Scene("walled", (70.0, 40.0), boxes=(Box(35.0, 20.0, 0.0, 8.0, 8.0),))
START, GOAL = [8.0, 20.0, 0.0], [60.0, 20.0, 0.0]  # 52 m apart: beyond D, so the tree must grow


def test_policy_net_equals_sb3_predict(model, net, rng):
    obs = rng.uniform(-1, 1, (64, 49)).astype(np.float32)
    obs[:, :39] = rng.uniform(0, 1, (64, 39))
    np.testing.assert_allclose(net.act(obs), model.predict(obs, deterministic=True)[0], atol=1e-5)


@pytest.mark.parametrize("scene_name, task", [("fragment3-val", 2), ("map2-dyn-20", 0)])
def test_steer_is_an_episode_of_the_batched_env(model, net, scene_name, task):
    """From the task's start at step 0, the steer drives exactly the env's episode."""
    scene = scenarios.load(scene_name)
    problem = Problem.from_scene(scene, task)
    steer = RLSteer(net, problem, tolerance=(0.3, math.pi / 18))
    segment = steer.steer(problem.start[None], [0], problem.goal[None])[0]
    env = BatchedParkingEnv(1, {"scene": scene, "task_index": task})
    env.reset_one(0, scene.tasks[task], 0)
    obs, states = env.observations(), [env.state[0].copy()]
    for _ in range(300):
        obs, _, terminated, truncated, info = env.step(model.predict(obs, deterministic=True)[0])
        if terminated[0] or truncated[0]:
            break
        states.append(env.state[0].copy())
    outcome = "reached" if info["is_success"][0] else "collision" if info["is_collision"][0] else "timeout"
    assert segment.outcome == outcome
    assert len(segment.controls) == len(states)  # the env's last state is replaced by its reset
    np.testing.assert_allclose(segment.states[:len(states)], np.array(states), atol=1e-5)


def test_steer_sees_the_npcs_at_its_start_time(net):
    """Steering from step k among a coasting NPC equals steering from step 0 among the same NPC
    started where it is at step k (coasting is time-invariant), and differs from step 0."""
    from polamp_env.traffic import Traffic
    from scenarios.scene import NPCScript

    npc = NPCScript(np.array([30.0, 6.0, math.pi / 2, 3.0, 0.0]), np.zeros((1, 2)))  # north across the road
    problem = Problem(OPEN, START, GOAL, (npc,))
    k = 25
    moved = NPCScript(Traffic((npc,)).states_at_step(k)[0], np.zeros((1, 2)))
    shifted = Problem(OPEN, START, GOAL, (moved,))
    start, target = np.array([START + [0, 0]]), np.array([[45.0, 20.0, 0.0, 0, 0]])
    late = RLSteer(net, problem).steer(start, [k], target)[0]
    same = RLSteer(net, shifted).steer(start, [0], target)[0]
    early = RLSteer(net, problem).steer(start, [0], target)[0]
    assert late.first_step == k and late.last_step == k + len(late.controls)
    np.testing.assert_allclose(late.states, same.states, atol=1e-9)
    assert late.outcome == same.outcome
    n = min(len(early.states), len(late.states))
    assert np.abs(early.states[:n] - late.states[:n]).max() > 1e-3


@pytest.mark.parametrize("planner", ["rrt", "astar"])
@pytest.mark.parametrize("scene", [OPEN, WALLED], ids=["open", "one-box"])
def test_planners_solve_simple_scenes(net, planner, scene):
    problem = Problem(scene, START, GOAL)
    result = plan(problem, planner, net, seed=0, time_limit=60)
    assert result.success, result.message
    traj = result.trajectory
    np.testing.assert_allclose(traj[0, 1:4], START, atol=1e-9)
    assert math.hypot(traj[-1, 1] - GOAL[0], traj[-1, 2] - GOAL[1]) <= 0.5
    assert verify_trajectory(traj, problem).ok
    assert result.time_to_reach == pytest.approx(traj[-1, 0]) and result.time_to_reach > 52 / 4.0
    assert result.samples >= 1 and result.rollouts >= 2 and result.runtime > 0


def test_plans_are_reproducible_by_seed(net):
    problem = Problem(WALLED, START, GOAL)
    a, b = plan(problem, "rrt", net, seed=3), plan(problem, "rrt", net, seed=3)
    assert a.success and b.success
    np.testing.assert_array_equal(a.trajectory, b.trajectory)
    assert a.samples == b.samples


def test_plan_among_moving_cars_is_verified_and_replays_in_pymunk(net, tmp_path):
    from planners.show import plot_plan, replay

    problem = Problem.from_scene("map2-dyn-20", 0)
    result = plan(problem, "rrt", net, seed=0, time_limit=60)
    assert result.success, result.message
    record = result.to_json(problem, tmp_path / "plan.json")
    assert np.asarray(record["npc_poses"]["poses"]).shape == (20, len(result.trajectory), 3)
    assert verify_record(json.loads((tmp_path / "plan.json").read_text())).ok
    summary = replay(problem, result)
    assert summary["is_success"] and not summary["is_collision"]
    assert summary["largest_state_difference"] < 1e-6
    assert plot_plan(problem, result, tmp_path / "plan.png").stat().st_size > 10_000


def test_faulty_path_is_pruned_not_returned(net):
    """A plan the verifier rejects is never returned: plant a tree edge through a box."""
    problem = Problem(WALLED, START, GOAL)
    from planners.rrt import POLAMPRRT, RRTSettings

    search = POLAMPRRT(problem, net, RRTSettings(seed=0))
    seg = RLSteer(net, Problem(OPEN, START, GOAL)).steer(np.array([START + [0, 0]]), [0],
                                                          np.array([[40.0, 20.0, 0.0, 0, 0]]))[0]
    assert seg.reached  # in the open: straight through where WALLED has its box
    bad = search.tree.add(0, seg)
    steer = RLSteer(net, Problem(OPEN, seg.end, GOAL))
    goal_seg = steer.steer(seg.end[None], [seg.last_step], np.array([GOAL + [0, 0]]))[0]
    assert goal_seg.reached
    assert not search._accept(bad, goal_seg)
    assert not search.tree.alive[bad] and "static box 0" in search.rejected[0]


# ----------------------------------------------------------------- bad input
def test_start_in_a_box_is_an_error():
    with pytest.raises(PlanningError, match="start .* inside an obstacle"):
        Problem(WALLED, [35.0, 20.0, 0.0], GOAL)


def test_goal_outside_the_map_is_an_error():
    with pytest.raises(PlanningError, match="goal .* outside the map"):
        Problem(OPEN, START, [69.5, 20.0, 0.0])


def test_start_on_a_moving_car_is_an_error():
    scene = scenarios.load("map2-dyn-20")
    npc = scene.tasks[0].npcs[0]
    with pytest.raises(PlanningError, match="moving car"):
        Problem(scene, npc.state, scene.tasks[0].goal, scene.tasks[0].npcs)


def test_malformed_state_is_an_error():
    with pytest.raises(PlanningError, match="start must be"):
        Problem(OPEN, [1.0, 2.0], GOAL)
    with pytest.raises(PlanningError, match="finite"):
        Problem(OPEN, [np.nan, 2.0, 0.0], GOAL)


def test_checkpoint_of_the_wrong_spaces_is_refused():
    from stable_baselines3 import PPO

    other = PPO("MlpPolicy", "Pendulum-v1", device="cpu")
    with pytest.raises(PlanningError, match="takes 3 observations, the env gives 49"):
        RLSteer(PolicyNet(other), Problem(OPEN, START, GOAL))


def test_a_problem_is_observed_as_the_policy_was_trained():
    """A problem built with the default env (no lidar prediction) is planned with the moving-car
    policy as that policy observes it: 127 inputs, the beams cast again against the cars 1 s and
    2 s ahead; a problem whose own config asks for another prediction is refused, naming both."""
    from agents.policy import DYNAMIC

    moving = policy_net(DYNAMIC)
    plain = Problem(OPEN, START, GOAL)
    seen = plain.for_policy(env_config_for(moving))
    assert plain.observation_space.shape == (49,) and seen.observation_space.shape == (127,)
    assert seen.config == {"lidar": {"predict": [1.0, 2.0]}} and np.array_equal(seen.goal, plain.goal)
    assert seen.for_policy(env_config_for(moving)) is seen  # nothing to change
    assert plain.for_policy(env_config_for(policy_net(STATIC))) is plain
    result = plan(plain, "rrt", moving, max_samples=50, time_limit=None)
    assert result.success and verify_trajectory(result.trajectory, plain).ok
    with pytest.raises(PlanningError, match=r"sets lidar to \{'predict': \[1.0\]\}.*trained with"):
        Problem(OPEN, START, GOAL, config={"lidar": {"predict": [1.0]}}).for_policy(env_config_for(moving))


def test_a_speed_in_the_tolerance_refuses_a_fast_arrival(net):
    """(m, rad) takes the car wherever it comes within reach; (m, rad, m/s) only where it is also
    that slow (node_speed: nodes at rest), checked here against the states by hand."""
    steer = RLSteer(net, Problem(OPEN, START, GOAL))
    start, target = np.array([START + [0, 0]]), np.array([[28.0, 20.0, 0.0, 0.0, 0.0]])
    fast = steer.steer(start, [0], target, (2.0, math.pi / 6), 200)[0]
    assert fast.reached and abs(fast.states[-1, 3]) > 1.0  # the static policy drives through at speed
    slow = steer.steer(start, [0], target, (2.0, math.pi / 6, 0.5), 200)[0]
    within = [math.dist(s[:2], target[0, :2]) <= 2.0 and abs(s[2]) <= math.pi / 6 and abs(s[3]) <= 0.5
              for s in slow.states]
    assert len(slow.controls) > len(fast.controls)
    assert not any(within[:-1]) and within[-1] == slow.reached
    with pytest.raises(PlanningError, match="node_speed"):
        plan(Problem(OPEN, START, GOAL), "rrt", net, node_speed=-1.0)


def test_with_node_speed_every_node_is_a_stop(net):
    """node_speed: each extension that arrives brakes on to v = 0, so each node of the plan is a
    row at rest reached by one braking row, a = -v / dt within a_max (a gear may change there)."""
    problem = Problem(OPEN, START, GOAL)
    result = plan(problem, "rrt", net, node_speed=0.5, seed=0, time_limit=None, max_samples=300)
    assert result.success, result.message
    edges = int(result.message.split("(")[1].split()[0])  # "reached the goal (4 edges)"
    _, v, a = result.trajectory[:, 0], result.trajectory[:, 4], result.trajectory[:, 6]
    dt, a_max = problem.limits.dt, problem.limits.a_max
    brakes = [k for k in range(1, len(v)) if v[k - 1] > 1e-9 and abs(v[k]) < 1e-9
              and abs(a[k - 1] * dt + v[k - 1]) < 1e-9 and abs(a[k - 1]) <= a_max]
    assert edges >= 2 and len(brakes) >= edges - 1  # every node but the goal, which the last edge reaches


def test_zero_time_budget_is_a_clean_no_plan(net):
    result = plan(Problem(OPEN, START, GOAL), "rrt", net, time_limit=0)
    assert not result.success and "time budget" in result.message and len(result.trajectory) == 0
    with pytest.raises(PlanningError, match="time_limit"):
        plan(Problem(OPEN, START, GOAL), "rrt", net, time_limit=-1)


def test_unreachable_goal_is_a_clean_no_plan(net):
    """The goal sits in a closed pen of boxes."""
    pen = (Box(60.0, 24.0, 0.0, 10.0, 1.0), Box(60.0, 16.0, 0.0, 10.0, 1.0),
           Box(55.5, 20.0, 0.0, 1.0, 7.0), Box(64.5, 20.0, 0.0, 1.0, 7.0))
    problem = Problem(Scene("pen", (70.0, 40.0), boxes=pen), START, [58.5, 20.0, 0.0])
    for planner in ("rrt", "astar"):
        result = plan(problem, planner, net, max_samples=60, time_limit=30)
        assert not result.success and ("no plan" in result.message or "ran out of states" in result.message)


def test_default_policy_is_the_shipped_moving_car_one():
    """39 beams, 10 features and the beams cast again 1 s and 2 s ahead, which its file records."""
    assert policy_net(None).n_inputs == 39 + 10 + 2 * 39
    assert env_config_for(policy_net(None)) == {"lidar": {"predict": [1.0, 2.0]}}


def test_stitch_keeps_the_clock():
    from planners.steer import Segment

    a = Segment(np.zeros((3, 5)), np.ones((2, 2)), 10, "reached")
    b = Segment(np.zeros((2, 5)), 2 * np.ones((1, 2)), 12, "reached")
    traj = stitch([a, b], 0.1)
    np.testing.assert_allclose(traj[:, 0], [1.0, 1.1, 1.2, 1.3])
    np.testing.assert_allclose(traj[:, 6], [1, 1, 2, 0])


def test_steer_with_lidar_deltas_is_an_episode_of_the_env():
    """A policy over the observation with the ranges' deltas (untrained: any fixed net will do)
    steers exactly as the batched env with lidar.deltas runs it; env_config_for finds the option."""
    import torch
    from stable_baselines3 import PPO

    from polamp_env.sb3 import PolampVecEnv

    config = {"scene": "map2-dyn-20", "task_index": 0, "lidar": {"deltas": True}}
    torch.manual_seed(0)
    model = PPO("MlpPolicy", PolampVecEnv(BatchedParkingEnv(2, config)), device="cpu", seed=0)
    net = PolicyNet(model)
    assert env_config_for(net) == {"lidar": {"deltas": True}}
    problem = Problem.from_scene("map2-dyn-20", 0, config=env_config_for(net))
    segment = RLSteer(net, problem).steer(problem.start[None], [0], problem.goal[None], max_steps=60)[0]
    env = BatchedParkingEnv(1, config)
    env.reset_one(0, scenarios.load("map2-dyn-20").tasks[0], 0)
    obs, states = env.observations(), [env.state[0].copy()]
    for _ in range(len(segment.controls)):
        obs, _, terminated, truncated, _ = env.step(model.predict(obs, deterministic=True)[0])
        if terminated[0] or truncated[0]:
            break
        states.append(env.state[0].copy())
    n = min(len(states), len(segment.states))
    assert n > 5
    np.testing.assert_allclose(segment.states[:n], np.array(states)[:n], atol=1e-5)


def test_hold_brakes_to_a_stop_and_is_checked_against_npcs(net):
    """A hold from 3 m/s stops in 0.6 s (a = -5 m/s^2): each step drives at its new speed, so
    0.1 s x (2.5 + 2 + 1.5 + 1 + 0.5) = 0.75 m, hand-computed; it passes the verifier; an NPC
    driving into the waiting car makes it a collision."""
    from scenarios.scene import NPCScript

    start = np.array([20.0, 20.0, 0.0, 3.0, 0.0])
    problem = Problem(OPEN, start, [40.0, 20.0, 0.0])
    held = RLSteer(net, problem).hold(start[None], [0], 2.0)[0]
    assert held.reached and len(held.controls) == 20
    assert held.end[3] == 0.0 and held.end[0] == pytest.approx(20.0 + 0.75, abs=1e-9)
    assert held.states[6, 3] == 0.0 and held.states[5, 3] == pytest.approx(0.5)
    traj = stitch([held], 0.1)
    from planners.verify import verify
    assert verify(traj, OPEN.size, np.zeros((0, 5)), np.zeros((0, len(traj), 3)), traj[-1, 1:6]).ok
    oncoming = NPCScript(np.array([34.0, 20.0, math.pi, 4.0, 0.0]), np.zeros((1, 2)))  # reaches us in ~2 s
    blocked = Problem(OPEN, start, [40.0, 20.0, 0.0], (oncoming,))
    assert RLSteer(net, blocked).hold(start[None], [0], 3.0)[0].outcome == "collision"


def test_astar_with_wait_plans_among_moving_cars(net):
    problem = Problem.from_scene("map2-dyn-20", 0)
    result = plan(problem, "astar", net, wait=2.0, time_limit=60)
    assert result.success, result.message
    assert verify_trajectory(result.trajectory, problem).ok


def test_waiting_lets_a_crossing_car_pass(net):
    """An NPC creeps north across the car's straight line at 1 m/s: its body (rear axle 0.65 m
    from the back, 3.15 m from the front) covers the car's lane y in [19, 21] from t = 1.85 s
    to t = 7.65 s, hand-computed, just when the car would get there. Driving at once collides;
    with an 8 s wait the planner's first goal attempt (from the start) stands, then drives."""
    from scenarios.scene import NPCScript

    creeper = NPCScript(np.array([20.0, 14.0, math.pi / 2, 1.0, 0.0]), np.zeros((40, 2)))
    problem = Problem(OPEN, [8.0, 20.0, 0.0], [30.0, 20.0, 0.0], (creeper,))
    direct = RLSteer(net, problem).steer(problem.start[None], [0], problem.goal[None])[0]
    assert direct.outcome == "collision"
    assert not plan(problem, "rrt", net, max_samples=0).success
    for planner in ("rrt", "astar"):
        result = plan(problem, planner, net, wait=8.0, max_samples=0)
        assert result.success, result.message
        assert verify_trajectory(result.trajectory, problem).ok
        standing = result.trajectory[:, 4] == 0.0
        assert standing[:80].all() and not standing[90:].all()
