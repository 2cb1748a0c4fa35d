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
paper's POLAMP-RRT. Those refusals are the registry's (``planners.registry``: its policy is "ddpg").
"""

from __future__ import annotations

from planners.rrt import POLAMPRRT


class RLRRT(POLAMPRRT):
    """POLAMP-RRT under its own name, so that its results say RL-RRT."""

    name = "RL-RRT"

