"""The batched env as a stable-baselines3 ``VecEnv`` (SB3 does not take gymnasium VectorEnvs)."""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from polamp_env.batched import BatchedParkingEnv


class PolampVecEnv(VecEnv):
    """SB3's view of a ``BatchedParkingEnv``: done = terminated or truncated, the last
    observation of a finished episode in ``info["terminal_observation"]``, and
    ``info["is_success"]`` / ``"TimeLimit.truncated"`` as SB3's callbacks and GAE expect."""

    def __init__(self, env: BatchedParkingEnv | int = 16, config: dict | None = None) -> None:
        self.env = env if isinstance(env, BatchedParkingEnv) else BatchedParkingEnv(int(env), config)
        super().__init__(self.env.num_envs, self.env.single_observation_space, self.env.single_action_space)
        self._actions: np.ndarray | None = None
        self._seed: int | None = None

    def reset(self) -> np.ndarray:
        obs, _ = self.env.reset(seed=self._seed)
        self._seed = None
        return obs

    def seed(self, seed: int | None = None):
        self._seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        obs, rewards, terminated, truncated, infos = self.env.step(self._actions)
        dones = terminated | truncated
        success, final = infos["is_success"], infos.get("final_obs")
        out = [{"is_success": bool(success[i])} for i in range(self.num_envs)]
        for i in np.flatnonzero(dones):
            out[i]["terminal_observation"] = final[i]
            out[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return obs, rewards.astype(np.float32), dones, out

    def close(self) -> None:
        self.env.close()

    def get_attr(self, attr_name: str, indices=None) -> list:
        return [getattr(self.env, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name: str, value, indices=None) -> None:
        setattr(self.env, attr_name, value)

    def env_method(self, method_name: str, *args, indices=None, **kwargs) -> list:
        return [getattr(self.env, method_name)(*args, **kwargs) for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._indices(indices))

    def _indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)
