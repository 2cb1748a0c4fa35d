"""agents: the steering policy of POLAMP: PPO training with the curriculum, evaluation, and
the shipped checkpoints (weights only) with their loader.

The paper: B. Angulo, A. Panov and K. Yakovlev, "Policy Optimization to Learn Adaptive
Motion Primitives in Path Planning With Dynamic Obstacles", IEEE Robotics and Automation
Letters, 2023.
"""
