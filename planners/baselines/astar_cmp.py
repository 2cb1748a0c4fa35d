"""A*-CMP: a time-aware lattice planner over the car's own constant-acceleration rollouts.

The paper's strongest baseline (Lin et al. 2021, as the POLAMP paper ran it): POLAMP-A*'s
lattice (``n_steering`` steering angles over [-gamma_max, gamma_max], primitives ``horizon``
seconds long, f = g + eps * h) whose primitives are not steered by a policy but driven: from a
state, the steering turns towards each target angle at the rate limit omega_max while the car
accelerates at each of ``accelerations`` (the speed held within [v_min, v_max]); at a
standstill the car may also stand ``wait`` seconds. Every primitive is rolled out step by step
with ``core.step_into`` and checked at every step against the static scene
(``core.hits_static``) and against every NPC's known pose at that step
(``core.hits_cars`` on ``problem.npc_centers``), the NPC rectangles inflated by ``margin`` so
that a plan free at the stamps stays free between them (the verifier checks between stamps).

g is the time driven (s); h (s) is a distance to the goal over v_max (``planners.cost_to_go``,
shared with POLAMP-A*) from two backward Dijkstras over the static map, made once per query:
a turning-aware one over (x, y, heading) cells of forward arcs at up to the least turning
radius (``heuristic_cell``, ``heuristic_headings``), which knows from which side a goal must
be entered, and a plain one of the body centre's grid distance around the boxes, a
relaxation: a state it cannot lead to the goal is dropped, so a goal walled off from the
start is a quick no-plan. States are compared on a grid of position, heading, speed, steering
and (among moving cars, where the same place later is another state) time. Among moving
cars a primitive that hits a car after more than ``truncate`` seconds also yields its part up
to the last whole multiple of them.

The goal is connected by exact rollouts too: every primitive checks the goal tolerance at
every step, and from states behind the goal, within ``goal_distance`` and facing it within
``approach_cone``, a pure-pursuit rollout along the goal's heading line (lookahead distances
``lookaheads``, at each of ``approach_speeds``) tries to reach it. No curve (Dubins, Reeds-Shepp) is
used anywhere. A plan is returned only once ``planners.verify`` passes it; a rejected edge is
pruned with its subtree and the search goes on.

``solve_local`` plans from any state at any step of the NPC clock to any target state, and
returns the states and controls per step: the expert a behaviour-cloning run can imitate.
"""

from __future__ import annotations

import copy
import heapq
import math
import time
from dataclasses import dataclass, fields
from typing import NamedTuple

import numba
import numpy as np
from tqdm.auto import tqdm

from planners.controllers import admissible, cars_near
from planners.cost_to_go import CostToGo, state_metres
from planners.problem import PlanningError, Problem
from planners.result import PlanResult
from planners.search import (
    PlannerSettings,
    is_non_negative,
    is_number,
    is_positive,
    is_whole,
    require,
    verify_trajectory,
)
from polamp_env import core
from scenarios.tolerance import TRAIN_TOLERANCE, GoalTolerance

# what a rollout ended with
RAN, HIT, GOAL, HORIZON, MISSED = 0, 1, 2, 3, 4
# primitive rows: (mode, steering target, acceleration (an approach's: its speed), steps, lookahead)
STEER, HOLD, APPROACH = 0, 1, 2
_BRAKE = 1.0  # m/s^2: how hard an approach that must match the target's speed slows down


@dataclass
class CMPSettings(PlannerSettings):
    """A*-CMP's settings (the search is deterministic: ``seed`` is taken like the other planners')."""

    max_samples: int = 100000    # N_max: expansions (the time limit usually ends a search first)
    n_steering: int = 7          # steering targets over [-gamma_max, gamma_max]
    accelerations: tuple[float, ...] = (-5.0, 0.0, 5.0)  # m/s^2, each held over a primitive
    horizon: float = 3.0         # H, s
    # > 0: at a standstill among moving cars the car may also stand this long (0: never)
    wait: float = 1.0
    # > 0: among moving cars, a primitive that hits a car after more than this many seconds
    # also gives its part up to the last whole multiple of them before the hit (0: never)
    truncate: float = 1.0
    epsilon: float = 2.0         # weight on h
    cell: float = 1.0            # m, the state grid's position cell
    heading_cell: float = math.pi / 12
    speed_cell: float = 1.0      # m/s
    time_cell: float = 1.0       # s, among moving cars only
    heuristic_cell: float = 1.0  # m, h's backward Dijkstra over (x, y, heading) (the map distance: half that)
    heuristic_headings: int = 24
    margin: float = 0.15         # m: the NPC rectangles are inflated by this on every side
    goal_distance: float = 20.0  # m: approach rollouts start this close to the goal ...
    approach_cone: float = math.pi / 3  # ... behind it, heading within this of the goal's
    approach_speeds: tuple[float, ...] = (4.0, 2.0)  # m/s, each with each lookahead
    lookaheads: tuple[float, ...] = (3.0, 5.0, 8.0)  # m, one approach rollout each

    def check(self) -> None:
        """Raise a PlanningError naming the first setting out of its range."""
        super().check()
        require(is_whole(self.max_samples, 0), "max_samples", "a whole number >= 0", self.max_samples)
        require(is_whole(self.n_steering, 1), "n_steering", "a whole number >= 1", self.n_steering)
        require(isinstance(self.accelerations, (tuple, list)) and len(self.accelerations) > 0
                and all(is_number(a) and math.isfinite(a) for a in self.accelerations), "accelerations",
                "a non-empty tuple of finite numbers of m/s^2", self.accelerations)
        require(is_positive(self.horizon), "horizon", "a positive number of seconds", self.horizon)
        require(is_non_negative(self.wait), "wait", "a number of seconds >= 0 (0: never stand still)", self.wait)
        require(is_non_negative(self.truncate), "truncate", "a number of seconds >= 0 (0: never)", self.truncate)
        require(is_non_negative(self.epsilon), "epsilon", "a weight >= 0", self.epsilon)
        for name in ("cell", "speed_cell", "time_cell", "heuristic_cell"):
            require(is_positive(getattr(self, name)), name, "a positive number", getattr(self, name))
        require(is_positive(self.heading_cell), "heading_cell", "a positive number of radians", self.heading_cell)
        require(is_whole(self.heuristic_headings, 1), "heuristic_headings", "a whole number >= 1",
                self.heuristic_headings)
        require(is_non_negative(self.margin), "margin", "a number of metres >= 0", self.margin)
        require(is_positive(self.goal_distance), "goal_distance", "a positive number of metres", self.goal_distance)
        require(is_positive(self.approach_cone), "approach_cone", "a positive number of radians", self.approach_cone)
        require(isinstance(self.approach_speeds, (tuple, list)) and len(self.approach_speeds) > 0
                and all(is_positive(x) for x in self.approach_speeds), "approach_speeds",
                "a non-empty tuple of positive numbers of m/s", self.approach_speeds)
        require(isinstance(self.lookaheads, (tuple, list)) and len(self.lookaheads) > 0
                and all(is_positive(x) for x in self.lookaheads), "lookaheads",
                "a non-empty tuple of positive numbers of metres", self.lookaheads)


# ---------------------------------------------------------------------------- kernels
@numba.njit(cache=True)
def _control(state, prim, goal, tol, p, u):
    """The controls (a, omega) of primitive ``prim`` at ``state``, into ``u``: the steering
    turns towards its target at most at omega_max, the acceleration keeps v within its limits
    (so the controls need no clipping: step_into reproduces them exactly)."""
    dt = p[core.DT]
    v, g = state[3], state[4]
    mode, target, accel = int(prim[0]), prim[1], prim[2]
    if mode == HOLD:
        target = g
    elif mode == APPROACH:
        c, s = math.cos(goal[2]), math.sin(goal[2])
        dx, dy = state[0] - goal[0], state[1] - goal[1]
        along, lateral = c * dx + s * dy, -s * dx + c * dy
        look = prim[4]
        # pure pursuit of the point ``look`` m further along the goal's heading line
        alpha = core.wrap(math.atan2(-lateral, look) - core.wrap(state[2] - goal[2]))
        target = math.atan(p[core.WHEELBASE] * 2.0 * math.sin(alpha) / math.hypot(look, lateral))
        wanted = prim[2]  # an approach row holds its speed where the others hold their acceleration
        if tol[2] >= 0.0:  # the target's speed counts: slow down to it at the goal
            wanted = min(wanted, math.sqrt(goal[3] ** 2 + 2.0 * _BRAKE * max(-along, 0.0)))
        accel = (wanted - v) / dt
    admissible(state, accel, target, p, u)


@numba.njit(cache=True)
def _roll(start, first_step, prim, goal, tol, packed, p, p_npc, table, npc_speed, end, states,
          controls, record):
    """Drive primitive ``prim`` from ``start`` at ``first_step``: (steps driven, outcome), the
    last state in ``end``; with ``record`` the states and controls too. After each step the car
    is checked against the scene and the NPCs at their poses of that step, then the goal."""
    n = int(prim[3])
    last = table.shape[0] - 1
    n_npcs = table.shape[1]
    cur = start.copy()
    new, wanted = np.empty((1, 5)), np.empty((1, 2))
    a, w, u = np.empty(1), np.empty(1), np.empty(2)
    car = np.empty(core.RECT)
    near = np.empty((n_npcs, 3))
    reach = math.hypot(p[core.HALF_LENGTH], p[core.HALF_WIDTH]) + math.hypot(p_npc[core.HALF_LENGTH],
                                                                            p_npc[core.HALF_WIDTH])
    reach2 = reach * reach
    # the NPCs that can come within reach over the n steps at all: the robot's body centre and
    # an NPC's close in by at most (1.1 v_max + npc_speed) dt a step
    core.car_rect(cur, p, car)
    around = reach + (1.1 * max(p[core.V_MAX], -p[core.V_MIN]) + npc_speed) * p[core.DT] * n
    nearby = np.empty(n_npcs, dtype=np.int64)
    n_near = cars_near(table[min(first_step, last)], car[0], car[1], around, nearby)
    if record:
        states[0] = cur
    outcome, k = RAN, 0
    while k < n:
        if first_step + k + 1 > last:
            outcome = HORIZON
            break
        _control(cur, prim, goal, tol, p, u)
        a[0], w[0] = u[0], u[1]
        core.step_into(cur.reshape(1, 5), a, w, p, new, wanted)
        cur[:] = new[0]
        k += 1
        if record:
            states[k] = cur
            controls[k - 1, 0], controls[k - 1, 1] = u[0], u[1]
        core.car_rect(cur, p, car)
        # the NPCs whose bounding circle meets the car's (the first test of core.rects_overlap, so
        # the answer is hits_cars' on all of them), then hits_cars on those
        poses, m = table[first_step + k], 0
        for jj in range(n_near):
            j = nearby[jj]
            if (poses[j, 0] - car[0]) ** 2 + (poses[j, 1] - car[1]) ** 2 < reach2:
                near[m] = poses[j]
                m += 1
        if core.hits_static(car, packed, 0) or (m > 0 and core.hits_cars(car, near, m, p_npc)):
            outcome = HIT
            break
        if core.goal_reached(cur, goal, tol):
            outcome = GOAL
            break
        if int(prim[0]) == APPROACH:
            along = math.cos(goal[2]) * (cur[0] - goal[0]) + math.sin(goal[2]) * (cur[1] - goal[1])
            if along > tol[0]:
                outcome = MISSED  # past the goal without reaching it
                break
    end[:] = cur
    return k, outcome


@numba.njit(cache=True)
def _roll_batch(starts, first_steps, prims, goal, tol, packed, p, p_npc, table, npc_speed, ends,
                lengths, outcomes):
    """``_roll`` for each (start, first step, primitive) row, keeping only the ends."""
    dummy_s, dummy_c = np.empty((1, 5)), np.empty((1, 2))
    for i in range(prims.shape[0]):
        lengths[i], outcomes[i] = _roll(starts[i], first_steps[i], prims[i], goal, tol, packed, p,
                                        p_npc, table, npc_speed, ends[i], dummy_s, dummy_c, False)


@numba.njit(cache=True)
def _expand(state, step, accels, steering, horizon_steps, wait_steps, truncate, goal, tol, packed, p,
            p_npc, table, npc_speed, grid, field, field_cell, turns, turns_cell, prims, ends, lengths, outcomes, h,
            keys):
    """Expand ``state`` at ``step``: fill the first m rows (returned) of ``prims`` (the primitive
    rows), ``ends``, ``lengths``, ``outcomes``, ``h`` and ``keys``. The primitives: each
    acceleration whose first step differs from the others' (at a standstill braking is holding,
    at top speed accelerating is) with each steering target, and the wait when standing
    (``wait_steps`` > 0); with ``truncate`` > 0, each of those that hits something after more
    than ``truncate`` steps again, cut to the last multiple of ``truncate`` steps before the hit."""
    dt = p[core.DT]
    v = state[3]
    chosen = np.empty(accels.shape[0])
    firsts = np.empty(accels.shape[0])
    n_a = 0
    for a in accels:
        first = min(max(a, -p[core.A_MAX], (p[core.V_MIN] - v) / dt), p[core.A_MAX], (p[core.V_MAX] - v) / dt)
        fresh = True
        for b in range(n_a):
            if abs(first - firsts[b]) <= 1e-12:
                fresh = False
        if fresh:
            chosen[n_a], firsts[n_a] = a, first
            n_a += 1
    m = 0
    for i in range(n_a):
        for g in steering:
            prims[m, 0], prims[m, 1], prims[m, 2], prims[m, 3], prims[m, 4] = STEER, g, chosen[i], horizon_steps, 0.0
            m += 1
    if wait_steps > 0 and abs(v) < 1e-9:
        prims[m, 0], prims[m, 1], prims[m, 2], prims[m, 3], prims[m, 4] = HOLD, 0.0, 0.0, wait_steps, 0.0
        m += 1
    dummy_s, dummy_c = np.empty((1, 5)), np.empty((1, 2))
    base = m
    for i in range(base):
        lengths[i], outcomes[i] = _roll(state, step, prims[i], goal, tol, packed, p, p_npc, table,
                                        npc_speed, ends[i], dummy_s, dummy_c, False)
    if truncate > 0:
        for i in range(base):
            if outcomes[i] == HIT and int(prims[i, 0]) == STEER and lengths[i] > truncate:
                prims[m] = prims[i]
                prims[m, 3] = ((lengths[i] - 1) // truncate) * truncate
                lengths[m], outcomes[m] = _roll(state, step, prims[m], goal, tol, packed, p, p_npc,
                                                table, npc_speed, ends[m], dummy_s, dummy_c, False)
                m += 1
    _keys_and_h(ends[:m], step + lengths[:m], grid, field, field_cell, turns, turns_cell, p, h[:m], keys[:m])
    return m


@numba.njit(cache=True)
def _keys_and_h(states, steps, grid, field, field_cell, turns, turns_cell, p, h_out, keys_out):
    """Each state's grid key (one int64) and h (s; inf where the goal cannot be reached): the
    cost-to-go (``cost_to_go.state_metres`` of the fields ``field`` and ``turns``) over v_max.
    ``grid``: cell, heading_cell, speed_cell, steering step, time_cell (<= 0: no time), dt."""
    cell, heading_cell, speed_cell, g_step, time_cell, dt = grid[0], grid[1], grid[2], grid[3], grid[4], grid[5]
    n_heading = int(math.ceil(2.0 * math.pi / heading_cell))
    for i in range(states.shape[0]):
        s = states[i]
        h_out[i] = state_metres(s, field, field_cell, turns, turns_cell, p) / p[core.V_MAX]
        ix = min(max(int(math.floor(s[0] / cell)), 0), 4095)
        iy = min(max(int(math.floor(s[1] / cell)), 0), 4095)
        ih = int(math.floor((core.wrap(s[2]) + math.pi) / heading_cell)) % n_heading
        iv = min(max(int(round((s[3] - p[core.V_MIN]) / speed_cell)), 0), 31)
        ig = min(max(int(round((s[4] + p[core.GAMMA_MAX]) / g_step)), 0), 31) if g_step > 0 else 0
        it = min(int(steps[i] * dt / time_cell), (1 << 20) - 1) if time_cell > 0 else 0
        keys_out[i] = ((((ix * 4096 + iy) * 128 + ih) * 32 + iv) * 32 + ig) * (1 << 20) + it


# ---------------------------------------------------------------------------- the search
class LocalPlan(NamedTuple):
    """A plan from ``solve_local``: ``states`` (n + 1, 5) from the start state, ``controls``
    (n, 2) (a, omega) held over each 0.1 s step between them, from step ``first_step``."""

    states: np.ndarray
    controls: np.ndarray
    first_step: int


class _Lattice:
    """One query: the lattice search from ``start`` at ``first_step`` to ``goal``."""

    def __init__(self, problem: Problem, settings: CMPSettings, start: np.ndarray, first_step: int,
                 goal: np.ndarray, tolerance: tuple[float, ...]) -> None:
        self._started = time.perf_counter()
        settings.check()
        self.problem, self.s = problem, settings
        self.start, self.first_step, self.goal = start, int(first_step), goal
        self.tol = GoalTolerance.of(tolerance).array()
        p = problem.params
        self.p = p
        self.p_npc = p.copy()
        self.p_npc[core.HALF_LENGTH] += settings.margin
        self.p_npc[core.HALF_WIDTH] += settings.margin
        self.dt = problem.dt
        self.moving = len(problem.npcs) > 0
        self.npc_speed = problem.npc_speed  # for the rollouts' broad phase
        g_max = problem.limits.gamma_max
        steering = np.linspace(-g_max, g_max, settings.n_steering) if settings.n_steering > 1 else np.zeros(1)
        g_step = 2 * g_max / (settings.n_steering - 1) if settings.n_steering > 1 else 0.0
        self.grid = np.array([settings.cell, settings.heading_cell, settings.speed_cell, g_step,
                              settings.time_cell if self.moving else 0.0, self.dt])
        n = max(int(round(settings.horizon / self.dt)), 1)
        self.steering, self.horizon_steps = steering, n
        self.wait_steps = max(int(round(settings.wait / self.dt)), 1) if settings.wait > 0 and self.moving else 0
        self.truncate_steps = (max(int(round(settings.truncate / self.dt)), 1)
                               if settings.truncate > 0 and self.moving else 0)
        self.accels = np.array(settings.accelerations, dtype=np.float64)
        rows = 2 * (len(self.accels) * len(steering) + 1)
        self.buffers = (np.empty((rows, 5)), np.empty((rows, 5)), np.empty(rows, dtype=np.int64),
                        np.empty(rows, dtype=np.int64), np.empty(rows), np.empty(rows, dtype=np.int64))
        self.cost_to_go = CostToGo(problem, goal, settings.heuristic_cell, settings.heuristic_headings)
        self.field, self.field_cell = self.cost_to_go.field, self.cost_to_go.field_cell
        self.turns = self.cost_to_go.turns
        # nodes: state, step, parent, the primitive that led here, g, alive, key
        cap = 4096
        self.states = np.zeros((cap, 5))
        self.steps = np.zeros(cap, dtype=np.int64)
        self.parents = np.full(cap, -1, dtype=np.int64)
        self.prims = np.zeros((cap, 5))
        self.cost = np.zeros(cap)
        self.alive = np.zeros(cap, dtype=bool)
        self.keys = np.zeros(cap, dtype=np.int64)
        self.size = 0
        self.samples = self.rollouts = self.expansions = 0
        self.rejected: list[str] = []

    # ------------------------------------------------------------ nodes
    def _add(self, state, step, parent, prim, g, key) -> int:
        if self.size == len(self.states):
            for name in ("states", "steps", "parents", "prims", "cost", "alive", "keys"):
                arr = getattr(self, name)
                setattr(self, name, np.concatenate([arr, np.zeros_like(arr)]))
        i = self.size
        self.states[i], self.steps[i], self.parents[i], self.prims[i] = state, step, parent, prim
        self.cost[i], self.alive[i], self.keys[i] = g, True, key
        self.size += 1
        return i

    def _roll(self, starts, steps, prims):
        m = len(prims)
        ends, lengths, outcomes = np.empty((m, 5)), np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64)
        pr = self.problem
        _roll_batch(np.ascontiguousarray(starts), np.ascontiguousarray(steps, dtype=np.int64),
                    np.ascontiguousarray(prims), self.goal, self.tol, pr.packed, self.p,
                    self.p_npc, pr.npc_centers, self.npc_speed, ends, lengths, outcomes)
        self.rollouts += m
        return ends, lengths, outcomes

    def _h_and_keys(self, states: np.ndarray, steps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        h, keys = np.empty(len(states)), np.empty(len(states), dtype=np.int64)
        _keys_and_h(np.ascontiguousarray(states), np.asarray(steps, dtype=np.int64), self.grid, self.field,
                    self.field_cell, self.turns, self.s.heuristic_cell, self.p, h, keys)
        return h, keys

    def _approaches(self, nodes: list[int]) -> list[tuple[int, np.ndarray]]:
        """Approach rows for the nodes behind the goal, near it and facing it."""
        s, goal = self.s, self.goal
        c, sn = math.cos(goal[2]), math.sin(goal[2])
        out = []
        for i in nodes:
            x, y, th = self.states[i, :3]
            dx, dy = x - goal[0], y - goal[1]
            dist = math.hypot(dx, dy)
            along = c * dx + sn * dy
            if (dist > s.goal_distance or along > 0
                    or abs(core.wrap(th - goal[2])) > s.approach_cone):
                continue
            for speed in s.approach_speeds:
                steps = int(math.ceil((dist + 10.0) / (min(speed, self.problem.limits.v_max) * self.dt))) + 20
                for look in s.lookaheads:
                    out.append((i, np.array([APPROACH, 0.0, speed, steps, look])))
        return out

    # ------------------------------------------------------------ the plan
    def _path(self, node: int, prim: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """States and controls from the start to ``node`` (then along ``prim`` to the goal),
        driven again from the start: the same kernel, so the same numbers."""
        chain = []
        while node > 0:
            chain.append(node)
            node = int(self.parents[node])
        chain.reverse()
        states, controls = [self.states[:1].copy()], []
        pr = self.problem
        cur, step = self.states[0].copy(), self.first_step
        legs = [(int(self.parents[i]), self.prims[i], i) for i in chain] + ([(None, prim, None)] if prim is not None
                                                                           else [])
        for _, row, child in legs:
            n = int(row[3])
            seg_s, seg_c, end = np.empty((n + 1, 5)), np.empty((n, 2)), np.empty(5)
            k, outcome = _roll(cur, step, row, self.goal, self.tol, pr.packed, self.p,
                               self.p_npc, pr.npc_centers, self.npc_speed, end, seg_s, seg_c, True)
            if child is not None and not (outcome == RAN and np.array_equal(end, self.states[child])):
                raise AssertionError("a primitive driven again did not end where the search saw it end")
            states.append(seg_s[1:k + 1])
            controls.append(seg_c[:k])
            cur, step = end, step + k
        return np.concatenate(states), np.concatenate(controls) if controls else np.zeros((0, 2))

    def _trajectory(self, states: np.ndarray, controls: np.ndarray) -> np.ndarray:
        t = (self.first_step + np.arange(len(states))) * self.dt
        return np.column_stack([t, states, np.concatenate([controls, np.zeros((1, 2))])])

    def _verify(self, traj: np.ndarray):
        """The independent verifier, as the other planners call it, on this query's start and
        goal (a shallow copy of the problem carries them; the tables are shared)."""
        view = copy.copy(self.problem)
        view.start, view.goal = self.start, self.goal
        return verify_trajectory(traj, view, tuple(self.tol[:2]))

    def _accept(self, node: int, prim: np.ndarray) -> np.ndarray | None:
        """The verified trajectory start -> node -> goal along ``prim``, or None (the edge the
        verifier faults, and what hangs below it, leaves the search)."""
        states, controls = self._path(node, prim)
        traj = self._trajectory(states, controls)
        result = self._verify(traj)
        if result.ok:
            return traj
        self.rejected.append(result.problems[0])
        row = result.first_bad_row or 0
        chain = []
        while node > 0:
            chain.append(node)
            node = int(self.parents[node])
        chain.reverse()
        ends = np.cumsum([int(round(self.steps[i] - self.steps[self.parents[i]])) for i in chain]).tolist()
        edge = next((j for j, end in enumerate(ends) if max(row, 1) <= end), None)
        if edge is not None:
            self._prune(chain[edge])
        return None

    def _prune(self, node: int) -> None:
        dead = np.zeros(self.size, dtype=bool)
        dead[node] = True
        for i in range(node + 1, self.size):  # children always come after their parents
            if dead[self.parents[i]]:
                dead[i] = True
        self.alive[:self.size] &= ~dead
        for i in np.flatnonzero(dead):
            key = int(self.keys[i])
            if self.best.get(key) == self.cost[i]:
                del self.best[key]

    def out_of_time(self) -> bool:
        limit = self.s.time_limit
        return limit is not None and time.perf_counter() - self._started >= limit

    def run(self) -> tuple[np.ndarray | None, str]:
        """(trajectory or None, what happened)."""
        s, dt = self.s, self.dt
        self.best: dict[int, float] = {}
        h0, k0 = self._h_and_keys(self.start[None], np.array([self.first_step]))
        self._add(self.start, self.first_step, -1, np.zeros(5), 0.0, int(k0[0]))
        if s.time_limit == 0:
            return None, "time budget spent"
        if not math.isfinite(h0[0]):
            return None, "the goal cannot be reached: no free passage on the static map leads there"
        self.best[int(k0[0])] = 0.0
        found = self._try_goal([0])
        if found is not None:
            return found, "reached the goal"
        open_list = [(s.epsilon * h0[0], 0, 0)]
        bar = tqdm(desc="A*-CMP", unit="expansion", disable=not s.progress, leave=False)
        try:
            while open_list and self.expansions < s.max_samples:
                if self.out_of_time():
                    return None, self._why("time budget spent")
                _, _, node = heapq.heappop(open_list)
                if not self.alive[node] or self.cost[node] > self.best.get(int(self.keys[node]), math.inf):
                    continue
                self.expansions += 1
                bar.update(1)
                state, step = self.states[node].copy(), int(self.steps[node])
                m = _expand(state, step, self.accels, self.steering, self.horizon_steps, self.wait_steps,
                            self.truncate_steps, self.goal, self.tol, self.problem.packed, self.p,
                            self.p_npc, self.problem.npc_centers, self.npc_speed, self.grid, self.field,
                            self.field_cell, self.turns, s.heuristic_cell, *self.buffers)
                prims, ends, lengths, outcomes, h_all, keys_all = (b[:m] for b in self.buffers)
                self.samples += m
                self.rollouts += m
                for j in np.flatnonzero(outcomes == GOAL):
                    found = self._accept(node, prims[j])
                    if found is not None:
                        return found, "reached the goal"
                ok = np.flatnonzero(outcomes == RAN)
                h, keys = h_all[ok], keys_all[ok]
                new = []
                g0 = self.cost[node]
                for j, hj, key in zip(ok.tolist(), h.tolist(), keys.tolist()):
                    if not math.isfinite(hj):
                        continue
                    n = int(lengths[j])
                    g = g0 + n * dt
                    if g < self.best.get(key, math.inf):
                        self.best[key] = g
                        child = self._add(ends[j], step + n, node, prims[j], g, key)
                        new.append(child)
                        heapq.heappush(open_list, (g + s.epsilon * hj, child, child))
                found = self._try_goal(new)
                if found is not None:
                    return found, "reached the goal"
        finally:
            bar.close()
        if not open_list:
            return None, self._why("the search ran out of states to expand")
        return None, self._why("no plan within the sample limit")

    def _try_goal(self, nodes: list[int]) -> np.ndarray | None:
        rows = self._approaches(nodes)
        if not rows:
            return None
        owners = [i for i, _ in rows]
        prims = np.array([r for _, r in rows])
        _, _, outcomes = self._roll(self.states[owners], self.steps[owners], prims)
        for j in np.flatnonzero(outcomes == GOAL):
            if self.alive[owners[j]]:
                found = self._accept(owners[j], prims[j])
                if found is not None:
                    return found
        return None

    def _why(self, why: str) -> str:
        if self.rejected:
            why += f"; {len(self.rejected)} paths failed verification, the first: {self.rejected[0]}"
        return why

    def edges(self) -> list[np.ndarray]:
        """Each node's primitive as a chord from its parent, for figures."""
        n = self.size
        chords = np.stack([self.states[self.parents[1:n], :2], self.states[1:n, :2]], axis=1).astype(np.float32)
        return list(chords)


class AStarCMP:
    """A*-CMP on ``problem``: ``AStarCMP(problem, settings=CMPSettings(...)).plan()``.

    It drives its own primitives: ``policy`` is accepted and ignored (the sweeps hand every
    planner the checkpoint), a ``steer`` is refused.
    """

    name = "A*-CMP"
    settings_type = CMPSettings

    def __init__(self, problem: Problem, policy=None, settings: CMPSettings | None = None, *, steer=None) -> None:
        settings = CMPSettings() if settings is None else settings
        if not isinstance(settings, CMPSettings):
            raise PlanningError(f"{self.name} takes CMPSettings, got {type(settings).__name__}")
        if steer is not None:
            raise PlanningError(f"{self.name} drives its own motion primitives; it takes no steer")
        settings.check()
        self.problem, self.settings = problem, settings

    def plan(self) -> PlanResult:
        pr, s = self.problem, self.settings
        lattice = _Lattice(pr, s, pr.start, 0, pr.goal, s.tolerance)
        traj, why = lattice.run()
        common = dict(planner=self.name, samples=lattice.samples, rollouts=lattice.rollouts,
                      runtime=time.perf_counter() - lattice._started, tree=lattice.edges())
        if traj is not None:
            n = len(lattice.rejected)
            rejected = f"; {n} earlier path{'s' if n > 1 else ''} failed verification" if n else ""
            return PlanResult(success=True, trajectory=traj, time_to_reach=float(traj[-1, 0]),
                              message=f"{why} ({lattice.expansions} expansions{rejected})", verification=[], **common)
        return PlanResult(success=False, trajectory=np.zeros((0, 8)), time_to_reach=None, message=why, **common)



def solve_local(problem: Problem, start_state, first_step: int, target, tolerance=TRAIN_TOLERANCE.pair,
                time_limit: float | None = 10.0, **settings) -> LocalPlan | None:
    """Plan from ``start_state`` (x, y, theta[, v, gamma]) at step ``first_step`` of
    ``problem``'s NPC clock to ``target`` (x, y, theta[, v, gamma]) within ``tolerance``
    (metres, radians[, m/s: the target's speed counts too]), among ``problem``'s boxes and
    moving cars. Returns a LocalPlan, whose controls driven through ``core.step_into`` from
    ``start_state`` give exactly its states, or None when no plan was found in ``time_limit``
    seconds. The plan is checked by ``planners.verify`` like every A*-CMP plan. ``settings``:
    CMPSettings fields (not ``tolerance`` or ``time_limit``, given here)."""
    from planners.problem import _state

    start = _state(start_state, "start")
    goal = _state(target, "target")
    if not is_whole(first_step, 0) or first_step >= problem.horizon_steps:
        raise PlanningError(f"first_step must be a whole number in [0, {problem.horizon_steps}), got {first_step!r}")
    tol = tuple(tolerance) if isinstance(tolerance, (tuple, list)) else ()
    require(len(tol) in (2, 3) and all(is_positive(t) for t in tol[:2]) and (len(tol) == 2 or is_non_negative(tol[2])),
            "tolerance", "(metres, radians) both positive, optionally with a speed in m/s >= 0", tolerance)
    valid = [f.name for f in fields(CMPSettings) if f.name not in ("tolerance", "time_limit")]
    unknown = sorted(set(settings) - set(valid))
    if unknown:
        raise PlanningError(f"unknown setting{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))} for "
                            f"solve_local; its settings are {', '.join(valid)} (and its own tolerance, time_limit)")
    s = CMPSettings(**settings, tolerance=(tol[0], tol[1]), time_limit=time_limit)
    for state, what in ((start, "start"), (goal, "target")):
        lim = problem.limits
        if not (lim.v_min - 1e-9 <= state[3] <= lim.v_max + 1e-9 and abs(state[4]) <= lim.gamma_max + 1e-9):
            raise PlanningError(f"the {what}'s speed and steering must lie within v in [{lim.v_min:g}, "
                                f"{lim.v_max:g}], |gamma| <= {lim.gamma_max:.4f}, got {state[3:].tolist()}")
        where = problem.pose_problem(state, problem.npc_centers[first_step] if what == "start" and
                                     len(problem.npcs) else None)
        if where:
            where = where.replace("at t = 0", f"at step {first_step}")
            raise PlanningError(f"the {what} {np.round(state[:3], 3).tolist()} puts the car {where}")
    lattice = _Lattice(problem, s, start, int(first_step), goal, tol)
    traj, _ = lattice.run()
    if traj is None:
        return None
    return LocalPlan(traj[:, 1:6].copy(), traj[:-1, 6:8].copy(), int(first_step))
