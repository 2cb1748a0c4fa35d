"""The paper's baselines: A*-CMP, RRT-ES and RRT-DWA, RL-RRT, and OMPL's SST* and RRTX-Dubins.
``planners.plan(problem, "astar-cmp")`` and the other names of ``planners.registry``."""
