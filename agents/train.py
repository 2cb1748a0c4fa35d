"""Curriculum training of the steering policy with SB3 (paper: "Curriculum policy learning").

A run trains the stages of ``settings.stages`` (``agents.stages``) in order, each on the batched
env. Inside a stage the goal tolerance tightens in steps (``TOLERANCES``), each taken at ``GATE``
validation success; a stage ends when validation success at the paper's tolerance (the last
step) reaches its target, and the weights carry over to the next stage. ``Curriculum``, an SB3
callback, does all of it around ``learn()``: every ``eval_every`` steps it validates, steps the
tolerance, keeps the best checkpoint and saves the run.

A run lives in one folder: ``latest.zip`` (model and optimiser; a DDPG run's replay buffer in
``replay.pkl``), ``best-<stage>.zip``, ``stage-<stage>.zip``, ``state.json`` (stage, tolerance,
history, settings) and TensorBoard logs under ``tb/``. Running the same command again continues
from there. SIGTERM or Ctrl-C saves the run where it is (``StopRequest``) and returns; the rerun
finishes that interval first, so validations stay at the same steps.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import torch
from stable_baselines3 import DDPG, PPO
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.utils import ConstantSchedule
from stable_baselines3.common.vec_env import VecNormalize
from tqdm.auto import tqdm

from agents.imitation import BCRegulariser, load_demos
from agents.policy import load_policy, stamp_env_config
from agents.runs import REPLAY, StopRequest, file_sha256, run_init_steps, save
from agents.settings import (
    GATE,
    TOLERANCES,
    PPOSettings,
    Settings,
    saved,
    start_index,
    tolerance_schedule,
    train_settings,
)
from agents.stages import Stage, policy_env, stage, stage_env, validate

# what defines a run's tasks and env: a resume keeps the run's own and may leave them out
DEFINING = ("goal_bearing", "extra", "start_tolerance", "algo", "orientation", "bc_demos", "bc_steps")
UNTIL_STOPPED = 2**62  # learn()'s step budget: the Curriculum callback ends each stage


class StageOver(Exception):
    """Raised by ``Curriculum`` after a stage's last validation, so that learn() takes no further step."""


def train(run_dir: str | Path, settings: Settings | None = None, log=print) -> dict:
    """Train (or continue training) the run in ``run_dir`` (with ``PPOSettings()`` unless
    ``settings`` are given); returns its final state."""
    settings = PPOSettings() if settings is None else settings
    settings.check()
    run = Path(run_dir)
    run.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)
    names = list(settings.stages) if settings.curriculum else [settings.stages[-1]]
    policy_env(names, settings)  # an unknown stage, or stages of different cars, fail now, not hours into the run
    start_index(TOLERANCES, settings.start_tolerance)
    if (run / "state.json").exists():
        state = json.loads((run / "state.json").read_text())
        log(f"resuming {run} at stage {names[state['stage']] if state['stage'] < len(names) else 'done'}, "
            f"{state['timesteps']:,} steps"
            + (f", {state['interval_steps']:,} into an interval" if state.get("interval_steps") else ""))
    else:
        state = {"stage": 0, "tolerance": 0, "timesteps": 0, "stage_start": 0, "wall": 0.0, "history": [],
                 "stages": [], "settings": saved(settings)}
    settings = as_begun(run, settings, state["settings"])
    settings.check()  # again: the run's own algorithm may have come from its state
    # the run keeps the tolerance schedule it started with, even if TOLERANCES changes later
    tolerances = [tuple(t) for t in state.setdefault(
        "tolerances", [list(t) for t in tolerance_schedule(settings.orientation)])]
    first = start_index(tolerances, settings.start_tolerance)
    if not state["history"] and state["timesteps"] == 0:
        state["tolerance"] = first
    if run_init_steps(state):
        log(f"{run} continues a checkpoint trained {state['init_steps']:,} steps before it")
    cloning = None
    if isinstance(settings, PPOSettings) and settings.bc_demos is not None:
        sha = file_sha256(settings.bc_demos)
        if state.setdefault("bc_demos_sha256", sha) != sha:
            raise ValueError(f"{settings.bc_demos} is not the demonstrations file {run} was started with "
                             "(its sha256 differs). Start a new run folder to change it.")
        cloning = BCRegulariser(*load_demos(settings.bc_demos), settings.bc_steps, settings.batch_size,
                                seed=settings.seed)
    model = None
    with StopRequest(log) as stop:
        while state["stage"] < len(names):
            current = stage(names[state["stage"]], settings.n_empty_tasks, settings.goal_bearing)
            venv = stage_env(current, settings, tolerances[state["tolerance"]], settings.seed + state["timesteps"])
            if model is None:
                model = open_model(run, venv, names, settings, state, log)
            else:
                model.set_env(venv)
            # one learn() per stage: SB3 hands a rollout its env before any callback could swap it
            curriculum = Curriculum(run, state, current, tolerances, first, settings, cloning, stop, log)
            try:
                model.learn(UNTIL_STOPPED, reset_num_timesteps=False, tb_log_name=settings.algo, callback=curriculum)
            except StageOver:
                pass
            if stop.requested or curriculum.halted:
                break
    return state


def as_begun(run: Path, settings: Settings, begun: dict) -> Settings:
    """``settings`` with the ``DEFINING`` fields of the run's saved ones, ``begun``, where the call
    leaves them at their defaults; a call asking for another value is refused."""
    asked, default = saved(settings), {**saved(type(settings)()), "algo": PPOSettings.algo}
    fields = dict(asked)
    for key in DEFINING:
        if key not in begun or key not in asked or begun[key] == asked[key]:
            continue
        if asked[key] != default[key]:
            raise ValueError(f"{run} was started with {key} = {begun[key]!r}; this call asks for "
                             f"{asked[key]!r}. Start a new run folder to change it.")
        fields[key] = begun[key]
    return train_settings(**fields)


class Curriculum(BaseCallback):
    """One stage of the curriculum around ``learn()``. At the first rollout boundary past each
    ``eval_every`` steps (after SB3's update from the last rollout) it validates, records,
    steps the tolerance at ``GATE``, keeps the best checkpoint and saves the run, then restarts
    the env, reseeded, as a fresh one. It ends ``learn()`` when the stage is done or its budget
    spent (``StageOver``), or on a ``StopRequest`` (saving the run mid-interval). A PPO run's first
    ``critic_warmup`` steps train the critic only; ``cloning`` (a ``BCRegulariser``) runs after them."""

    def __init__(self, run: Path, state: dict, current: Stage, tolerances: list, first: int, settings: Settings,
                 cloning: BCRegulariser | None, stop: StopRequest, log) -> None:
        super().__init__()
        self.run, self.state, self.current, self.tolerances, self.first = run, state, current, tolerances, first
        self.settings, self.cloning, self.stop, self.log = settings, cloning, stop, log
        self.frozen, self.halted, self.bar = [], False, None

    def _init_callback(self) -> None:
        if self.cloning is not None:
            self.cloning.init_callback(self.model)

    def _on_training_start(self) -> None:
        self.clock, steps = time.time(), self.model.num_timesteps
        self.set_rate()
        if steps < getattr(self.settings, "critic_warmup", 0):
            self.frozen = actor_parameters(self.model)
            for p in self.frozen:
                p.requires_grad_(False)
            self.new_bar(self.settings.critic_warmup - steps, f"{self.current.name} critic warm-up")
        else:
            self.begin_interval(steps)
        if self.cloning is not None:
            self.cloning.on_training_start(self.locals, self.globals)

    def begin_interval(self, steps: int) -> None:
        """The next ``eval_every`` steps (less those a stop cut short) at the current tolerance."""
        self.interval_start, self.due = steps, steps + self.settings.eval_every - self.state.get("interval_steps", 0)
        self.set_rate()
        self.new_bar(self.due - steps, f"{self.current.name} tol {self.tolerances[self.state['tolerance']][0]:g} m")

    def set_rate(self) -> None:
        """The learning rate of the tolerance step in force (and cloning's, which keeps PPO's)."""
        last = self.state["tolerance"] == len(self.tolerances) - 1
        self.rate = self.settings.final_learning_rate if last else self.settings.learning_rate
        self.model.learning_rate, self.model.lr_schedule = self.rate, ConstantSchedule(self.rate)
        if self.cloning is not None:
            self.cloning.learning_rate = self.rate

    def new_bar(self, total: int, desc: str) -> None:
        if self.bar is not None:
            self.bar.close()
        self.bar = tqdm(total=total, desc=desc, unit="step", unit_scale=True, leave=False)

    def _on_rollout_start(self) -> None:
        steps = self.model.num_timesteps
        if self.frozen and steps >= self.settings.critic_warmup:
            for p in self.frozen:
                p.requires_grad_(True)
            self.frozen = []
            self.state.setdefault("critic_warmup", int(steps))
            self.begin_interval(steps)
        elif not self.frozen and steps >= self.due:
            if self.validate_and_save(steps):
                self.bar.close()
                raise StageOver
            restart(self.model, self.tolerances[self.state["tolerance"]], self.settings.seed + steps)
            self.begin_interval(steps)
        # the steps learned from: SB3 drops the rollout a callback stops (a PPO rollout or a DDPG step)
        self.learned = steps
        if self.cloning is not None and not self.frozen:
            self.cloning.on_rollout_start()

    def _on_step(self) -> bool:
        self.bar.update(self.training_env.num_envs)
        return not self.stop.requested

    def _on_training_end(self) -> None:
        self.bar.close()
        if self.stop.requested:
            self.save_stopped()

    def validate_and_save(self, steps: int) -> bool:
        """Validate at the interval's tolerance (and the paper's, and on the report sets), record it,
        step the schedule, end the stage if it is done, and save the run; whether the stage is over."""
        state, model, current, settings = self.state, self.model, self.current, self.settings
        state["interval_steps"], state["timesteps"] = 0, int(steps)
        tolerance = self.tolerances[state["tolerance"]]
        result = validate(model, current, settings, tolerance)
        at_last_step = state["tolerance"] == len(self.tolerances) - 1
        final = result if at_last_step else validate(model, current, settings, self.tolerances[-1])
        reports = {label: validate(model, dataclasses.replace(current, validation=scenes), settings, tolerance)
                   for label, scenes in current.report.items()}
        state["wall"] += time.time() - self.clock
        self.clock = time.time()
        entry = {"timesteps": state["timesteps"], "stage": current.name, "tolerance": tolerance[0],
                 "learning_rate": self.rate, "success": result.success_rate, "collision": result.collision_rate,
                 "timeout": result.timeout_rate, "success_paper_tolerance": final.success_rate, "wall": state["wall"],
                 "train_return": mean_of(model.ep_info_buffer, "r"),
                 "train_success": mean_of(model.ep_info_buffer, "is_success"), "reversed": result.reversed_rate}
        for label, extra in reports.items():
            entry[f"success_{label}"], entry[f"collision_{label}"] = extra.success_rate, extra.collision_rate
        state["history"].append(entry)
        for key in ("success", "collision", "success_paper_tolerance", "train_return", "train_success",
                    *(f"success_{label}" for label in reports)):
            if entry[key] is not None:
                model.logger.record(f"eval/{key}", entry[key])
        model.logger.dump(state["timesteps"])
        self.log(f"[{current.name}] {state['timesteps']:,} steps, tol {tolerance[0]:g} m: "
                 f"val success {result.success_rate:.1%} (collisions {result.collision_rate:.1%}), "
                 f"at 0.3 m {final.success_rate:.1%}, "
                 + "".join(f"{label} {r.success_rate:.1%}, " for label, r in reports.items())
                 + (f"reversed in {result.reversed_rate:.1%}, " if result.reversed_rate else "")
                 + f"{state['wall'] / 60:.1f} min")
        best = state.setdefault("best", {}).get(current.name)
        if best is None or final.success_rate > best["success_paper_tolerance"]:
            # a tighter tolerance can set a policy back for a while: keep the best one seen
            model.save(self.run / f"best-{current.name}.zip")
            state["best"][current.name] = {"timesteps": state["timesteps"],
                                           "success_paper_tolerance": final.success_rate,
                                           "collision": final.collision_rate, "wall_min": round(state["wall"] / 60, 1)}
        if state["tolerance"] < len(self.tolerances) - 1 and result.success_rate >= GATE:
            state["tolerance"] += 1
        spent = state["timesteps"] - state["stage_start"]
        done = final.success_rate >= current.target or (spent >= settings.stage_budget and final.success_rate >= GATE)
        over = done or spent >= settings.stage_budget
        if over:
            state["stages"].append({"stage": current.name, "timesteps": spent, "end_timesteps": state["timesteps"],
                                    "wall_min": round(state["wall"] / 60, 1), "val_success": final.success_rate,
                                    "target": current.target, "reached_target": final.success_rate >= current.target})
            model.save(self.run / f"stage-{current.name}.zip")
            self.halted = not done
            if done:
                state["stage"] += 1
                state["tolerance"] = self.first
                state["stage_start"] = state["timesteps"]
            else:
                self.log(f"[{current.name}] budget spent below the {GATE:.0%} gate: stopping here")
        save(model, state, self.run)
        return over

    def save_stopped(self) -> None:
        """Save a run a ``StopRequest`` cut short at the steps it learned from (not the dropped
        rollout's), with those since the interval began as ``interval_steps``."""
        state = self.state
        self.model.num_timesteps = int(self.learned)
        since = 0 if self.frozen else int(self.learned - self.interval_start)  # the warm-up is no interval's
        state["interval_steps"] = state.get("interval_steps", 0) + since
        state["timesteps"] = int(self.learned)
        state["wall"] += time.time() - self.clock
        save(self.model, state, self.run)
        self.log(f"stopped and saved at {state['timesteps']:,} steps, {state['interval_steps']:,} into the interval "
                 f"before the next validation: run the same command again to continue")


def open_model(run: Path, venv, names: list[str], settings: Settings, state: dict, log) -> BaseAlgorithm:
    """The run's model on ``venv``: its ``latest.zip`` (each resume recorded in ``state["resumes"]``
    with the settings this call sets on it), or a new one."""
    if (run / "latest.zip").exists():
        model = load_model(run, venv, settings)
        state.setdefault("resumes", []).append({"timesteps": state["timesteps"], "final_learning_rate":
                                                settings.final_learning_rate, **resumed(settings)})
    else:
        model = new_model(venv, settings, run / "tb")
        if settings.init_from:
            state["init_sha256"] = file_sha256(settings.init_from)
            log(f"initialised from {settings.init_from} (sha256 {state['init_sha256'][:16]})")
    stamp_env_config(model, policy_env(names, settings))
    return model


def new_model(venv, settings: Settings, tensorboard_log: Path | None = None) -> BaseAlgorithm:
    """A fresh PPO (or DDPG) of ``settings`` on ``venv``, with ``settings.init_from``'s weights if given."""
    tb = None if tensorboard_log is None else str(tensorboard_log)
    common = dict(learning_rate=settings.learning_rate, batch_size=settings.batch_size, gamma=settings.gamma,
                  seed=settings.seed, policy_kwargs={"net_arch": list(settings.net_arch)}, tensorboard_log=tb,
                  device="cpu", verbose=0)
    if isinstance(settings, PPOSettings):
        model = PPO("MlpPolicy", venv, n_steps=settings.n_steps, n_epochs=settings.n_epochs,
                    gae_lambda=settings.gae_lambda, ent_coef=settings.ent_coef, **common)
    else:
        n_actions = venv.action_space.shape[0]
        noise = NormalActionNoise(np.zeros(n_actions), np.full(n_actions, settings.action_noise))
        model = DDPG("MlpPolicy", venv, buffer_size=settings.buffer_size, learning_starts=settings.learning_starts,
                     tau=settings.tau, train_freq=1, gradient_steps=settings.gradient_steps, action_noise=noise,
                     **common)
    if settings.init_from:
        # load_policy: the shipped checkpoints are weights only, which PPO.load refuses
        grow_into(model, load_policy(settings.init_from))
    stamp_env_config(model, settings.extra)
    return model


def resumed(settings: Settings) -> dict:
    """What a resume's call sets on the saved model (``RESUMED``)."""
    return {key: getattr(settings, key) for key in settings.RESUMED}


def load_model(run: Path, venv, settings: Settings) -> BaseAlgorithm:
    """The run's ``latest.zip`` on ``venv``, with this call's ``RESUMED`` settings winning over the
    saved ones; a DDPG run gets its replay buffer back."""
    algorithm = PPO if isinstance(settings, PPOSettings) else DDPG
    model = algorithm.load(run / "latest.zip", env=venv, device="cpu", custom_objects=resumed(settings))
    if isinstance(model, DDPG) and (run / REPLAY).exists():
        model.load_replay_buffer(run / REPLAY)
    return model


def grow_into(model: BaseAlgorithm, source: BaseAlgorithm) -> None:
    """Copy ``source``'s policy weights into ``model``, whose observation may be longer: the
    extra inputs (e.g. the lidar's deltas, appended after the plain layout) get zero weights,
    so the new policy starts out acting exactly as the old one. Both must be of one algorithm."""
    if type(model) is not type(source):
        raise ValueError(f"cannot start a {type(model).__name__} run from a {type(source).__name__} checkpoint")
    ours, theirs = model.policy.state_dict(), source.policy.state_dict()
    n_old = source.observation_space.shape[0]
    for key, value in theirs.items():
        if key not in ours:
            raise ValueError(f"{key} of the source checkpoint has no counterpart: a different network")
        target = ours[key]
        if value.shape == target.shape:
            target.copy_(value)
        elif value.ndim == 2 and value.shape[0] == target.shape[0] and value.shape[1] == n_old < target.shape[1]:
            target.zero_()
            target[:, :n_old] = value  # a first layer: the old inputs keep their weights
        else:
            raise ValueError(f"{key}: shape {tuple(value.shape)} does not grow into {tuple(target.shape)}")
    model.policy.load_state_dict(ours)


def actor_parameters(model: PPO) -> list:
    """The parameters that move the policy's actions (not the critic's)."""
    policy = model.policy
    return [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters(), policy.log_std]


def restart(model: BaseAlgorithm, tolerance: tuple[float, float], seed: int) -> None:
    """Make ``model``'s env what ``stage_env`` would make now: at ``tolerance``, reseeded with
    ``seed``, every episode new, reward statistics dropped; as SB3's learn() starts on it."""
    venv = model.get_env()
    venv.unwrapped.env.set_goal_tolerance(*tolerance)
    if isinstance(venv, VecNormalize):
        venv.ret_rms = RunningMeanStd(shape=())
    venv.seed(seed)
    model._last_obs = venv.reset()
    model._last_episode_starts = np.ones((venv.num_envs,), dtype=bool)
    if model._vec_normalize_env is not None:
        model._last_original_obs = model._vec_normalize_env.get_original_obs()


def mean_of(buffer, key: str) -> float | None:
    values = [float(e[key]) for e in buffer if key in e]
    return float(np.mean(values)) if values else None
