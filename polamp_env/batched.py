"""The batched twin of ``polamp-parking-v0``: N cars stepped in one compiled call.

Training PPO on two cores needs an environment far faster than a pymunk step, so this one
keeps every car's state in arrays and runs dynamics, lidar (exact ray vs rectangle, culled
by each rectangle's angular span), collision (separating axes) and reward in numba. Its
semantics are the pymunk env's (same config, tasks, reward, termination); the tests hold the
two equal step by step. It is a gymnasium ``VectorEnv`` with same-step auto-reset, reached
by ``gymnasium.make_vec("polamp-parking-v0", num_envs=N)``; ``polamp_env.sb3`` adapts it to SB3.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from polamp_env import config as config_module
from polamp_env import dynamics
from polamp_env.config import DELTA_SCALE, POSITION_SCALE, REWARD_TERMS
from polamp_env.tasks import ConfigError, TaskSource
from polamp_env.traffic import Traffic

# a rectangle for the kernels: centre x, y, cos, sin of its heading, half length, half width, radius
RECT = 7


def rects(boxes: np.ndarray) -> np.ndarray:
    """``(n, 5)`` boxes (x, y, theta, length, width) as ``(n, RECT)`` kernel rectangles."""
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 5)
    hl, hw = boxes[:, 3] / 2, boxes[:, 4] / 2
    return np.column_stack([boxes[:, 0], boxes[:, 1], np.cos(boxes[:, 2]), np.sin(boxes[:, 2]), hl, hw,
                            np.hypot(hl, hw)])


@numba.njit(cache=True)
def _ray_rect(ox, oy, dx, dy, r):
    """Distance along the unit ray (o, d) to rectangle ``r``, inf if missed; 0 from inside."""
    px, py = ox - r[0], oy - r[1]
    c, s = r[2], r[3]
    lx, ly = c * px + s * py, -s * px + c * py
    ldx, ldy = c * dx + s * dy, -s * dx + c * dy
    tmin, tmax = -np.inf, np.inf
    for o, d, h in ((lx, ldx, r[4]), (ly, ldy, r[5])):
        if abs(d) < 1e-15:
            if o < -h or o > h:
                return np.inf
        else:
            t1, t2 = (-h - o) / d, (h - o) / d
            if t1 > t2:
                t1, t2 = t2, t1
            tmin, tmax = max(tmin, t1), min(tmax, t2)
    if tmax < tmin or tmax < 0.0:
        return np.inf
    return max(tmin, 0.0)


@numba.njit(cache=True)
def _scan_rect(cx, cy, heading, r, max_range, cos_b, sin_b, out):
    """Lower ``out`` (per-beam ranges) where the beams meet rectangle ``r``, testing only the
    beams inside the angular span of its bounding circle."""
    ddx, ddy = r[0] - cx, r[1] - cy
    dist = math.hypot(ddx, ddy)
    if dist - r[6] >= max_range:
        return
    nb = out.shape[0]
    if dist <= r[6]:
        k_lo, k_hi = 0, nb - 1
    else:
        spacing = 2.0 * math.pi / nb
        phi = math.atan2(ddy, ddx) - heading
        half = math.asin(r[6] / dist) + 1e-9
        k_lo, k_hi = int(math.ceil((phi - half) / spacing)), int(math.floor((phi + half) / spacing))
        if k_hi - k_lo >= nb:
            k_lo, k_hi = 0, nb - 1
    for kk in range(k_lo, k_hi + 1):
        k = kk % nb
        t = _ray_rect(cx, cy, cos_b[k], sin_b[k], r)
        if t < out[k]:
            out[k] = t


@numba.njit(cache=True)
def _rects_overlap(a, b):
    """Separating-axis test of two rectangles (touching is not overlapping)."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    if math.hypot(dx, dy) >= a[6] + b[6]:
        return False
    for ux, uy in ((a[2], a[3]), (-a[3], a[2]), (b[2], b[3]), (-b[3], b[2])):
        ra = a[4] * abs(a[2] * ux + a[3] * uy) + a[5] * abs(-a[3] * ux + a[2] * uy)
        rb = b[4] * abs(b[2] * ux + b[3] * uy) + b[5] * abs(-b[3] * ux + b[2] * uy)
        if abs(dx * ux + dy * uy) >= ra + rb:
            return False
    return True


@numba.njit(cache=True)
def _outside(a, width, height):
    """Whether any corner of rectangle ``a`` lies beyond the map's edge."""
    for sl in (-1.0, 1.0):
        for sw in (-1.0, 1.0):
            x = a[0] + sl * a[4] * a[2] - sw * a[5] * a[3]
            y = a[1] + sl * a[4] * a[3] + sw * a[5] * a[2]
            if x < 0.0 or x > width or y < 0.0 or y > height:
                return True
    return False


@numba.njit(cache=True)
def _car_rect(state, offset, hl, hw, out):
    """The robot's body as a kernel rectangle, from its rear-axle state."""
    c, s = math.cos(state[2]), math.sin(state[2])
    out[0], out[1], out[2], out[3] = state[0] + offset * c, state[1] + offset * s, c, s
    out[4], out[5], out[6] = hl, hw, math.hypot(hl, hw)


@numba.njit(cache=True)
def _npc_rect(pose, hl, hw, out):
    out[0], out[1], out[2], out[3] = pose[0], pose[1], math.cos(pose[2]), math.sin(pose[2])
    out[4], out[5], out[6] = hl, hw, math.hypot(hl, hw)


@numba.njit(cache=True)
def _collides(car, static, lo, hi, npc_poses, n_npcs, hl, hw, width, height, border, with_npcs):
    if border and _outside(car, width, height):
        return True
    for m in range(lo, hi):
        if _rects_overlap(car, static[m]):
            return True
    if with_npcs:
        tmp = np.empty(RECT)
        for j in range(n_npcs):
            _npc_rect(npc_poses[j], hl, hw, tmp)
            if _rects_overlap(car, tmp):
                return True
    return False


@numba.njit(cache=True)
def _observe(state, goal, start_heading, control, car, static, lo, hi, npc_poses, n_npcs, hl, hw,
             width, height, border, offsets, max_range, p, obs, last, first):
    """Fill ``obs`` (float32) exactly as ``PolampParkingEnv._observe`` does. ``last`` holds the
    previous step's ranges (read and updated when obs has room for the deltas; ``first``: none yet)."""
    nb = offsets.shape[0]
    ranges = np.full(nb, max_range)
    cos_b, sin_b = np.empty(nb), np.empty(nb)
    cx, cy, heading = car[0], car[1], state[2]
    for k in range(nb):
        cos_b[k], sin_b[k] = math.cos(heading + offsets[k]), math.sin(heading + offsets[k])
    if border:
        for k in range(nb):
            t = np.inf
            if cos_b[k] > 0.0:
                t = (width - cx) / cos_b[k]
            elif cos_b[k] < 0.0:
                t = -cx / cos_b[k]
            if sin_b[k] > 0.0:
                t = min(t, (height - cy) / sin_b[k])
            elif sin_b[k] < 0.0:
                t = min(t, -cy / sin_b[k])
            ranges[k] = min(ranges[k], max(t, 0.0))
    for m in range(lo, hi):
        _scan_rect(cx, cy, heading, static[m], max_range, cos_b, sin_b, ranges)
    tmp = np.empty(RECT)
    for j in range(n_npcs):
        _npc_rect(npc_poses[j], hl, hw, tmp)
        _scan_rect(cx, cy, heading, tmp, max_range, cos_b, sin_b, ranges)
    for k in range(nb):
        obs[k] = ranges[k] / max_range
    x, y, theta, v, gamma = state[0], state[1], state[2], state[3], state[4]
    c, s = math.cos(theta), math.sin(theta)
    dx, dy = goal[0] - x, goal[1] - y
    obs[nb + 0] = (c * dx + s * dy) / POSITION_SCALE
    obs[nb + 1] = (-s * dx + c * dy) / POSITION_SCALE
    obs[nb + 2] = dynamics._wrap(goal[2] - theta) / math.pi
    obs[nb + 3] = (goal[3] - v) / p[3]
    obs[nb + 4] = (goal[4] - gamma) / p[4]
    obs[nb + 5] = dynamics._wrap(theta - start_heading) / math.pi
    obs[nb + 6] = v / p[3]
    obs[nb + 7] = gamma / p[4]
    obs[nb + 8] = control[0] / p[0]
    obs[nb + 9] = control[1] / p[1]
    if obs.shape[0] > nb + 10:
        for k in range(nb):
            obs[nb + 10 + k] = 0.0 if first else (ranges[k] - last[k]) / DELTA_SCALE
            last[k] = ranges[k]


@numba.njit(cache=True)
def _step_all(actions, state, goal, start_heading, control, steps, distance, scene_of, box_lo, box_hi, sizes,
              static, npc_tab, npc_count, geometry, border, offsets, max_range, p, tolerance, weights, max_steps,
              obs, reward, terminated, truncated, success, collided, terms, last_ranges):
    """One step of every env (see PolampParkingEnv.step for the meaning of each line)."""
    offset, hl, hw = geometry[0], geometry[1], geometry[2]
    for i in range(state.shape[0]):  # serial: a parallel loop stalls whenever the learner holds a core
        a = min(max(actions[i, 0], -1.0), 1.0) * p[0]
        w = min(max(actions[i, 1], -1.0), 1.0) * p[1]
        control[i, 0], control[i, 1] = a, w
        new, wanted = np.empty((1, 5)), np.empty((1, 2))
        dynamics.step_into(state[i:i + 1], control[i:i + 1, 0], control[i:i + 1, 1], p, new, wanted)
        state[i] = new[0]
        steps[i] += 1
        k = min(steps[i], npc_tab.shape[2] - 1)
        car = np.empty(RECT)
        _car_rect(state[i], offset, hl, hw, car)
        sc = scene_of[i]
        width, height = sizes[sc, 0], sizes[sc, 1]
        hit = _collides(car, static, box_lo[sc], box_hi[sc], npc_tab[i, :, k], npc_count[i], hl, hw,
                        width, height, border, True)
        last = distance[i]
        distance[i] = math.hypot(goal[i, 0] - state[i, 0], goal[i, 1] - state[i, 1])
        heading_error = abs(dynamics._wrap(goal[i, 2] - state[i, 2]))
        ok = distance[i] <= tolerance[0] and heading_error <= tolerance[1]
        if tolerance[2] >= 0.0:
            ok = ok and abs(goal[i, 3] - state[i, 3]) <= tolerance[2]
        win = ok and not hit
        v = state[i, 3]
        terms[i, 0] = 1.0 if win else 0.0
        terms[i, 1] = -1.0 if hit else 0.0
        terms[i, 2] = last - distance[i]
        terms[i, 3] = -1.0
        terms[i, 4] = -1.0 if v < 0.0 else 0.0
        terms[i, 5] = -1.0 if (wanted[0, 0] > p[3] or wanted[0, 0] < p[2] < 0.0) else 0.0
        terms[i, 6] = -1.0 if abs(wanted[0, 1]) > p[4] else 0.0
        total = 0.0
        for t in range(terms.shape[1]):
            total += weights[t] * terms[i, t]
        reward[i] = total
        success[i], collided[i] = win, hit
        terminated[i] = win or hit
        truncated[i] = (not terminated[i]) and steps[i] >= max_steps
        _observe(state[i], goal[i], start_heading[i], control[i], car, static, box_lo[sc], box_hi[sc],
                 npc_tab[i, :, k], npc_count[i], hl, hw, width, height, border, offsets, max_range, p, obs[i],
                 last_ranges[i], False)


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
        boxes = [rects(b) for b in self.source.boxes]
        self._static = np.concatenate(boxes) if boxes else np.zeros((0, RECT))
        bounds = np.cumsum([0] + [len(b) for b in boxes])
        self._box_lo, self._box_hi = bounds[:-1].astype(np.int64), bounds[1:].astype(np.int64)
        self._sizes = np.array([s.size for s in self.source.scenes], dtype=np.float64)
        self._params = dynamics.params(self.limits, self.car)
        self._geometry = np.array([self.car.center_offset, self.car.length / 2, self.car.width / 2])
        self._offsets = config_module.beam_offsets(c)
        self._range = float(c["lidar"]["range"])
        tol = c["goal_tolerance"]
        self._tolerance = np.array([tol["distance"], tol["heading"], -1.0 if tol["speed"] is None else tol["speed"]])
        self._weights = np.asarray(c["reward_weights"], dtype=np.float64)
        self._max_steps = int(c["max_steps"])
        self._border = bool(c["border"])
        self._period = self.source.control_period
        n_obs = self.single_observation_space.shape[0]  # + the ranges' deltas when lidar.deltas is on
        self.state, self.goal = np.zeros((n, 5)), np.zeros((n, 5))
        self.start_heading, self.control = np.zeros(n), np.zeros((n, 2))
        self.steps, self.distance = np.zeros(n, dtype=np.int64), np.zeros(n)
        self.scene_of = np.zeros(n, dtype=np.int64)
        self.npc_tab = np.zeros((n, self.source.max_npcs, self._max_steps + 1, 3))
        self.npc_count = np.zeros(n, dtype=np.int64)
        self._obs = np.zeros((n, n_obs), dtype=np.float32)
        self._last_ranges = np.zeros((n, len(self._offsets)))
        self._reward = np.zeros(n)
        self._terminated, self._truncated = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        self._success, self._collided = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        self._terms = np.zeros((n, len(REWARD_TERMS)))
        self._rngs = [np.random.default_rng(i) for i in range(n)]
        self._car_buf = np.empty(RECT)
        self._no_npcs = np.zeros((0, 3))
        self._extra_npc_poses = None
        if self.source.extra_npcs:
            self._extra_npc_poses = Traffic(self.source.extra_npcs, 1, self.limits, self.car).centers_at_step(0).copy()

    # ------------------------------------------------------------------ resets
    def _is_free(self, scene: int, state: np.ndarray, npc_poses: np.ndarray | None = None) -> bool:
        return self._pose_problem(scene, state, npc_poses) is None

    def _pose_problem(self, scene: int, state: np.ndarray, npc_poses: np.ndarray | None = None) -> str | None:
        """What is wrong with the car at ``state`` (outside the map, in an obstacle), or None."""
        car, (offset, hl, hw) = self._car_buf, self._geometry
        _car_rect(np.asarray(state, dtype=np.float64), offset, hl, hw, car)
        w, h = self._sizes[scene]
        if _outside(car, w, h):
            return f"outside the map [0, {w:g}] x [0, {h:g}]"
        poses = self._no_npcs if npc_poses is None else npc_poses
        if _collides(car, self._static, self._box_lo[scene], self._box_hi[scene], poses, len(poses), hl, hw,
                     w, h, False, len(poses) > 0):
            return "inside an obstacle" if npc_poses is None else "on a moving car at t = 0"
        return None

    def reset_one(self, i: int, task=None, scene: int = 0) -> None:
        """Put env ``i`` on a new task: drawn from the task source, or the ``task`` given."""
        source = self.source
        if task is None:
            scene, task = source.draw(self._rngs[i], lambda s, st: self._is_free(s, st, self._extra_npc_poses))
        for st, what in ((task.start, "start"), (task.goal, "goal")):
            problem = self._pose_problem(scene, st)
            if problem:
                raise ConfigError(f"the {what} {np.round(st[:3], 3).tolist()} puts the car {problem}")
        n_npcs = len(task.npcs)
        if n_npcs > self.npc_tab.shape[1]:
            raise ConfigError(f"a task has {n_npcs} NPCs, more than the {self.npc_tab.shape[1]} the env was sized for")
        if n_npcs:
            traffic = Traffic(task.npcs, self._period, self.limits, self.car)
            self.npc_tab[i, :n_npcs] = traffic.centers_until(self._max_steps)
            problem = self._pose_problem(scene, task.start, self.npc_tab[i, :n_npcs, 0])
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
        self.distance[i] = math.hypot(self.goal[i, 0] - self.state[i, 0], self.goal[i, 1] - self.state[i, 1])
        self._observe_one(i)

    def _observe_one(self, i: int) -> None:
        sc = self.scene_of[i]
        car = np.empty(RECT)
        _car_rect(self.state[i], self._geometry[0], self._geometry[1], self._geometry[2], car)
        k = min(self.steps[i], self.npc_tab.shape[2] - 1)
        _observe(self.state[i], self.goal[i], self.start_heading[i], self.control[i], car, self._static,
                 self._box_lo[sc], self._box_hi[sc], self.npc_tab[i, :, k], self.npc_count[i], self._geometry[1],
                 self._geometry[2], self._sizes[sc, 0], self._sizes[sc, 1], self._border, self._offsets, self._range,
                 self._params, self._obs[i], self._last_ranges[i], True)

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        """Reset every env; ``seed`` (an int or one per env) reseeds their task draws."""
        if options and "config" in options:
            raise ValueError("the batched env takes its config at construction; make a new one to change it")
        if seed is not None:
            seeds = seed if isinstance(seed, (list, tuple, np.ndarray)) else [int(seed) + i for i in range(self.num_envs)]
            if len(seeds) != self.num_envs:
                raise ValueError(f"got {len(seeds)} seeds for {self.num_envs} envs")
            self._rngs = [np.random.default_rng(s) for s in seeds]
        for i in range(self.num_envs):
            self.reset_one(i)
        return self._obs.copy(), {}

    # ------------------------------------------------------------------ steps
    def step(self, actions):
        actions = np.asarray(actions, dtype=np.float64)
        if actions.shape != (self.num_envs, 2):
            raise ValueError(f"actions must have shape ({self.num_envs}, 2), got {actions.shape}")
        if not np.isfinite(actions).all():
            bad = np.flatnonzero(~np.isfinite(actions).all(axis=1))
            raise ValueError(f"actions must be finite; envs {bad.tolist()} got {actions[bad].tolist()}")
        _step_all(actions, self.state, self.goal, self.start_heading, self.control, self.steps, self.distance,
                  self.scene_of, self._box_lo, self._box_hi, self._sizes, self._static, self.npc_tab, self.npc_count,
                  self._geometry, self._border, self._offsets, self._range, self._params, self._tolerance,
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
