"""Global planners that stitch the learned steering policy into kinodynamic plans.

    from planners import Problem, plan
    result = plan(Problem.from_scene("map2-dyn-20", 0), "rrt", seed=0)

    query = prepare("rrt", "map2-dyn-20", 0)  # everything checked, nothing planned yet
    result = query.run(seed=0)

What each planner can do is declared once, in ``planners.registry``; the paper's baselines live in
``planners.baselines``.

The names below load on first use, so that ``import planners.verify`` (the independent
verifier) does not pull in the simulator, the steer and torch.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "plan": "planners.api", "prepare": "planners.api", "Query": "planners.api",
    "PLANNERS": "planners.registry", "PlannerSpec": "planners.registry", "planner": "planners.registry",
    "settings_for": "planners.registry", "WAIT": "planners.registry",
    "Problem": "planners.problem", "PlanningError": "planners.problem", "PlanResult": "planners.result",
    "policy_net": "planners.policy", "env_config_for": "planners.policy", "planning_config": "planners.policy",
}
__all__ = list(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'planners' has no attribute {name!r}")
    return getattr(importlib.import_module(_EXPORTS[name]), name)


def __dir__() -> list[str]:
    return sorted(list(globals()) + __all__)
