"""RL-RRT (H.-T. L. Chiang, J. Hsu, M. Fiser, L. Tapia, A. Faust, "RL-RRT: Kinodynamic motion
planning via learning reachability estimators from RL policies", RA-L 2019), as the paper ran it:
``planners.plan(problem, "rl-rrt", policy="runs/ddpg/best-dynamic.zip")``.

The paper: "Similarly to POLAMP it is a combination of the global planner, RRT, with the
learnable local planner, based on the DDPG policy", trained on POLAMP's own task sets, with the
same RRT parameters as POLAMP-RRT (N_max 1500, N_nbs 5, R_ext 10 m, D 30 m) and its dynamic
agent pi^dyn_{w-theta}. It names no reachability estimator (the original RL-RRT's learned
time-to-reach, which ranks the nearest nodes), so none is built here: RL-RRT is POLAMP-RRT's
search and settings (``RRTSettings``) with an SB3 DDPG actor in RL-Steer's compiled loop, and
only the steer differs between the two planners.

It takes only a DDPG policy (a checkpoint of ``polamp train --algo ddpg``, a DDPG model or its
PolicyNet); none ships with the package (the repository's ``agents/checkpoints/ddpg/`` holds the
trained agents), so it has no default, and a PPO policy is refused (plan that with
"rrt"). POLAMP's planners in turn refuse a DDPG policy, so a result named "rrt" always means the
paper's POLAMP-RRT.
"""

from __future__ import annotations

from typing import ClassVar

from planners.problem import PlanningError, Problem
from planners.result import PlanResult
from planners.rrt import POLAMPRRT
from planners.search import PolicyLike


class RLRRT(POLAMPRRT):
    name = "RL-RRT"
    policy_algo: ClassVar[str] = "ddpg"

    def make_steer(self, policy: PolicyLike):
        if policy is None:
            raise PlanningError("RL-RRT steers with a DDPG policy and none ships with the package: give a DDPG "
                                "checkpoint (polamp plan --checkpoint X.zip): one of the repository's "
                                "agents/checkpoints/ddpg/, or one trained with polamp train --algo ddpg")
        return super().make_steer(policy)


def plan_rl_rrt(problem: Problem, policy: PolicyLike, **settings) -> PlanResult:
    """RL-RRT on ``problem``: ``planners.plan(problem, "rl-rrt", policy, **settings)``."""
    from planners.api import plan  # the api imports this module

    return plan(problem, "rl-rrt", policy, **settings)
