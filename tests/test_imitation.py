"""Expert demonstrations and behaviour cloning.

The expert's demonstration is replayed in the other simulator (the pymunk env) and must reach
the goal there without a collision; behaviour cloning must fit a known mapping.
"""

import math

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import PPO

import polamp_env  # noqa: F401  (registers polamp-parking-v0)
from agents.imitation import behaviour_clone
from planners.expert import expert_demos
from polamp_env.batched import BatchedParkingEnv
from polamp_env.sb3 import PolampVecEnv
from scenarios.scene import NPCScript, Scene, Task

CENTER_OFFSET = 3.8 / 2 - 0.65


def crossing_scene() -> Scene:
    """A goal 20 m ahead; a car crosses the line between at 2 m/s, 8 m ahead of the start."""
    npc = NPCScript([15.0, 4.0 - CENTER_OFFSET, math.pi / 2, 2.0, 0.0], np.zeros((1, 2)))
    task = Task(np.array([5.0, 12.0, 0.0, 0.0, 0.0]), np.array([25.0, 12.0, 0.0, 0.0, 0.0]), (npc,))
    return Scene("crossing", (40.0, 24.0), (), (task,))


def test_expert_demonstration_replays_to_the_goal_in_the_pymunk_env():
    scene = crossing_scene()
    # a long budget: on a cold numba cache the expert's first search also compiles its kernels (~15 s)
    demos = expert_demos([scene], {}, time_limit=120.0, progress=False)
    assert demos.tasks[0]["solved"] and demos.tasks[0]["reached"]
    assert demos.obs.shape == (len(demos.actions), 49) and np.all(np.abs(demos.actions) <= 1.0)
    env = gym.make("polamp-parking-v0", config={"scene": scene, "task_index": 0})
    obs, _ = env.reset(seed=0)
    np.testing.assert_allclose(obs, demos.obs[0], atol=1e-5)  # the same first observation
    for k, action in enumerate(demos.actions):
        obs, _, terminated, truncated, info = env.step(action)
        assert not info["is_collision"], k
        if terminated or truncated:
            break
    assert info["is_success"] and k == len(demos.actions) - 1


def test_behaviour_cloning_fits_the_policy_mean_to_the_demonstrations():
    venv = PolampVecEnv(BatchedParkingEnv(4, {}))
    model = PPO("MlpPolicy", venv, n_steps=8, batch_size=32, seed=0, device="cpu", policy_kwargs={"net_arch": [64]})
    rng = np.random.default_rng(0)
    obs = rng.uniform(-1, 1, (2000, 49)).astype(np.float32)
    actions = (0.5 * obs[:, :2] - 0.3 * obs[:, 40:42]).astype(np.float32)  # a linear expert
    log_std = model.policy.log_std.detach().clone()
    losses = behaviour_clone(model, obs, actions, epochs=60, batch_size=256, learning_rate=1e-3, progress=False)
    assert losses[-1] < 0.1 * losses[0]
    predicted, _ = model.predict(obs[:200], deterministic=True)
    assert np.abs(predicted - actions[:200]).mean() < 0.05
    assert np.array_equal(model.policy.log_std.detach(), log_std)  # the action noise is PPO's to keep


def test_behaviour_cloning_refuses_mismatched_demonstrations():
    model = PPO("MlpPolicy", PolampVecEnv(BatchedParkingEnv(2, {})), n_steps=8, batch_size=16, device="cpu")
    with pytest.raises(ValueError, match="observations must be"):
        behaviour_clone(model, np.zeros((10, 48)), np.zeros((10, 2)), progress=False)
    with pytest.raises(ValueError, match="actions must be"):
        behaviour_clone(model, np.zeros((10, 49)), np.zeros((10, 3)), progress=False)
    with pytest.raises(ValueError, match="finite"):
        behaviour_clone(model, np.full((10, 49), np.nan), np.zeros((10, 2)), progress=False)


def test_a_frozen_actor_leaves_the_policy_as_it_was_while_the_critic_learns():
    from agents.train import actor_parameters

    model = PPO("MlpPolicy", PolampVecEnv(BatchedParkingEnv(4, {})), n_steps=64, batch_size=64, seed=0,
                device="cpu", policy_kwargs={"net_arch": [32]})
    actor = [p.detach().clone() for p in actor_parameters(model)]
    critic = [p.detach().clone() for p in model.policy.value_net.parameters()]
    for p in actor_parameters(model):
        p.requires_grad_(False)
    model.learn(256)
    assert all(torch.equal(a, p) for a, p in zip(actor, actor_parameters(model)))
    assert not all(torch.equal(c, p) for c, p in zip(critic, model.policy.value_net.parameters()))


def test_cloning_during_ppo_pulls_the_policy_mean_to_the_expert():
    """PPO with ``BCRegulariser`` (learning rate 0 for PPO's own update, so only the cloning moves
    the actor) must fit a constant expert action."""
    from agents.imitation import BCRegulariser

    model = PPO("MlpPolicy", PolampVecEnv(BatchedParkingEnv(4, {})), n_steps=16, batch_size=64, seed=0,
                device="cpu", learning_rate=0.0, policy_kwargs={"net_arch": [32]})
    rng = np.random.default_rng(1)
    obs = rng.uniform(-1, 1, (500, 49)).astype(np.float32)
    actions = np.tile(np.array([[0.6, -0.4]], np.float32), (500, 1))
    before, _ = model.predict(obs[:100], deterministic=True)
    assert np.abs(before - actions[:100]).mean() > 0.3
    cloning = BCRegulariser(obs, actions, steps=20, batch_size=64, learning_rate=1e-2, seed=0)
    model.learn(64 * 10, callback=cloning)  # 10 rollouts of 64 steps: 200 cloning steps
    predicted, _ = model.predict(obs[:100], deterministic=True)
    assert np.abs(predicted - actions[:100]).mean() < 0.03


def test_cloning_during_ppo_refuses_mismatched_demonstrations_and_bad_settings(tmp_path):
    from agents.imitation import BCRegulariser
    from agents.settings import train_settings

    model = PPO("MlpPolicy", PolampVecEnv(BatchedParkingEnv(2, {})), n_steps=8, batch_size=16, device="cpu")
    with pytest.raises(ValueError, match="observations must be"):
        model.learn(16, callback=BCRegulariser(np.zeros((10, 48)), np.zeros((10, 2)), steps=1))
    with pytest.raises(ValueError, match="steps and batch size"):
        BCRegulariser(np.zeros((10, 49)), np.zeros((10, 2)), steps=0)
    with pytest.raises(ValueError, match="needs both bc_demos"):
        train_settings(bc_steps=4).check()
    with pytest.raises(ValueError, match="needs both bc_demos"):
        train_settings(bc_demos=str(tmp_path / "demos.npz")).check()
    with pytest.raises(ValueError, match="no such file"):
        train_settings(bc_demos=str(tmp_path / "demos.npz"), bc_steps=4).check()
    np.savez(tmp_path / "demos.npz", obs=np.zeros((3, 49)), actions=np.zeros((3, 2)))
    train_settings(bc_demos=str(tmp_path / "demos.npz"), bc_steps=4).check()
    with pytest.raises(ValueError, match="DDPG has no such option"):
        train_settings(algo="ddpg", bc_demos=str(tmp_path / "demos.npz"), bc_steps=4).check()


def test_the_expert_drives_the_training_envs_car_reverse_gear_included():
    """A reverse-in task (the goal faces out of its stall) has no forward-only path: the expert
    solves it only in an env with reverse gear, and its demonstration backs up."""
    from planners.problem import PlanningError
    from polamp_env.config import FEATURES
    from scenarios.lots import stall_lot

    lot = stall_lot(np.random.default_rng(3), rows=2, stalls_per_row=8, tasks={"reverse-in": 1})
    with pytest.raises(PlanningError, match="solved none"):
        expert_demos([lot], {"max_steps": 300}, time_limit=3.0, progress=False)
    demos = expert_demos([lot], {"reverse": True, "max_steps": 300}, time_limit=10.0, progress=False)
    assert demos.tasks[0]["solved"] and demos.tasks[0]["reached"]
    speed = demos.obs[:, 39 + FEATURES.index("v")]  # after the 39 lidar beams: v / v_max
    assert speed.min() < -0.1, "the demonstration never backs up"


def test_imitation_from_two_stages_drives_each_in_its_own_env(tmp_path, monkeypatch):
    """``polamp imitate --stage a,b``: each stage's tasks are demonstrated in that stage's env (a's
    ends its episodes after 5 steps, b's does not), at most tasks_per_stage of each; the record
    validates each stage, bc.zip says it drives with reverse gear, and stages of two cars (one
    without reverse gear) are refused."""
    import polamp.imitate as imitate_module
    from agents.policy import load_policy, trained_env_config
    from agents.stages import Stage
    from planners.expert import Demos
    from polamp.imitate import ImitationSettings, imitate
    from scenarios.lots import stall_lot

    forward = crossing_scene()
    lot = stall_lot(np.random.default_rng(3), rows=2, stalls_per_row=8, tasks={"reverse-in": 1})
    stages = {"a": Stage("a", [forward, forward], [forward], 0.9, {"reverse": True, "max_steps": 5}),
              "b": Stage("b", [lot], [lot], 0.9, {"reverse": True}),
              "c": Stage("c", [lot], [lot], 0.9)}
    monkeypatch.setattr(imitate_module, "stage", stages.__getitem__)
    settings = ImitationSettings(stage="a,b", tasks_per_set=5, tasks_per_stage=1, expert_time_limit=60.0, epochs=2)
    record = imitate(tmp_path, settings, log=lambda *_: None)
    tasks = Demos.load(tmp_path / "demos.npz").tasks
    assert [t["scene"] for t in tasks] == ["crossing", lot.name]  # one task a stage, the set listed twice once
    assert not tasks[0]["reached"]  # cut at a's 5 steps
    assert tasks[1]["solved"] and tasks[1]["reached"]  # the reverse-in task, in b's env with reverse gear
    assert sorted(record["validation_after"]) == ["a 0.3 m", "a 1 m", "b 0.3 m", "b 1 m"]
    assert set(record["outcomes_after"]["b 1 m"]) == {"collision", "reversed"}
    assert trained_env_config(load_policy(tmp_path / "bc.zip")) == {"reverse": True}
    with pytest.raises(ValueError, match="other settings"):
        imitate(tmp_path, ImitationSettings(stage="a"), log=lambda *_: None)
    with pytest.raises(ValueError, match="different cars"):
        imitate(tmp_path / "mixed", ImitationSettings(stage="b,c"), log=lambda *_: None)
