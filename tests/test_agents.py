"""Evaluation metrics against scripted policies; checkpoints with wrong spaces are refused;
a short PPO run on the batched env improves the return."""


import hashlib
import json
import re

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import PPO

import polamp_env.config as env_config
from agents.evaluate import evaluate, sb3_policy
from agents.policy import CheckpointError, load_policy
from agents.settings import train_settings
from agents.stages import empty_tasks
from agents.train import train
from polamp.cli import main
from scenarios.scene import Scene, Task


def straight_scene():
    # goal 6 m straight ahead: a policy holding a = 0.2 (1 m/s^2) ... then coasting gets there
    tasks = [Task([10, 10 + 5 * k, 0, 2.0, 0], [16, 10 + 5 * k, 0, 0, 0]) for k in range(4)]
    tasks.append(Task([30, 30, 0, 2.0, 0], [36, 30, 0, 0, 0]))  # the car hits the wall at x = 40 first?  no: goal first
    return Scene("straight", (40.0, 40.0), tasks=tuple(tasks))


def test_evaluation_of_scripted_policies():
    scene = straight_scene()
    coast = evaluate(lambda obs: np.zeros((len(obs), 2)), scene)
    # 2 m/s, 6 m: the rear axle is within 0.3 m after 2.85 s, i.e. at step 29 (5.8 m)
    assert coast.success_rate == 1.0 and coast.collision_rate == 0.0
    assert coast.mean_time_to_goal == pytest.approx(2.9)
    turn = evaluate(lambda obs: np.tile([0.0, 1.0], (len(obs), 1)), scene)
    assert turn.success_rate == 0.0
    wall = Scene("wall", (40.0, 40.0), tasks=(Task([30, 20, 0, 4.0, 0], [20, 10, 0, 0, 0]),))
    crash = evaluate(lambda obs: np.zeros((len(obs), 2)), wall)
    assert crash.collision_rate == 1.0 and crash.mean_time_to_goal is None
    stop = evaluate(lambda obs: np.tile([-1.0, 0.0], (len(obs), 1)), wall, {"max_steps": 20})
    assert stop.timeout_rate == 1.0 and stop.reversed_rate == 0.0  # forward only: braking stops at v = 0
    # with reverse gear the same braking backs up (from 4 m/s: below -0.5 m/s after 10 steps of -5 m/s^2)
    backs = evaluate(lambda obs: np.tile([-1.0, 0.0], (len(obs), 1)), wall, {"max_steps": 20, "reverse": True})
    assert backs.reversed_rate == 1.0
    short = evaluate(lambda obs: np.tile([-1.0, 0.0], (len(obs), 1)), wall, {"max_steps": 9, "reverse": True})
    assert short.reversed_rate == 0.0  # 9 steps: still at -0.5 m/s or faster forwards


def test_checkpoint_with_wrong_spaces_is_refused(tmp_path):
    model = PPO("MlpPolicy", gym.make("Pendulum-v1"), n_steps=64, batch_size=64)
    model.save(tmp_path / "pendulum.zip")
    obs_space, act_space = env_config.spaces(env_config.default_config())
    with pytest.raises(CheckpointError, match="observation space"):
        load_policy(tmp_path / "pendulum.zip", obs_space, act_space)
    with pytest.raises(CheckpointError, match="no checkpoint"):
        load_policy(tmp_path / "missing.zip", obs_space, act_space)
    (tmp_path / "broken.zip").write_bytes(b"not a zip")
    with pytest.raises(CheckpointError, match="not a readable"):
        load_policy(tmp_path / "broken.zip", obs_space, act_space)


def test_short_training_improves_the_return(tmp_path):
    val = empty_tasks("empty-val", 100, 2026)
    settings = train_settings(n_envs=32, n_steps=64, batch_size=1024, eval_every=40_960, stage_budget=81_920,
                             stages=("empty",), seed=3, n_empty_tasks=2000)
    untrained = PPO("MlpPolicy", gym.make("polamp-parking-v0"), seed=3, policy_kwargs={"net_arch": [256, 256]})
    before = evaluate(sb3_policy(untrained), val).mean_return
    state = train(tmp_path / "run", settings, log=lambda *a: None)
    assert state["timesteps"] >= 81_920 and (tmp_path / "run" / "latest.zip").exists()
    model = load_policy(tmp_path / "run" / "latest.zip", *env_config.spaces(env_config.default_config()))
    after = evaluate(sb3_policy(model), val).mean_return
    assert after > before + 7.0, (before, after)  # measured: -30.0 -> -15.8 at 82k steps
    # running it again continues from the saved state instead of starting over
    settings_more = train_settings(**{**vars(settings), "stage_budget": 122_880})
    state2 = train(tmp_path / "run", settings_more, log=lambda *a: None)
    assert state2["timesteps"] >= state["timesteps"] + 40_960


def test_shipped_checkpoint_steers_the_empty_stage():
    """The policy shipped with the package, on 100 fixed empty-stage validation tasks (never
    trained on: the training tasks come from another seed), at the paper's tolerance."""
    model = load_policy(None, *env_config.spaces(env_config.default_config()))
    result = evaluate(sb3_policy(model), empty_tasks("empty-val", 100, 2026), {"border": False})
    assert result.success_rate >= 0.8, result


def test_init_from_a_shorter_observation_keeps_the_policy():
    """grow_into: a policy over obs + lidar deltas, started from the static-stage checkpoint,
    acts and values exactly as that checkpoint does on the plain part of the observation."""
    import torch
    from stable_baselines3 import PPO

    from agents.policy import STATIC
    from agents.train import grow_into
    from polamp_env.batched import BatchedParkingEnv
    from polamp_env.sb3 import PolampVecEnv

    source = load_policy(STATIC)  # weights only: SB3's PPO.load would refuse it
    env = PolampVecEnv(BatchedParkingEnv(2, {"scene": "fragment3-dyn-val", "lidar": {"deltas": True}}))
    model = PPO("MlpPolicy", env, device="cpu", seed=1, policy_kwargs={"net_arch": [256, 256]})
    grow_into(model, source)
    obs = np.random.default_rng(0).uniform(-1, 1, (16, 88)).astype(np.float32)
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0],
                                  source.predict(obs[:, :49], deterministic=True)[0])
    with torch.no_grad():
        np.testing.assert_allclose(model.policy.predict_values(torch.as_tensor(obs)).numpy(),
                                   source.policy.predict_values(torch.as_tensor(obs[:, :49])).numpy(), atol=1e-6)


@pytest.mark.parametrize("name", ["static", "dynamic", "traffic", "queries"])
def test_every_stage_names_shipped_task_sets(name):
    """A stage that names a missing set would fail hours into a run: each one is shipped."""
    import scenarios
    from agents.stages import stage

    current = stage(name)
    names = set(current.train) | set(current.validation) | {s for sets in current.report.values() for s in sets}
    missing = sorted(set(names) - set(scenarios.available()))
    assert not missing, missing
    if name == "queries":  # the query tasks are a quarter of its draws, Map2 / Map3 only in validation
        queries = [s for s in current.train if "queries" in s]
        assert len(queries) == 13 and not any(s.startswith(("map2", "map3")) for s in current.train)


def test_the_dense_stage_is_the_queries_stage_with_dense_traffic():
    from agents.stages import stage

    dense, queries = stage("dense"), stage("queries")
    assert [s.replace("-dense-", "-traffic-") for s in dense.train] == queries.train != dense.train
    assert (dense.validation, dense.target, dense.env) == (queries.validation, queries.target, queries.env)
    assert dense.report == {**queries.report, "dense": [f"fragment{k}-dense-val" for k in range(12)]}


def test_start_tolerance_starts_the_schedule_there(tmp_path):
    """--start-tolerance 0.3: the first validation is at 0.3 m, with the last step's learning
    rate; a value not in the schedule, or a resume asking for another one, is refused."""
    from agents.settings import TOLERANCES

    settings = train_settings(n_envs=8, n_steps=64, batch_size=512, eval_every=512, stage_budget=512,
                             stages=("empty",), n_empty_tasks=200, start_tolerance=0.3, final_learning_rate=5e-5)
    state = train(tmp_path / "run", settings, log=lambda *a: None)
    first = state["history"][0]
    assert first["tolerance"] == 0.3 and first["learning_rate"] == 5e-5
    assert first["success"] == first["success_paper_tolerance"]
    with pytest.raises(ValueError, match="not a step of the schedule; its steps are 1, 0.6, 0.45, 0.3 m"):
        train(tmp_path / "other", train_settings(start_tolerance=0.5), log=lambda *a: None)
    assert not (tmp_path / "other" / "state.json").exists()
    with pytest.raises(ValueError, match="start_tolerance = 0.3"):
        train(tmp_path / "run", train_settings(**{**vars(settings), "start_tolerance": TOLERANCES[0][0]}),
              log=lambda *a: None)


def test_cloning_during_training_is_part_of_the_run(tmp_path):
    """--bc-demos: the run records the demonstrations' sha256, and a resume with another file (or
    none) is refused rather than mixed into the same run."""
    from agents.runs import file_sha256

    rng = np.random.default_rng(0)
    demos = tmp_path / "demos.npz"
    np.savez(demos, obs=rng.uniform(-1, 1, (64, 49)).astype(np.float32), actions=np.zeros((64, 2), np.float32))
    settings = train_settings(n_envs=8, n_steps=64, batch_size=512, eval_every=512, stage_budget=512,
                             stages=("empty",), n_empty_tasks=200, bc_demos=str(demos), bc_steps=2)
    state = train(tmp_path / "run", settings, log=lambda *a: None)
    assert state["bc_demos_sha256"] == file_sha256(demos) and state["settings"]["bc_steps"] == 2
    other = tmp_path / "other.npz"
    np.savez(other, obs=np.ones((64, 49), np.float32), actions=np.zeros((64, 2), np.float32))
    with pytest.raises(ValueError, match="bc_demos"):
        train(tmp_path / "run", train_settings(**{**vars(settings), "bc_demos": str(other)}), log=lambda *a: None)
    np.savez(demos, obs=np.ones((64, 49), np.float32), actions=np.zeros((64, 2), np.float32))  # same name
    with pytest.raises(ValueError, match="sha256 differs"):
        train(tmp_path / "run", train_settings(**{**vars(settings), "stage_budget": 1024}), log=lambda *a: None)


def test_a_checkpoint_carries_the_env_it_was_trained_in(tmp_path):
    """A run with the predictive lidar (an observation of 3 x 39 + 10 = 127 that its size alone
    cannot explain) saves checkpoints that record it; the shipped copy keeps it; the planners
    build that env from it; a checkpoint without the record is stamped from its run on shipping,
    and a record that contradicts the file's spaces is refused."""
    import zipfile

    from agents.policy import ENV_CONFIG, trained_env_config, write_weights_only
    from agents.ship import ship
    from planners import PlanningError, Problem, env_config_for, policy_net

    predict = {"lidar": {"predict": [1.0, 2.0]}}
    settings = train_settings(n_envs=8, n_steps=64, batch_size=512, eval_every=512, stage_budget=512,
                             stages=("empty",), n_empty_tasks=200, extra=predict)
    train(tmp_path / "run", settings, log=lambda *a: None)
    assert trained_env_config(load_policy(tmp_path / "run" / "latest.zip")) == predict
    record = ship(tmp_path / "run", "empty", command="test", out=tmp_path / "shipped.zip")
    assert record["env_config"] == predict
    with zipfile.ZipFile(tmp_path / "shipped.zip") as z:
        assert "policy.optimizer.pth" not in z.namelist()
    policy = policy_net(tmp_path / "shipped.zip")
    assert policy.n_inputs == 127 and env_config_for(policy) == predict
    problem = Problem.from_scene("map1", 0, config=env_config_for(policy))
    assert problem.observation_space.shape == (127,)

    # a checkpoint saved before models carried the record: its 127 inputs are refused, not guessed
    legacy = load_policy(tmp_path / "run" / "latest.zip")
    delattr(legacy, ENV_CONFIG)
    legacy.save(tmp_path / "legacy.zip")
    with pytest.raises(PlanningError, match="polamp ship"):
        env_config_for(policy_net(tmp_path / "legacy.zip"))
    write_weights_only(tmp_path / "legacy.zip", tmp_path / "stamped.zip", env_overrides=predict)
    assert env_config_for(policy_net(tmp_path / "stamped.zip")) == predict
    with pytest.raises(CheckpointError, match="was trained with env"):
        write_weights_only(tmp_path / "stamped.zip", tmp_path / "other.zip", env_overrides={})
    # a record whose spaces are not the file's
    write_weights_only(tmp_path / "legacy.zip", tmp_path / "wrong.zip", env_overrides={"lidar": {"deltas": True}})
    with pytest.raises(PlanningError, match="inconsistent"):
        env_config_for(policy_net(tmp_path / "wrong.zip"))
    # only what shapes the policy is recorded; an unknown key is refused, not recorded
    assert env_config.policy_config({**predict, "reward_weights": [1.0, 5.0, 1.0, 1.0, 1.0, 1.0, 1.0]}) == predict
    with pytest.raises(env_config.ConfigError, match="unknown config key 'lidarr'"):
        env_config.policy_config({"lidarr": {}})


def test_a_run_continued_from_a_copied_latest_counts_its_lineage_steps(tmp_path):
    """A campaign moves to a new machine as its latest weights (``ship(latest=True)``): the run
    continued from that copy (a new folder) records the steps behind it, the next copy adds its
    own, and a checkpoint nobody recorded says None rather than 0."""
    from agents.runs import checkpoint_steps
    from agents.ship import ship

    tiny = dict(n_envs=8, n_steps=64, batch_size=512, eval_every=512, stage_budget=1024, stages=("empty",),
                n_empty_tasks=200)
    first = train(tmp_path / "a", train_settings(**tiny), log=lambda *a: None)
    assert first["init_steps"] == 0 and first["timesteps"] == 1024  # 2 rollouts of 8 x 64
    assert checkpoint_steps(tmp_path / "a" / "latest.zip") == 1024
    assert checkpoint_steps(tmp_path / "a" / "best-empty.zip") == first["best"]["empty"]["timesteps"]
    record = ship(tmp_path / "a", "empty", command="test", out=tmp_path / "copies" / "a.zip", latest=True)
    assert (record["timesteps"], record["init_steps"], record["lineage_timesteps"]) == (1024, 0, 1024)
    assert checkpoint_steps(tmp_path / "copies" / "a.zip") == 1024

    second = train(tmp_path / "b", train_settings(**{**tiny, "stage_budget": 512,
                                                    "init_from": str(tmp_path / "copies" / "a.zip")}),
                   log=lambda *a: None)
    assert second["init_steps"] == 1024 and second["timesteps"] == 512
    a_sha = hashlib.sha256((tmp_path / "copies" / "a.zip").read_bytes()).hexdigest()
    assert second["init_sha256"] == a_sha  # which file, even after another is copied under its name
    record = ship(tmp_path / "b", "empty", command="test", out=tmp_path / "copies" / "b.zip", latest=True)
    assert record["init_sha256"] == a_sha and record["init_from"] == str(tmp_path / "copies" / "a.zip")
    assert record["lineage_timesteps"] == 1536 and checkpoint_steps(tmp_path / "copies" / "b.zip") == 1536
    (tmp_path / "bare").mkdir()
    load_policy(tmp_path / "copies" / "b.zip").save(tmp_path / "bare" / "c.zip")
    assert checkpoint_steps(tmp_path / "bare" / "c.zip") is None


def test_a_best_is_not_shipped_over_a_better_one_of_its_stage(tmp_path, capsys):
    """A continued run's best may fall below its lineage's: shipping it over the better shipped
    file is refused (naming both rates), unless replace; a resume point (latest) always ships."""
    from agents.ship import ship

    tiny = dict(n_envs=8, n_steps=64, batch_size=512, eval_every=512, stage_budget=512, stages=("empty",),
                n_empty_tasks=200)
    train(tmp_path / "run", train_settings(**tiny), log=lambda *a: None)
    out = tmp_path / "shipped" / "agent.zip"
    record = ship(tmp_path / "run", "empty", command="first", out=out)
    assert record["stage"] == "empty"
    better = {**record, "best": {**record["best"], "success_paper_tolerance": 2.0}}  # above any run's
    out.with_suffix(".json").write_text(json.dumps(better))
    with pytest.raises(FileExistsError, match=r"better empty checkpoint \(200.0% .*made by 'first'"):
        ship(tmp_path / "run", "empty", command="second", out=out)
    assert json.loads(out.with_suffix(".json").read_text())["made_by"] == "first"  # left as it was
    assert main(["ship", "--run", str(tmp_path / "run"), "--stage", "empty", "--command", "second",
                 "--out", str(out)]) == 2
    assert "--replace" in capsys.readouterr().err
    assert ship(tmp_path / "run", "empty", command="latest", out=out, latest=True)["made_by"] == "latest"
    out.with_suffix(".json").write_text(json.dumps(better))
    assert ship(tmp_path / "run", "empty", command="second", out=out, replace=True)["made_by"] == "second"
    # another stage's record is not compared
    out.with_suffix(".json").write_text(json.dumps({**better, "stage": "static"}))
    assert ship(tmp_path / "run", "empty", command="third", out=out)["made_by"] == "third"


def test_shipped_dynamic_checkpoint_records_its_lidar_and_waits_for_cars():
    """The campaign's shipped policy observes the predictive lidar, which its file records (so
    planners build it unasked), and does well on 60 one-NPC validation tasks at the paper's
    tolerance: it shipped at 65.0 % on all 240 (the static-stage policy: 23.8 %)."""
    from agents.policy import DYNAMIC, trained_env_config
    from planners import env_config_for, policy_net

    predict = {"lidar": {"predict": [1.0, 2.0]}}
    assert trained_env_config(load_policy(DYNAMIC)) == predict
    assert env_config_for(policy_net(DYNAMIC)) == predict
    model = load_policy(DYNAMIC, *env_config.spaces(env_config.resolve(env_config.default_config(), predict)))
    result = evaluate(sb3_policy(model), [f"fragment{k}-dyn-val" for k in range(3)], predict)
    assert result.success_rate >= 0.55, result  # measured: 66.7 %


def test_a_stop_request_catches_one_signal_and_a_second_stops_at_once():
    import os
    import signal

    from agents.runs import StopRequest

    before = signal.getsignal(signal.SIGTERM)
    lines = []
    with StopRequest(log=lines.append) as stop:
        assert not stop.requested
        os.kill(os.getpid(), signal.SIGTERM)
        assert stop.requested and lines == ["SIGTERM: saving the run after this step (send it again to stop at once)"]
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
    assert signal.getsignal(signal.SIGTERM) is before  # the caller's handlers come back


def shown_steps(bar_text: str) -> float:
    """The step count a tqdm bar (``unit_scale``) last drew: ``| 1.02k/20.5k [`` is 1020; 0 before any."""
    counts = re.findall(r"\| *([0-9.]+)(k?)/", bar_text)
    if not counts:
        return 0
    number, kilo = counts[-1]
    return float(number) * (1000 if kilo else 1)


def test_shown_steps_reads_the_bars_last_count():
    assert shown_steps("") == 0
    assert shown_steps("empty:   0%|          | 0/20.5k [00:00<?, ?step/s]") == 0
    assert shown_steps("e:  2%|   | 480/20.5k [00:01<00:40, 490step/s]e:  5%|   | 1.02k/20.5k [00:02") == 1020


@pytest.mark.parametrize("algo", ["ppo", "ddpg"])
def test_sigterm_mid_interval_saves_the_run_and_the_rerun_validates_at_the_same_steps(tmp_path, algo):
    """A campaign stopped between validations (a session's end, a scheduler) keeps what it learned:
    the process saves and exits 0, and the rerun finishes the interval, so its first validation
    comes at ``eval_every`` steps as without the stop."""
    import signal
    import subprocess
    import sys

    from agents.runs import checkpoint_steps

    # PPO rollouts of 8 x 64 = 512 steps, DDPG steps of 8; an interval of 40 PPO rollouts
    tiny = dict(algo=algo, n_envs=8, n_steps=64, batch_size=64 if algo == "ddpg" else 512, eval_every=20_480,
                stage_budget=20_480, stages=("empty",), n_empty_tasks=200, learning_starts=256, gradient_steps=1)
    code = (f"from agents.settings import train_settings; from agents.train import train; "
            f"train({str(tmp_path / 'run')!r}, train_settings(**{tiny!r}), log=lambda *a: print(*a, flush=True))")
    child = subprocess.Popen([sys.executable, "-c", code], stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    step = 512 if algo == "ppo" else 8  # what it learned from: whole rollouts (PPO) or steps (DDPG)
    seen = ""
    while shown_steps(seen) <= step:  # the bar is past the first rollout (PPO) or step: it has learned
        out = child.stderr.read(64)
        assert out, f"the training process ended before learning: {seen[-2000:]}"
        seen += out
    child.send_signal(signal.SIGTERM)
    _, err = child.communicate(timeout=120)
    assert child.returncode == 0, (seen + err)[-2000:]
    state = json.loads((tmp_path / "run" / "state.json").read_text())
    assert not state["history"] and 0 < state["timesteps"] < 20_480 and state["timesteps"] % step == 0
    assert state["interval_steps"] == state["timesteps"] == checkpoint_steps(tmp_path / "run" / "latest.zip")
    assert load_policy(tmp_path / "run" / "latest.zip").num_timesteps == state["timesteps"]
    assert (tmp_path / "run" / "replay.pkl").exists() == (algo == "ddpg")

    final = train(tmp_path / "run", train_settings(**tiny), log=lambda *a: None)
    assert [h["timesteps"] for h in final["history"]] == [20_480] and final["interval_steps"] == 0
    assert final["resumes"][0]["timesteps"] == state["timesteps"]
