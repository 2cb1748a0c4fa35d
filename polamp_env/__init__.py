"""polamp_env: the POLAMP parking-lot simulator as a gymnasium / highway-env scenario.

The paper: B. Angulo, A. Panov and K. Yakovlev, "Policy Optimization to Learn Adaptive
Motion Primitives in Path Planning With Dynamic Obstacles", IEEE Robotics and Automation
Letters, 2023.

``import polamp_env`` registers ``polamp-parking-v0``; ``gymnasium.make("polamp_env:polamp-parking-v0")``
works without the import. ``gymnasium.make_vec("polamp-parking-v0", num_envs=N)`` gives the
batched numba twin (``polamp_env.batched``); ``polamp_env.sb3.PolampVecEnv`` hands it to SB3.
"""

from gymnasium.envs.registration import register, registry

from polamp_env.kernel_cache import use_kernel_cache

use_kernel_cache()  # before any kernel is compiled: see polamp_env/kernel_cache.py

ENV_ID = "polamp-parking-v0"

if ENV_ID not in registry:  # a second import (or a reload) must not register it twice
    register(id=ENV_ID, entry_point="polamp_env.envs.parking:PolampParkingEnv",
             vector_entry_point="polamp_env.batched:BatchedParkingEnv")

__all__ = ["ENV_ID", "video"]

# submodules reachable as attributes after ``import polamp_env``, imported on first use: video pulls
# in imageio and the renderer, which registering the env does not need
_LAZY = ("video",)


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return importlib.import_module(f"polamp_env.{name}")
    raise AttributeError(f"module 'polamp_env' has no attribute {name!r}")
