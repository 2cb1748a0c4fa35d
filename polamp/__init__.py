"""polamp: the command line and the planning sweeps' engine (``polamp.sweeps``) on top of
polamp_env, scenarios, agents and planners.

The paper: B. Angulo, A. Panov and K. Yakovlev, "Policy Optimization to Learn Adaptive
Motion Primitives in Path Planning With Dynamic Obstacles", IEEE Robotics and Automation
Letters, 2023.
"""

__version__ = "0.1.0"
