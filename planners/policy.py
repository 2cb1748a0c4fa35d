"""A policy as the planners take it: from whatever the caller holds (a PolicyNet, an SB3 model, a
checkpoint path, or None for the planners' default) to a PolicyNet, and the env options it was
trained in. The checkpoint itself (loading, its recorded env, its spaces) is ``agents.policy``'s."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Union

from planners.problem import PlanningError, Problem, short
from planners.steer import PolicyNet, gear_mismatch

if TYPE_CHECKING:
    from stable_baselines3.common.base_class import BaseAlgorithm

# what a planner takes as its policy: a PolicyNet, an SB3 PPO (RL-RRT: DDPG) model, a checkpoint
# path, or None for the planners' default (agents.policy.PLANNERS_DEFAULT, the moving-car policy)
PolicyLike = Union[PolicyNet, "BaseAlgorithm", str, Path, None]


def policy_net(policy: PolicyLike = None) -> PolicyNet:
    """A PolicyNet from a PolicyNet, an SB3 PPO model, a checkpoint path, or None (the planners'
    default, ``agents.policy.PLANNERS_DEFAULT``: the moving-car policy; the empty-stage one
    drives through boxes, 0/12 map tasks solved).
    Anything else is refused here, by kind, rather than failing deep inside PolicyNet."""
    if isinstance(policy, PolicyNet):
        return policy
    if policy is None or isinstance(policy, (str, Path)):
        from agents.policy import PLANNERS_DEFAULT, CheckpointError, load_policy

        try:
            return PolicyNet(load_policy(PLANNERS_DEFAULT if policy is None else policy))
        except CheckpointError as exc:
            raise PlanningError(str(exc)) from exc
    from stable_baselines3.common.base_class import BaseAlgorithm

    if isinstance(policy, BaseAlgorithm):
        return PolicyNet(policy)
    raise PlanningError("policy must be a PolicyNet, an SB3 PPO model, a checkpoint path or None (the planners' "
                        f"default policy), got {type(policy).__name__} {short(policy)}")


def env_config_for(policy: PolicyNet) -> dict:
    """The env options the policy was trained with (``agents.policy.trained_env``, worked out once
    per policy). Plan with ``Problem(config=env_config_for(policy))``."""
    return dict(policy.trained_env)


def planning_config(policy: PolicyNet, reverse: bool) -> dict:
    """The env options to plan with ``policy`` (``env_config_for``), refusing a policy trained for
    another gear than ``reverse`` asks for: a forward-only policy cannot steer a car that may reverse
    (nor the other way round), and silently planning forward-only would hide what was asked."""
    config = env_config_for(policy)
    problem = gear_mismatch(bool(config.get("reverse", False)), reverse)
    if problem:
        raise PlanningError(problem)
    return config


def check_stop_pair(problem: Problem, stop_policy: PolicyNet) -> None:
    """Refuse a stop policy that drives in another gear than ``problem`` (as the search's policy
    observes it) or observes it otherwise: both policies steer the same tree."""
    config = planning_config(stop_policy, problem.limits.v_min < 0)
    if problem.for_policy(config) is not problem:
        raise PlanningError(f"the stop policy was trained with the env options {config}, which the "
                            f"problem (as the search's policy observes it: {problem.config}) does "
                            "not have: pair policies that observe the scene alike")
