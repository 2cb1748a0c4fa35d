"""The batched twin of ``polamp-parking-v0``: N cars stepped in one compiled call.

Training PPO on two cores needs an environment far faster than a pymunk step, so this one
keeps every car's state in arrays and runs dynamics, lidar (exact ray vs rectangle, culled
by each rectangle's angular span), collision (separating axes) and reward in numba. Its
semantics are the pymunk env's (same config, tasks, reward, termination); the tests hold the
two equal step by step. It is a gymnasium ``VectorEnv`` with same-step auto-reset, reached
by ``gymnasium.make_vec("polamp-parking-v0", num_envs=N)``; ``polamp_env.sb3`` adapts it to SB3.
"""

from __future__ import annotations

import numba
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from polamp_env import config as config_module, core
from polamp_env.core import REWARD_TERMS
from polamp_env.tasks import ConfigError, TaskSource
from polamp_env.traffic import Traffic
from scenarios.tolerance import GoalTolerance


@numba.njit(cache=True)
def _step_all(actions, state, goal, start_heading, control, steps, distance, scene_of, scene, npc_tab, npc_count,
              p, spec, shaping, tolerance, weights, max_steps, obs, reward, terminated, truncated, success, collided,
              terms, last_ranges):
    """One step of every env (see PolampParkingEnv.step for the meaning of each line)."""
    car = np.empty(core.RECT)
    new, wanted = np.empty((1, 5)), np.empty((1, 2))
    for i in range(state.shape[0]):  # serial: a parallel loop stalls whenever the learner holds a core
        control[i, 0] = min(max(actions[i, 0], -1.0), 1.0) * p[core.A_MAX]
        control[i, 1] = min(max(actions[i, 1], -1.0), 1.0) * p[core.OMEGA_MAX]
        steps[i] += 1
        k = min(steps[i], npc_tab.shape[1] - 1)
        sc = scene_of[i]
        hit = core.drive(state[i], control[i, :1], control[i, 1:], p, scene, sc, npc_tab[i, k], npc_count[i],
                         new, wanted, car)
        state[i] = new[0]
        last = distance[i]
        distance[i] = core.progress_distance(state[i], goal[i], shaping)
        win = core.goal_reached(state[i], goal[i], tolerance) and not hit
        reward[i] = core.reward_into(win, hit, last, distance[i], state[i, 3], wanted[0], p, weights, terms[i])
        success[i], collided[i] = win, hit
        terminated[i] = win or hit
        truncated[i] = (not terminated[i]) and steps[i] >= max_steps
        core.observe(state[i], goal[i], start_heading[i], control[i], scene, sc, npc_tab[i], steps[i],
                     npc_count[i], p, spec, obs[i], last_ranges[i], False)


class BatchedParkingEnv(VectorEnv):
    """``num_envs`` copies of polamp-parking-v0 with the same config, stepped together.

    Every env draws its tasks from the config's task source with its own seeded generator;
    an env that terminates or truncates is reset within the same step (its last observation
    is in ``infos["final_obs"]``, masked by ``infos["_final_obs"]``).
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 16, config: dict | None = None, render_mode: str | None = None) -> None:
        if int(num_envs) < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        if render_mode is not None:
            raise ValueError("the batched env does not render; use polamp-parking-v0 with render_mode='rgb_array'")
        self.num_envs = n = int(num_envs)
        self.config = config_module.resolve(config_module.default_config(), config)
        c = self.config
        self.car, self.limits = config_module.vehicle_model(c)
        self.single_observation_space, self.single_action_space = config_module.spaces(c)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self.source = TaskSource.from_config(c)
        self.scene = core.pack_scenes(self.source.boxes, [sc.size for sc in self.source.scenes], bool(c["border"]),
                                      polygons=[sc.convex_parts() for sc in self.source.scenes])
        self.params = core.car_params(self.limits, self.car)
        self.obs_spec = config_module.observation_spec(c)
        self.shaping = config_module.progress_shaping(c)
        self._tolerance = GoalTolerance.of(c["goal_tolerance"]).array()
        self._weights = np.asarray(c["reward_weights"], dtype=np.float64)
        self._max_steps = int(c["max_steps"])
        self._period = self.source.control_period
        n_obs = self.single_observation_space.shape[0]
        self.state, self.goal = np.zeros((n, 5)), np.zeros((n, 5))
        self.start_heading, self.control = np.zeros(n), np.zeros((n, 2))
        self.steps = np.zeros(n, dtype=np.int64)
        self.distance = np.zeros(n)  # rho of r_field (core.progress_distance), per env
        self.scene_of = np.zeros(n, dtype=np.int64)
        # NPC body-centre poses per env and step, (n, T, max NPCs, 3): the episode plus what the
        # observation looks ahead
        self.npc_tab = np.zeros((n, self._max_steps + 1 + core.lookahead(self.obs_spec), self.source.max_npcs, 3))
        self.npc_count = np.zeros(n, dtype=np.int64)
        self._obs = np.zeros((n, n_obs), dtype=np.float32)
        self._last_ranges = np.zeros((n, len(self.obs_spec.offsets)))
        self._reward = np.zeros(n)
        self._terminated, self._truncated = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        self._success, self._collided = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        self._terms = np.zeros((n, len(REWARD_TERMS)))
        self._rngs = [np.random.default_rng(i) for i in range(n)]
        self._has_task = np.zeros(n, dtype=bool)  # step() needs every env on a task
        self._extra_npc_poses = None
        if self.source.extra_npcs:
            self._extra_npc_poses = Traffic(self.source.extra_npcs, 1, self.limits, self.car).centers_at_step(0).copy()

    # ------------------------------------------------------------------ resets
    def pose_problem(self, scene: int, state: np.ndarray, npc_poses: np.ndarray | None = None) -> str | None:
        """What is wrong with the car at ``state`` on scene ``scene`` (outside the map, in an
        obstacle, on one of the cars at ``npc_poses``), or None."""
        return core.pose_problem(self.scene, scene, state, self.params, npc_poses)

    def reset_one(self, i: int, task=None, scene: int = 0) -> None:
        """Put env ``i`` on a new task: drawn from the task source, or the ``task`` given."""
        source = self.source
        if task is None:
            extra = self._extra_npc_poses
            scene, task = source.draw(self._rngs[i], lambda s, st: self.pose_problem(s, st, extra) is None)
        for st, what in ((task.start, "start"), (task.goal, "goal")):
            problem = self.pose_problem(scene, st)
            if problem:
                raise ConfigError(f"the {what} {np.round(st[:3], 3).tolist()} puts the car {problem}")
        n_npcs = len(task.npcs)
        if n_npcs > self.npc_tab.shape[2]:
            raise ConfigError(f"a task has {n_npcs} NPCs, more than the {self.npc_tab.shape[2]} the env was sized for")
        if n_npcs:
            traffic = Traffic(task.npcs, self._period, self.limits, self.car)
            self.npc_tab[i, :, :n_npcs] = traffic.centers_until(self.npc_tab.shape[1] - 1).transpose(1, 0, 2)
            problem = self.pose_problem(scene, task.start, self.npc_tab[i, 0, :n_npcs])
            if problem:
                raise ConfigError(f"the start {np.round(task.start[:3], 3).tolist()} puts the car {problem}")
        self.npc_count[i] = n_npcs
        self.scene_of[i] = scene
        self.state[i] = task.start
        self.state[i, 3] = min(max(self.state[i, 3], self.limits.v_min), self.limits.v_max)
        self.goal[i] = task.goal
        self.start_heading[i] = self.state[i, 2]
        self.control[i] = 0.0
        self.steps[i] = 0
        self.distance[i] = core.progress_distance(self.state[i], self.goal[i], self.shaping)
        self._has_task[i] = True
        self._observe_one(i)

    def _observe_one(self, i: int) -> None:
        core.observe(self.state[i], self.goal[i], self.start_heading[i], self.control[i], self.scene,
                     self.scene_of[i], self.npc_tab[i], self.steps[i], self.npc_count[i], self.params, self.obs_spec,
                     self._obs[i], self._last_ranges[i], True)

    def observations(self) -> np.ndarray:
        """A copy of every env's current observation (after ``reset_one``, before any step)."""
        return self._obs.copy()

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        """Reset every env; ``seed`` (an int or one per env) reseeds their task draws."""
        if options and "config" in options:
            raise ValueError("the batched env takes its config at construction; make a new one to change it")
        if seed is not None:
            many = isinstance(seed, (list, tuple, np.ndarray))
            seeds = seed if many else [int(seed) + i for i in range(self.num_envs)]
            if len(seeds) != self.num_envs:
                raise ValueError(f"got {len(seeds)} seeds for {self.num_envs} envs")
            self._rngs = [np.random.default_rng(s) for s in seeds]
        for i in range(self.num_envs):
            self.reset_one(i)
        return self._obs.copy(), {}

    # ------------------------------------------------------------------ steps
    def step(self, actions):
        if not self._has_task.all():
            missing = np.flatnonzero(~self._has_task)
            raise RuntimeError(f"call reset() (or reset_one for envs {missing[:10].tolist()}) before step(): "
                               "those envs have no task yet")
        actions = np.asarray(actions, dtype=np.float64)
        if actions.shape != (self.num_envs, 2):
            raise ValueError(f"actions must have shape ({self.num_envs}, 2), got {actions.shape}")
        if not np.isfinite(actions).all():
            bad = np.flatnonzero(~np.isfinite(actions).all(axis=1))
            raise ValueError(f"actions must be finite; envs {bad.tolist()} got {actions[bad].tolist()}")
        _step_all(actions, self.state, self.goal, self.start_heading, self.control, self.steps, self.distance,
                  self.scene_of, self.scene, self.npc_tab, self.npc_count, self.params, self.obs_spec, self.shaping,
                  self._tolerance,
                  self._weights, self._max_steps, self._obs, self._reward, self._terminated, self._truncated,
                  self._success, self._collided, self._terms, self._last_ranges)
        infos = {"is_success": self._success.copy(), "is_collision": self._collided.copy()}
        for t, name in enumerate(REWARD_TERMS):
            infos[name] = self._terms[:, t].copy()
        done = np.flatnonzero(self._terminated | self._truncated)
        if len(done):
            final = np.empty(self.num_envs, dtype=object)
            mask = np.zeros(self.num_envs, dtype=bool)
            mask[done] = True
            for i in done:
                final[i] = self._obs[i].copy()
                self.reset_one(int(i))
            infos["final_obs"], infos["_final_obs"] = final, mask
        return self._obs.copy(), self._reward.copy(), self._terminated.copy(), self._truncated.copy(), infos

    def set_goal_tolerance(self, distance: float, heading: float) -> None:
        """Change the success tolerance of every env (the tolerance curriculum of training)."""
        if not (distance > 0 and heading > 0):
            raise ValueError(f"goal tolerance must be positive, got {distance}, {heading}")
        self._tolerance[0], self._tolerance[1] = distance, heading
        self.config["goal_tolerance"].update(distance=distance, heading=heading)

    def close_extras(self, **kwargs) -> None:
        pass
