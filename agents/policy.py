"""Loading steering policies (SB3 checkpoints), with their spaces checked against the env.

The shipped policies are SB3 PPO zips stored as weights only: the zip that ``PPO.save``
writes, less its ``policy.optimizer.pth`` (the Adam moments, two thirds of the file and of no
use to a steering policy). SB3's own ``PPO.load`` refuses such a file (it insists on the
optimiser's state), so :func:`load_policy` rebuilds the model from the saved attributes and
loads the network weights strictly; the optimiser starts fresh. Full checkpoints (a run's
``latest.zip``, which training resumes from) still go through ``PPO.load``.

A checkpoint also says which env it was trained in: the model attribute ``polamp_env_config``
(the run's overrides of ``polamp_env.config.POLICY_KEYS``, e.g. the predictive lidar), which
SB3's ``save`` writes into the zip's attributes and ``PPO.load`` restores. Planners read it
through :func:`trained_env` (checked against the policy's spaces) to observe as the policy was
taught to; a checkpoint without it was trained on the defaults, or predates the attribute.

This module is a checkpoint's one home: loading (:func:`load_policy`), the weights-only format,
the env it was trained in (:func:`trained_env`), its algorithm (:func:`algo_of`) and the spaces
check (:func:`check_spaces`). The planners call it once per policy (``planners.policy``).

DDPG checkpoints (the paper's RL-RRT baseline, ``polamp train --algo ddpg``) load the same way,
full (``DDPG.load``) or weights only: the algorithm is read from the zip's saved policy class
(:func:`checkpoint_algo`). Their optimiser states are ``actor.optimizer.pth`` and
``critic.optimizer.pth``, which the weights-only copy leaves out too.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from types import SimpleNamespace

import gymnasium as gym
import numpy as np
from stable_baselines3 import DDPG, PPO
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.save_util import load_from_zip_file
from stable_baselines3.common.vec_env import DummyVecEnv
from stable_baselines3.td3.policies import TD3Policy

from polamp_env.config import FEATURES, ConfigError, default_config, policy_config, resolve, spaces

CHECKPOINTS = Path(__file__).parent / "checkpoints"
SHIPPED = CHECKPOINTS / "polamp_ppo.zip"  # the empty stage: the steer in open space
# the static stage (the 12 fragments of Map1): the steer among boxes only
STATIC = CHECKPOINTS / "polamp_ppo_static.zip"
# the moving-car campaign's best (predictive lidar, trained at 0.3 m among one to eleven cars and the
# planners' queries): the planners' default
DYNAMIC = CHECKPOINTS / "polamp_ppo_dynamic.zip"
# a car with reverse gear (the reverse stages, then the static one with reverse: 90 % at 0.3 m); plan with
# it under reverse: True (polamp plan --reverse --checkpoint it)
REVERSE = CHECKPOINTS / "polamp_ppo_reverse.zip"
# the parking policy: reverse gear, trained to back up and to stop at its targets in small stall lots
# (A*-CMP's demonstrations, then PPO, stage lot-stops); plan with it under reverse: True and node_speed 0.5
# (polamp plan --reverse --node-speed 0.5 --checkpoint it)
LOTS = CHECKPOINTS / "polamp_ppo_lots.zip"
# the policy the planners and the sweeps use when given none; it changes only with the committed
# sweeps rerun for it (their rows record their checkpoint's sha256)
PLANNERS_DEFAULT = DYNAMIC
OPTIMIZER_ENTRY = "policy.optimizer.pth"  # the member of a PPO zip that holds the optimiser's state
OPTIMIZER_SUFFIX = ".optimizer.pth"  # every optimiser member: PPO's, DDPG's actor.* and critic.*
ALGORITHMS = {"ppo": PPO, "ddpg": DDPG}
DATA_ENTRY = "data"  # the member of an SB3 zip that holds the model's attributes (JSON)
ENV_CONFIG = "polamp_env_config"  # the model attribute with the env overrides it was trained with


def stamp_env_config(model, overrides: dict) -> None:
    """Record on ``model`` the env it trains in (the policy part of the config ``overrides``),
    so that every checkpoint saved from it carries that env."""
    setattr(model, ENV_CONFIG, policy_config(overrides))


def trained_env_config(model) -> dict | None:
    """The env overrides ``model`` was trained with, or None where its checkpoint does not say."""
    config = getattr(model, ENV_CONFIG, None)
    return None if config is None else dict(config)


class CheckpointError(ValueError):
    """A checkpoint that is missing or does not fit the environment."""


def write_weights_only(source: str | Path, out: str | Path, env_overrides: dict | None = None) -> Path:
    """Copy the SB3 zip ``source`` to ``out`` without its optimiser state: every other member
    (the saved attributes, ``policy.pth``, version and system info) byte for byte, compressed,
    with its time stamp kept, so the same source always gives the same file. ``env_overrides``
    (a run's env config) is recorded in the attributes where the source does not record one
    (a checkpoint saved before models carried it); one that contradicts the source's is refused."""
    source, out = Path(source), Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    with zipfile.ZipFile(source) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        if "policy.pth" not in src.namelist():
            raise CheckpointError(f"{source} holds no policy.pth: not an SB3 checkpoint")
        for info in src.infolist():
            if info.filename.endswith(OPTIMIZER_SUFFIX):
                continue
            content = src.read(info)
            if info.filename == DATA_ENTRY and env_overrides is not None:
                content = _with_env_config(content, policy_config(env_overrides), source)
            member = zipfile.ZipInfo(info.filename, date_time=info.date_time)
            dst.writestr(member, content, compress_type=zipfile.ZIP_DEFLATED)
    tmp.replace(out)
    return out


def _with_env_config(data: bytes, config: dict, source: Path) -> bytes:
    attributes = json.loads(data)
    recorded = attributes.get(ENV_CONFIG)
    if recorded is not None and recorded != config:
        raise CheckpointError(f"{source} was trained with env {recorded}, not {config}")
    attributes[ENV_CONFIG] = config
    return json.dumps(attributes, indent=4).encode()


def is_weights_only(path: str | Path) -> bool:
    """Whether the SB3 zip at ``path`` lacks the optimiser's state."""
    with zipfile.ZipFile(path) as z:
        return not any(name.endswith(OPTIMIZER_SUFFIX) for name in z.namelist())


def algo_of(model) -> str | None:
    """"ppo" or "ddpg" for a model of those algorithms, else None (TD3 and SAC are not DDPG)."""
    return "ddpg" if type(model) is DDPG else "ppo" if isinstance(model, PPO) else None


def checkpoint_algo(data: dict) -> str:
    """The algorithm of an SB3 zip from its saved attributes: PPO saves an ActorCriticPolicy,
    DDPG a TD3Policy with one critic (TD3's has two)."""
    policy_class = data.get("policy_class")
    if isinstance(policy_class, type) and issubclass(policy_class, ActorCriticPolicy):
        return "ppo"
    if isinstance(policy_class, type) and issubclass(policy_class, TD3Policy):
        if data.get("policy_kwargs", {}).get("n_critics") == 1:
            return "ddpg"
        raise ValueError("a TD3 checkpoint (two critics): only PPO and DDPG policies are supported")
    raise ValueError(f"its policy class {getattr(policy_class, '__name__', policy_class)!r} is not PPO's or DDPG's")


class _Spaces(gym.Env):
    """An env that only carries the spaces SB3 builds a model's networks from."""

    def __init__(self, observation_space: gym.Space, action_space: gym.Space) -> None:
        self.observation_space, self.action_space = observation_space, action_space

    def reset(self, *, seed=None, options=None):
        raise CheckpointError("a model loaded from a weights-only checkpoint has no environment; set one to train")

    def step(self, action):
        raise CheckpointError("a model loaded from a weights-only checkpoint has no environment; set one to train")


def _load(path: Path, device: str) -> BaseAlgorithm:
    """A PPO or DDPG model from an SB3 zip, full or weights only (see the module's docstring)."""
    data, params, _ = load_from_zip_file(path, device=device)
    if not data or "policy" not in params:
        raise ValueError("the zip lacks the model's attributes or its policy weights")
    algo = ALGORITHMS[checkpoint_algo(data)]
    if not is_weights_only(path):
        return algo.load(path, device=device)
    return _load_weights_only(algo, data, params, device)


def _load_weights_only(algo: type[BaseAlgorithm], data: dict, params: dict, device: str) -> BaseAlgorithm:
    """A PPO or DDPG model from a weights-only zip: SB3's public constructor on the saved spaces
    and network settings, then the policy's weights loaded strictly (every weight present, none
    extra). It has no optimiser state: training it starts a fresh optimiser."""
    kwargs = dict(data.get("policy_kwargs", {}))
    kwargs.pop("device", None)  # the saved device is not ours
    env = DummyVecEnv([lambda: _Spaces(data["observation_space"], data["action_space"])])
    # the networks come from policy_class and policy_kwargs; the training settings are moot without
    # an optimiser state, so they stay SB3's defaults (DDPG's replay buffer is kept small: it is unused)
    extra = {"use_sde": data.get("use_sde", False)} if algo is PPO else {"buffer_size": 1}
    model = algo(data["policy_class"], env, policy_kwargs=kwargs, device=device, verbose=0, **extra)
    model.policy.load_state_dict(params["policy"])
    if data.get(ENV_CONFIG) is not None:
        setattr(model, ENV_CONFIG, data[ENV_CONFIG])
    return model


def load_policy(path: str | Path | None = None, observation_space: gym.spaces.Box | None = None,
                action_space: gym.spaces.Box | None = None, device: str = "cpu") -> BaseAlgorithm:
    """An SB3 PPO or DDPG checkpoint (the shipped PPO one by default; full or weights only), refusing
    one whose spaces differ from the env's: a policy fed the wrong observation layout steers silently wrong."""
    path = Path(path) if path is not None else SHIPPED
    if not path.exists() and path.with_suffix(".zip").exists():
        path = path.with_suffix(".zip")  # SB3's convention: the suffix may be left out
    if not path.exists():
        raise CheckpointError(f"no checkpoint at {path}")
    try:
        model = _load(path, device)
    except Exception as exc:  # SB3 raises many kinds on a bad zip
        raise CheckpointError(f"{path} is not a readable SB3 PPO or DDPG checkpoint: {exc}") from exc
    check_spaces(model, observation_space, action_space, path)
    return model


def check_spaces(model, observation_space: gym.spaces.Box | None, action_space: gym.spaces.Box | None,
                 name: str | Path = "the checkpoint") -> None:
    """Refuse ``model`` (CheckpointError) where its spaces differ from the given ones (None: not checked)."""
    for what, expected, got in (("observation", observation_space, model.observation_space),
                                ("action", action_space, model.action_space)):
        if expected is None:
            continue
        if got.shape != expected.shape or not (np.allclose(got.low, expected.low)
                                               and np.allclose(got.high, expected.high)):
            raise CheckpointError(f"{name}: its {what} space {got} does not match the env's {expected} "
                                  f"(shape {got.shape} vs {expected.shape})")


def trained_env(recorded: dict | None, obs: gym.Space, act: gym.Space) -> dict:
    """The env options a policy observing ``obs`` and acting in ``act`` was trained with: the
    ones its checkpoint records (``recorded``, :func:`trained_env_config`), checked against its
    spaces; for an older checkpoint (``recorded`` None), the ones its spaces reveal: the
    lidar's deltas (the observation is 2 x beams + 10 long) and reverse driving (its speed
    feature's lower bound is v_min / v_max < 0). A policy of some other env (a PPO zip of
    CartPole, say) is refused (CheckpointError), naming its spaces and the env's."""
    if recorded is not None:
        try:
            expected = spaces(resolve(default_config(), recorded))
        except ConfigError as exc:
            raise CheckpointError(f"the policy's recorded env config {recorded} is unusable: {exc}") from exc
        try:
            check_spaces(SimpleNamespace(observation_space=obs, action_space=act), *expected,
                         f"the policy recording env config {recorded}")
        except CheckpointError as exc:
            raise CheckpointError(f"{exc}: its checkpoint is inconsistent") from exc
        return dict(recorded)
    defaults = default_config()
    beams = int(defaults["lidar"]["beams"])
    plain, deltas = beams + len(FEATURES), 2 * beams + len(FEATURES)
    if not (isinstance(obs, gym.spaces.Box) and obs.shape in ((plain,), (deltas,))
            and isinstance(act, gym.spaces.Box) and act.shape == (2,)):
        raise CheckpointError(
            f"not a polamp-parking-v0 policy: it observes {_space(obs)} and acts in {_space(act)}, where the env's "
            f"observation is a Box of {plain} ({beams} lidar ranges and {len(FEATURES)} features; {deltas} with the "
            "lidar's deltas) and its action a Box(2) (acceleration, steering rate). Other layouts (the predictive "
            "lidar's, the nearest cars') are known only from the env config a checkpoint records; `polamp ship` "
            "records a run's in the file it ships")
    config: dict = {}
    if obs.shape == (deltas,):
        config["lidar"] = {"deltas": True}
    low = float(obs.low[beams + FEATURES.index("v")])
    if low < 0:
        config.update(reverse=True, reverse_speed=-low * defaults["limits"]["v_max"])
    return config


def _space(space) -> str:
    """A space in a few characters: a Box by its shape (its bounds would print two arrays)."""
    return f"Box{space.shape}" if isinstance(space, gym.spaces.Box) else str(space)
