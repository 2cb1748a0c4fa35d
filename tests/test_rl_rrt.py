"""The RL-RRT baseline: DDPG training on the PPO curriculum (resumable, a run keeps its
algorithm), DDPG checkpoints loaded full and weights only, RL-Steer running a DDPG actor
exactly as SB3 predicts it, and the "rl-rrt" planner: it plans with a DDPG policy and refuses a
PPO one (and POLAMP's planners a DDPG one)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
from stable_baselines3 import DDPG, PPO

import polamp_env.config as env_config
from agents.policy import STATIC, load_policy, write_weights_only
from agents.settings import train_settings
from agents.train import train
from planners import PlanningError, Problem, plan
from planners.search import verify_trajectory
from planners.steer import PolicyNet
from polamp import sweeps
from polamp_env.batched import BatchedParkingEnv
from polamp_env.config import FEATURES
from polamp_env.sb3 import PolampVecEnv
from scenarios.scene import Box, Scene

N_BEAMS = 39
DX, DY, GAMMA = (N_BEAMS + FEATURES.index(k) for k in ("dx", "dy", "gamma"))
QUIET = {"log": lambda *a: None}


def ddpg_model(seed: int = 0) -> DDPG:
    """A fresh DDPG on the env's spaces (its replay buffer one transition: it is never trained)."""
    env = PolampVecEnv(BatchedParkingEnv(1, {}))
    return DDPG("MlpPolicy", env, buffer_size=1, seed=seed, device="cpu", policy_kwargs={"net_arch": [256, 256]})


def scripted_ddpg() -> DDPG:
    """A DDPG actor with hand-set weights: full throttle towards a goal ahead (a = tanh(5 dx)) and
    steering onto it (omega = tanh(5 dy - 3 gamma)), through its ReLU layers as +/- halves."""
    model = ddpg_model()
    first, second, last = (m for m in model.policy.actor.mu if isinstance(m, torch.nn.Linear))
    with torch.no_grad():
        for layer in (first, second, last):
            layer.weight.zero_()
            layer.bias.zero_()
        first.weight[0, DX], first.weight[1, DX] = 1.0, -1.0
        first.weight[2, DY], first.weight[2, GAMMA] = 5.0, -3.0
        first.weight[3, DY], first.weight[3, GAMMA] = -5.0, 3.0
        for k in range(4):
            second.weight[k, k] = 1.0
        last.weight[0, 0], last.weight[0, 1] = 5.0, -5.0
        last.weight[1, 2], last.weight[1, 3] = 1.0, -1.0
    return model


# ------------------------------------------------------------- the steer
def test_policy_net_runs_a_ddpg_actor_as_predict_does(rng):
    model = ddpg_model(seed=3)
    with torch.no_grad():  # larger weights than SB3's initialisation, so the tanh saturates somewhere
        for m in model.policy.actor.mu:
            if isinstance(m, torch.nn.Linear):
                m.weight.mul_(4.0)
    net = PolicyNet(model)
    assert net.algo == "ddpg" and list(net.activations) == [1, 1, 0]  # ReLU, ReLU, Tanh
    obs = rng.uniform(-1, 1, (64, 49)).astype(np.float32)
    obs[:, :N_BEAMS] = rng.uniform(0, 1, (64, N_BEAMS))
    expected = model.predict(obs, deterministic=True)[0]
    assert np.abs(expected).max() > 0.9  # the saturated range is exercised
    np.testing.assert_allclose(net.act(obs), expected, atol=1e-5)
    assert PolicyNet(load_policy(STATIC)).algo == "ppo"


def test_the_scripted_actor_does_what_its_weights_say():
    obs = np.zeros((3, 49), dtype=np.float32)
    obs[:, DX] = [1.0, 1.0, -0.2]
    obs[:, DY] = [0.0, 0.2, 0.0]
    act = PolicyNet(scripted_ddpg()).act(obs)
    np.testing.assert_allclose(act, [[math.tanh(5.0), 0.0], [math.tanh(5.0), math.tanh(1.0)],
                                     [math.tanh(-1.0), 0.0]], atol=1e-6)


# ------------------------------------------------------------- checkpoints
def test_ddpg_checkpoints_load_full_and_weights_only(tmp_path, rng):
    model = ddpg_model(seed=1)
    model.save(tmp_path / "full.zip")
    write_weights_only(tmp_path / "full.zip", tmp_path / "weights.zip")
    spaces = env_config.spaces(env_config.default_config())
    obs = rng.uniform(0, 1, (8, 49)).astype(np.float32)
    for name in ("full.zip", "weights.zip"):
        loaded = load_policy(tmp_path / name, *spaces)
        assert type(loaded) is DDPG
        np.testing.assert_array_equal(loaded.predict(obs)[0], model.predict(obs)[0])
    import zipfile

    with zipfile.ZipFile(tmp_path / "weights.zip") as z:
        assert not [n for n in z.namelist() if n.endswith(".optimizer.pth")]


# ------------------------------------------------------------- training
TINY = dict(n_envs=8, batch_size=64, eval_every=512, stage_budget=512, stages=("empty",), n_empty_tasks=200,
            learning_starts=256, buffer_size=2000, gradient_steps=2)


def test_a_tiny_ddpg_run_resumes_with_its_replay_buffer(tmp_path):
    settings = train_settings(algo="ddpg", orientation=False, **TINY)
    state = train(tmp_path / "run", settings, **QUIET)
    assert state["timesteps"] >= 512 and state["settings"]["algo"] == "ddpg"
    assert all(t[1] == math.pi for t in state["tolerances"])  # no heading in any tolerance step
    written = {p.name for p in (tmp_path / "run").iterdir()}
    assert {"latest.zip", "replay.pkl", "best-empty.zip", "state.json"} <= written
    model = load_policy(tmp_path / "run" / "latest.zip")
    assert type(model) is DDPG and model.polamp_env_config == {}
    # resumed with the default algo and orientation: the run's own (ddpg, no heading) win
    more = train_settings(**{**TINY, "stage_budget": 1024})
    state2 = train(tmp_path / "run", more, **QUIET)
    assert state2["timesteps"] >= 1024 and len(state2["history"]) == 2 and state2["resumes"]
    assert type(load_policy(tmp_path / "run" / "latest.zip")) is DDPG


def test_a_ddpg_run_ships_as_weights_only_and_validates_as_it_trained(tmp_path):
    from agents.ship import ship

    train(tmp_path / "run", train_settings(algo="ddpg", orientation=False, **TINY), **QUIET)
    record = ship(tmp_path / "run", "empty", command="test", out=tmp_path / "ddpg.zip")
    assert record["validation_config"]["goal_tolerance"] == {"distance": 0.3, "heading": math.pi}
    shipped = load_policy(tmp_path / "ddpg.zip")
    assert type(shipped) is DDPG and PolicyNet(shipped).algo == "ddpg"


def test_a_ppo_run_resumes_as_ppo(tmp_path):
    """A resume asking for another algorithm or orientation is refused; leaving them out, it goes on as PPO."""
    ppo = dict(n_envs=8, n_steps=64, batch_size=512, eval_every=512, stage_budget=512, stages=("empty",),
               n_empty_tasks=200)
    train(tmp_path / "run", train_settings(**ppo), **QUIET)
    with pytest.raises(ValueError, match="was started with algo = 'ppo'; this call asks for 'ddpg'"):
        train(tmp_path / "run", train_settings(**{**ppo, "algo": "ddpg", "stage_budget": 1024}), **QUIET)
    with pytest.raises(ValueError, match="was started with orientation = True; this call asks for False"):
        train(tmp_path / "run", train_settings(**{**ppo, "orientation": False, "stage_budget": 1024}), **QUIET)
    state = train(tmp_path / "run", train_settings(**{**ppo, "stage_budget": 1024}), **QUIET)
    assert state["timesteps"] >= 1024 and type(load_policy(tmp_path / "run" / "latest.zip")) is PPO


def test_bad_training_settings_are_refused(tmp_path):
    with pytest.raises(ValueError, match="unknown algo 'sac'"):
        train(tmp_path / "a", train_settings(algo="sac"), **QUIET)
    with pytest.raises(ValueError, match="critic_warmup freezes PPO's actor"):
        train(tmp_path / "b", train_settings(algo="ddpg", critic_warmup=100), **QUIET)
    with pytest.raises(ValueError, match="DDPG needs buffer_size > 0"):
        train(tmp_path / "c", train_settings(algo="ddpg", gradient_steps=0), **QUIET)
    assert not (tmp_path / "a" / "state.json").exists()


# ------------------------------------------------------------- the planner
OPEN = Scene("open", (70.0, 30.0))
# the goal inside a closed box: no way in
PEN = Scene("pen", (70.0, 40.0), boxes=(Box(60.0, 24.0, 0.0, 10.0, 1.0), Box(60.0, 16.0, 0.0, 10.0, 1.0),
                                        Box(55.5, 20.0, 0.0, 1.0, 7.0), Box(64.5, 20.0, 0.0, 1.0, 7.0)))


@pytest.fixture(scope="module")
def scripted() -> PolicyNet:
    return PolicyNet(scripted_ddpg())


def test_rl_rrt_drives_a_scripted_actor_to_a_goal_straight_ahead(scripted):
    """20 m straight ahead, within D: the first goal attempt is the plan. The actor floors it
    (5 m/s^2 to the 4 m/s cap: 1.6 m in 0.8 s, then 0.4 m a step), so it passes within 0.5 m
    of the goal after 5.4 s, on the line y = 15, heading 0."""
    problem = Problem(OPEN, [10.0, 15.0, 0.0], [30.0, 15.0, 0.0])
    result = plan(problem, "rl-rrt", scripted, seed=0, time_limit=20)
    assert result.success and result.planner == "RL-RRT", result.message
    traj = result.trajectory
    assert verify_trajectory(traj, problem).ok
    assert np.abs(traj[:, 2] - 15.0).max() < 1e-6 and np.abs(traj[:, 3]).max() < 1e-9
    assert result.time_to_reach == pytest.approx(5.4, abs=0.15) and result.samples == 0
    assert abs(traj[-1, 1] - 30.0) <= 0.5


def test_rl_rrt_grows_a_tree_to_a_far_goal_or_fails_cleanly(scripted):
    far = Problem(OPEN, [5.0, 15.0, 0.0], [60.0, 15.0, 0.0])  # 55 m: beyond D, so the tree must grow
    result = plan(far, "rl-rrt", scripted, seed=0, time_limit=30, max_samples=200)
    assert result.success, result.message
    assert result.samples >= 1 and verify_trajectory(result.trajectory, far).ok
    penned = plan(Problem(PEN, [8.0, 20.0, 0.0], [60.0, 20.0, 0.0]), "rl-rrt", scripted, max_samples=20,
                  time_limit=10)
    assert not penned.success and penned.trajectory.shape == (0, 8)
    assert "sample limit" in penned.message or "time budget" in penned.message


def test_each_planner_takes_only_its_algorithm(scripted, tmp_path):
    problem = Problem(OPEN, [10.0, 15.0, 0.0], [30.0, 15.0, 0.0])
    with pytest.raises(PlanningError, match="RL-RRT steers with a DDPG policy; this is a PPO policy: plan it with "
                                            r"the POLAMP planners"):
        plan(problem, "rl-rrt", STATIC)
    with pytest.raises(PlanningError, match="RL-RRT steers with a DDPG policy and none ships with the package"):
        plan(problem, "rl-rrt")
    for planner in ("rrt", "astar", "rrt+wait"):
        with pytest.raises(PlanningError, match=r"steers with a PPO policy; this is a DDPG policy: plan it with "
                                                r"rl-rrt"):
            plan(problem, planner, scripted)
    with pytest.raises(PlanningError, match="unknown setting 'k_rho' for rl-rrt"):
        plan(problem, "rl-rrt", scripted, k_rho=1.0)
    with pytest.raises(PlanningError, match="^max_samples must be a whole number >= 0, got -1"):
        plan(problem, "rl-rrt", scripted, max_samples=-1)


def test_the_cli_asks_rl_rrt_for_a_ddpg_checkpoint(tmp_path, capsys):
    from polamp.cli import main

    out = str(tmp_path / "p")
    assert main(["plan", "--planner", "rl-rrt", "--out", out]) == 2
    err = capsys.readouterr().err
    assert "RL-RRT steers with a DDPG policy and none ships with the package: give a checkpoint" in err
    assert main(["plan", "--planner", "rl-rrt", "--checkpoint", str(STATIC), "--out", out]) == 2
    assert "RL-RRT steers with a DDPG policy; this is a PPO policy" in capsys.readouterr().err
    scripted_ddpg().save(tmp_path / "ddpg.zip")
    assert main(["plan", "--planner", "rrt", "--checkpoint", str(tmp_path / "ddpg.zip"), "--out", out]) == 2
    assert "POLAMP-RRT steers with a PPO policy; this is a DDPG policy" in capsys.readouterr().err


def test_a_sweep_refuses_a_ddpg_checkpoint_for_polamp_and_plans_rl_rrt_with_it(tmp_path):
    scripted_ddpg().save(tmp_path / "ddpg.zip")
    query = {"scene": "map1", "task": 0, "seed": 0}
    with pytest.raises(PlanningError, match="POLAMP-RRT steers with a PPO policy; this is a DDPG policy"):
        sweeps.run_sweep([{**query, "planner": "rrt"}], tmp_path / "a.jsonl", tmp_path / "ddpg.zip", 1.0)
    assert not (tmp_path / "a.jsonl").exists() or not (tmp_path / "a.jsonl").read_text()
    (row,) = sweeps.run_sweep([{**query, "planner": "rl-rrt"}], tmp_path / "b.jsonl", tmp_path / "ddpg.zip", 1.0)
    assert row["planner_name"] == "RL-RRT" and row["runtime_s"] <= 3.0


# ------------------------------------------------------------- the DDPG table
@pytest.fixture(scope="module")
def ddpg_table():
    from conftest import _benchmark

    yield from _benchmark("ddpg_table")


def test_the_table_sets_our_rows_beside_the_papers(ddpg_table, tmp_path):
    results = {"static-notheta": {"checkpoint": "runs/ddpg-static-notheta/best-static.zip", "tasks": 240,
                                  "success_rate": 0.975, "collision_rate": 0.0125, "timeout_rate": 0.0125,
                                  "trained_steps": 1_500_000, "evaluated": "2026-12-16"}}
    text = ddpg_table.table(results)
    lines = text.splitlines()
    assert lines[0].startswith("| Agent | Dynamic | Orientation | SR, % (ours) | SR, % (paper) |")
    assert lines[2] == ("| pi^st_w/o-theta | no | no | 97.5 | 99 | 1.2 | 240 | 1,500,000 | "
                        "`runs/ddpg-static-notheta/best-static.zip` |")
    assert lines[3] == "| pi^st_w-theta | no | yes | - | 32 | - | - | - | not trained yet |"
    assert lines[4].startswith("| pi^dyn_w/o-theta | yes | no | - | 28 |")
    assert lines[5].startswith("| pi^dyn_w-theta | yes | yes | - | 22 |")
    # the section lists the training commands of the three agents still missing, not the trained one's
    section = ddpg_table.section(results, tmp_path / "ddpg_table.json")
    assert "--run runs/ddpg-static --stages empty,static" in section
    assert "runs/ddpg-static-notheta --stages" not in section
    assert ("polamp train --algo ddpg --run runs/ddpg-dynamic-notheta --stages dynamic --init-from "
            "agents/checkpoints/ddpg/ddpg-static-notheta.zip --stage-budget 5000000 --no-orientation") in section
    # each training command is followed by shipping its best where the table and the dynamic twin look
    assert ("polamp ship --run runs/ddpg-static --stage static --out ddpg/ddpg-static.zip --command "
            '"polamp train --algo ddpg --run runs/ddpg-static --stages empty,static --stage-budget 5000000"') in section


def test_the_benchmark_evaluates_a_trained_agent_and_writes_the_table(ddpg_table, tmp_path):
    """A DDPG checkpoint where the static w/o-theta agent's run would leave it: evaluated on the
    240 static validation tasks at 0.3 m, any heading; the others are reported untrained."""
    (tmp_path / "runs" / "ddpg-static-notheta").mkdir(parents=True)
    scripted_ddpg().save(tmp_path / "runs" / "ddpg-static-notheta" / "best-static.zip")
    out, results = tmp_path / "BENCHMARKS.md", tmp_path / "ddpg_table.json"
    folders = ["--runs", str(tmp_path / "runs"), "--shipped", str(tmp_path / "shipped")]
    assert ddpg_table.main([*folders, "--results", str(results), "--out", str(out)]) == 0
    entry = json.loads(results.read_text())["static-notheta"]
    assert entry["tasks"] == 240 and 0 <= entry["success_rate"] <= 1 and entry["trained_steps"] is None
    assert entry["checkpoint"].endswith("runs/ddpg-static-notheta/best-static.zip")
    assert entry["success_rate"] + entry["collision_rate"] + entry["timeout_rate"] == pytest.approx(1.0)
    assert list(json.loads(results.read_text())) == ["static-notheta"]
    text = out.read_text()
    assert "<!-- ddpg_table:begin -->" in text and "| pi^st_w-theta | no | yes | - | 32 |" in text
    assert ddpg_table.main(["--report-only", "--results", str(results), "--out", str(out)]) == 0
    assert out.read_text() == text


def test_the_benchmark_evaluates_a_shipped_agent_before_its_run_folder(ddpg_table, tmp_path):
    """A shipped best (weights only, with its record) is what the table evaluates, and its record's
    lineage steps are the trained steps; the run folder's best beside it is not used."""
    from agents.policy import write_weights_only

    (tmp_path / "runs" / "ddpg-static").mkdir(parents=True)
    scripted_ddpg().save(tmp_path / "runs" / "ddpg-static" / "best-static.zip")
    shipped = tmp_path / "shipped" / "ddpg-static.zip"
    write_weights_only(tmp_path / "runs" / "ddpg-static" / "best-static.zip", shipped)
    shipped.with_suffix(".json").write_text(json.dumps({"timesteps": 1000, "init_steps": 500,
                                                        "lineage_timesteps": 1500}))
    results = tmp_path / "ddpg_table.json"
    assert ddpg_table.main(["--runs", str(tmp_path / "runs"), "--shipped", str(tmp_path / "shipped"),
                            "--results", str(results), "--out", str(tmp_path / "BENCHMARKS.md")]) == 0
    entry = json.loads(results.read_text())["static-theta"]
    assert entry["checkpoint"] == str(shipped) and entry["trained_steps"] == 1500 and entry["tasks"] == 240
