"""Global planners that stitch the learned steering policy into kinodynamic plans.

    from planners import Problem, plan
    result = plan(Problem.from_scene("map2-dyn-20", 0), "rrt", seed=0)

The names below load on first use, so that ``import planners.verify`` (the independent
verifier) does not pull in the simulator, the steer and torch.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "plan": "planners.api", "settings_for": "planners.api", "PLANNERS": "planners.api", "WAIT": "planners.api",
    "uses_policy": "planners.api", "check_policy": "planners.api", "check_reverse": "planners.api",
    "check_stop_policy": "planners.api", "STOPPING": "planners.api",
    "steers_with_policy": "planners.api", "problem_config": "planners.api",
    "Problem": "planners.problem", "PlanningError": "planners.problem", "PlanResult": "planners.result",
    "policy_net": "planners.search", "env_config_for": "planners.search", "planning_config": "planners.search",
}
__all__ = list(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'planners' has no attribute {name!r}")
    return getattr(importlib.import_module(_EXPORTS[name]), name)


def __dir__() -> list[str]:
    return sorted(list(globals()) + __all__)
