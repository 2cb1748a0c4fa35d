"""The settings of a training run: what every algorithm shares (the curriculum and its schedule),
then PPO's and DDPG's own, in SB3's names. A run's ``state.json`` keeps them under ``settings``
(with ``algo``), so a resume knows how the run began."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

from scenarios.tolerance import TRAIN_TOLERANCE

# the goal tolerance schedule (m, rad), ending at the paper's 0.3 m / 10 deg; the 0.45 m step keeps
# a policy's success from collapsing when misses stop counting (docs/training/README.md)
TOLERANCES = ((1.0, math.radians(20)), (0.6, math.radians(15)), (0.45, math.radians(12)), TRAIN_TOLERANCE.pair)
GATE = 0.8  # validation success at a step's tolerance that moves on to the next step


def tolerance_schedule(orientation: bool = True) -> list[tuple[float, float]]:
    """The tolerance steps (m, rad); without orientation each step takes any heading (pi)."""
    return [(d, h if orientation else math.pi) for d, h in TOLERANCES]


def start_index(tolerances, distance: float | None) -> int:
    """The schedule step whose distance is ``distance`` (m); 0 for None."""
    if distance is None:
        return 0
    distances = [t[0] for t in tolerances]
    for i, d in enumerate(distances):
        if math.isclose(d, distance):
            return i
    raise ValueError(f"start tolerance {distance!r} m is not a step of the schedule; its steps are "
                     f"{', '.join(f'{d:g}' for d in distances)} m")


@dataclass
class Schedule:
    """The curriculum and what both algorithms share; the defaults are the measured ones
    (docs/training/README.md)."""

    orientation: bool = True  # False: success ignores the goal's heading (the paper's "w/o theta" agents)
    n_envs: int = 128  # envs of the batched env
    batch_size: int = 256  # PPO's minibatch, DDPG's replay batch
    learning_rate: float = 3e-4  # Adam's rate before the schedule's last tolerance step
    final_learning_rate: float = 1e-4  # the rate at the last step: a high one makes success swing there
    gamma: float = 0.99  # discount
    net_arch: tuple[int, ...] = (256, 256)  # hidden layers of the actor and of the critic
    max_steps: int = 300  # episode step limit, in training and validation
    eval_every: int = 500_000  # steps between validations (each ends at the next rollout's boundary)
    stage_budget: int = 30_000_000  # steps after which a stage ends, passed or not
    seed: int = 0  # the model's seed; each interval's env is seeded with seed + the run's steps
    stages: tuple[str, ...] = ("empty", "static", "dynamic")  # stage names (agents.stages.STAGES), in order
    n_empty_tasks: int = 20_000  # size of the empty and reverse stages' training task sets
    goal_bearing: float = math.pi / 4  # the empty stage's goals lie within this bearing of the start heading
    normalize_reward: bool = False  # scale rewards by a running return std (VecNormalize; obs untouched)
    curriculum: bool = True  # False: train on the last stage only, from scratch (the comparison run)
    extra: dict = field(default_factory=dict)  # env config for training and validation (e.g. reward_weights)
    init_from: str | None = None  # a new run starts from this checkpoint (its observation may be a prefix)
    start_tolerance: float | None = None  # each stage starts the tolerance schedule at this distance, m

    algo: ClassVar[str]
    # the fields a resume's call sets on the saved model (a lower rate to settle a policy that swings)
    RESUMED: ClassVar[tuple[str, ...]]

    def check(self) -> None:
        """Refuse what the algorithm cannot honour, before a run folder is made."""


@dataclass
class PPOSettings(Schedule):
    """POLAMP's algorithm."""

    n_steps: int = 64  # rollout steps per env
    n_epochs: int = 5  # passes over each rollout
    gae_lambda: float = 0.95  # GAE's lambda
    ent_coef: float = 0.0  # entropy bonus
    critic_warmup: int = 0  # steps at a run's start with the actor frozen, so the critic learns its values
    bc_demos: str | None = None  # demonstrations (``polamp imitate``'s demos.npz) to keep cloning during PPO
    bc_steps: int = 0  # Adam steps of the cloning loss before each rollout (agents.imitation.BCRegulariser)

    algo: ClassVar[str] = "ppo"
    RESUMED: ClassVar[tuple[str, ...]] = ("learning_rate", "ent_coef", "n_epochs", "batch_size")

    def check(self) -> None:
        if (self.bc_demos is None) != (self.bc_steps == 0) or self.bc_steps < 0:
            raise ValueError(f"behaviour cloning during PPO needs both bc_demos (a file) and bc_steps >= 1, "
                             f"got {self.bc_demos!r} and {self.bc_steps}")
        if self.bc_demos is not None and not Path(self.bc_demos).is_file():
            raise ValueError(f"bc_demos: no such file {self.bc_demos}")


@dataclass
class DDPGSettings(Schedule):
    """SB3's DDPG, the paper's RL-RRT baseline, on the same stages and schedule."""

    buffer_size: int = 300_000  # replay buffer, transitions
    learning_starts: int = 10_000  # random steps before learning
    tau: float = 0.005  # the target networks' soft-update rate
    action_noise: float = 0.1  # std of the Gaussian exploration noise on the [-1, 1] actions
    gradient_steps: int = 16  # gradient steps per vec-env step (of n_envs transitions)

    algo: ClassVar[str] = "ddpg"
    RESUMED: ClassVar[tuple[str, ...]] = ("learning_rate", "batch_size", "gradient_steps")

    def check(self) -> None:
        if not (self.buffer_size > 0 and self.gradient_steps > 0 and self.learning_starts >= 0
                and self.action_noise >= 0 and 0 < self.tau <= 1):
            raise ValueError("DDPG needs buffer_size > 0, gradient_steps > 0, learning_starts >= 0, "
                             f"action_noise >= 0 and tau in (0, 1], got {self.buffer_size}, "
                             f"{self.gradient_steps}, {self.learning_starts}, {self.action_noise}, {self.tau}")


ALGOS = {cls.algo: cls for cls in (PPOSettings, DDPGSettings)}
Settings = PPOSettings | DDPGSettings


def field_names(cls: type) -> set[str]:
    return {f.name for f in dataclasses.fields(cls)}


def train_settings(algo: str = "ppo", **fields) -> Settings:
    """The settings of ``algo`` from one flat set of fields (the CLI's options, a test's): the
    other algorithm's fields do not apply and are left out, but PPO's cloning and critic warm-up,
    which change what a run learns, are refused for DDPG rather than dropped."""
    if algo not in ALGOS:
        raise ValueError(f"unknown algo {algo!r}: use {' or '.join(ALGOS)}")
    if algo == "ddpg" and fields.get("critic_warmup"):
        raise ValueError("critic_warmup freezes PPO's actor; DDPG has no such option (set it to 0)")
    if algo == "ddpg" and (fields.get("bc_steps") or fields.get("bc_demos") is not None):
        raise ValueError("bc_demos and bc_steps clone PPO's Gaussian mean; DDPG has no such option")
    unknown = set(fields) - set().union(*map(field_names, ALGOS.values()))
    if unknown:
        raise TypeError(f"unknown training settings {sorted(unknown)}")
    own = field_names(ALGOS[algo])
    return ALGOS[algo](**{k: v for k, v in fields.items() if k in own})


def saved(settings: Settings) -> dict:
    """The settings as a run's state.json keeps them."""
    return {"algo": settings.algo, **vars(settings)}
