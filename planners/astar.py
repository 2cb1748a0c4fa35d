"""POLAMP-A* (paper, Alg. 2): A* over online motion primitives reached by RL-Steer.

Expanding a state applies each of ``n_steering`` steering angles, spread over
[-gamma_max, gamma_max], at speed ``speed`` for ``horizon`` seconds to get the desired end
poses, and steers to all of them as one batch (a car that may reverse, with a policy trained so,
also gets the same arcs driven backwards); arrivals are successors with cost g = time driven.
States are compared on a grid of ``cell`` metres and ``heading_cell`` radians; a successor
enters OPEN when it improves its cell's g. f = g + eps * h, h = cost-to-go / speed.
The search ends as soon as a goal attempt (from any successor within D) succeeds.

The paper leaves h open. The default, ``heuristic="map"``, is the turning-aware cost-to-go over
the static map that A*-CMP uses (``planners.cost_to_go``): it knows from which side the goal must
be entered, so the search arrives facing the goal, where RL-Steer's goal attempts succeed; a
successor from which the map says the goal cannot be reached is dropped. Its turning-aware part
drives forwards only, so for a car that may reverse h is the larger of the map distance and the
Reeds-Shepp length to the goal's pose (both lower bounds on the way there, as in Hybrid A*,
Dolgov et al. 2010). ``"euclidean"`` is
the straight-line distance: on Map1 with the moving-car policy and the goal cone (pi/4, pi/2)
it solves 13 of 20 tasks, the map h 18, and the map h without the cone (the defaults) 19
(benchmarks/tune_map1.py).
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np

from planners.cost_to_go import CostToGo
from planners.policy import PolicyLike
from planners.problem import Problem
from planners.search import Search, SearchSettings, Steer, is_non_negative, is_positive, is_whole, require
from scenarios.kinematics import arc_ends

HEURISTICS = ("map", "euclidean")


@dataclass
class AStarSettings(SearchSettings):
    max_samples: int = 1500      # N_max: expansions
    n_steering: int = 7
    speed: float = 2.0           # v of the primitives, m/s
    horizon: float = 3.0         # H, s
    epsilon: float = 2.0         # weight on h
    cell: float = 1.0            # m
    heading_cell: float = math.pi / 12
    heuristic: str = "map"       # h: "map" (cost-to-go around the static map) or "euclidean"

    def check(self) -> None:
        super().check()
        require(is_whole(self.max_samples, 0), "max_samples", "a whole number >= 0", self.max_samples)
        require(is_whole(self.n_steering, 1), "n_steering", "a whole number >= 1", self.n_steering)
        require(is_positive(self.speed), "speed", "a positive number of m/s", self.speed)
        require(is_positive(self.horizon), "horizon", "a positive number of seconds", self.horizon)
        require(is_non_negative(self.epsilon), "epsilon", "a weight >= 0", self.epsilon)
        require(is_positive(self.cell), "cell", "a positive number of metres", self.cell)
        require(is_positive(self.heading_cell), "heading_cell", "a positive number of radians", self.heading_cell)
        require(self.heuristic in HEURISTICS, "heuristic", " or ".join(map(repr, HEURISTICS)), self.heuristic)


class POLAMPAStar(Search):
    name = "POLAMP-A*"
    settings_type = AStarSettings
    settings: AStarSettings

    def __init__(self, problem: Problem, policy: PolicyLike = None, settings: AStarSettings | None = None, *,
                 steer: Steer | None = None, stop_policy: PolicyLike = None, stop_steer: Steer | None = None) -> None:
        super().__init__(problem, policy, settings, steer=steer, stop_policy=stop_policy, stop_steer=stop_steer)
        g_max = problem.limits.gamma_max
        self.steering = np.linspace(-g_max, g_max, self.settings.n_steering)
        # the turning-aware part drives forwards only: a car that may reverse gets the larger of the
        # map distance and the Reeds-Shepp length to the goal's pose (``_h``)
        self.cost_to_go = (CostToGo(self.problem, self.problem.goal, turning=not self.reverse)
                           if self.settings.heuristic == "map" else None)

    def primitives(self, node: int) -> np.ndarray:
        """End poses (k, 5) of the primitives from ``node`` that leave the car free."""
        s, origin = self.settings, self.tree.states[node]
        speeds = [s.speed] + ([-min(s.speed, -self.problem.limits.v_min)] if self.reverse else [])
        ends = arc_ends(origin, speeds, self.steering, s.horizon, self.problem.car.wheelbase)
        return ends[[self.problem.pose_is_free(e) for e in ends]]

    def _key(self, state: np.ndarray, step: int) -> tuple[int, ...]:
        s = self.settings
        key = (int(math.floor(state[0] / s.cell)), int(math.floor(state[1] / s.cell)),
               int(math.floor((state[2] + math.pi) / s.heading_cell)))
        # with a stop steer, a stop (where the gear may change) and a moving arrival are two states
        key += (bool(state[3] == 0.0),) if self.stop_steer is not None else ()
        # with waiting, the same place later is another state: key it by time in wait-long bins
        bin_s = self.wait if self.wait > 0 else min(self.wait_choices, default=0.0)
        return key + (int(step * self.problem.dt // bin_s),) if bin_s > 0 else key

    def _h(self, states: np.ndarray) -> np.ndarray:
        """Seconds to the goal at the primitives' speed, per state (rows); inf: the map says it
        cannot be reached. One call per expansion, for all its arrivals."""
        states = np.atleast_2d(states)
        if self.cost_to_go is None:
            metres = np.hypot(states[:, 0] - self.problem.goal[0], states[:, 1] - self.problem.goal[1])
        else:
            metres = self.cost_to_go.metres(states)
            if self.reverse:  # two lower bounds on the way: round the boxes, and with the car's turns
                metres = np.maximum(metres, self.problem.reeds_shepp_lengths(states, self.problem.goal))
        return metres / self.settings.speed

    def _run(self) -> None:
        s, tree = self.settings, self.tree
        best = {self._key(tree.states[0], 0): 0.0}
        open_list = [(s.epsilon * float(self._h(tree.states[0])[0]), 0, 0)]
        expansions = 0
        while open_list and expansions < s.max_samples:
            if self.out_of_time():
                return
            f, _, node = heapq.heappop(open_list)
            if not tree.alive[node] or tree.cost[node] > best.get(self._key(tree.states[node], tree.steps[node]),
                                                                  math.inf):
                continue  # pruned, or a better path to its cell was found since it was queued
            expansions += 1
            ends = self.primitives(node)
            self.count_samples(len(ends))
            if not len(ends) and self.wait <= 0 and not self.wait_choices:
                continue
            segments = self.steer_to_states([node] * len(ends), ends)
            if self.wait > 0:
                segments += self.steer.hold(tree.states[node][None], [tree.steps[node]], self.wait)
            for seconds in self.wait_choices:  # a stop-and-wait successor of each duration
                segments += self.steer.hold(tree.states[node][None], [tree.steps[node]], seconds)
            new = []
            arrived = [segment for segment in segments if segment.reached]
            hs = self._h(np.array([segment.end for segment in arrived])) if arrived else []
            for segment, h in zip(arrived, hs):
                g = tree.cost[node] + len(segment.controls) * self.problem.dt
                key = self._key(segment.end, segment.last_step)
                if g < best.get(key, math.inf) and math.isfinite(h):
                    best[key] = g
                    child = tree.add(node, segment, cost=g)
                    new.append(child)
                    heapq.heappush(open_list, (g + s.epsilon * float(h), child, child))
            if new and self.try_goal(new):
                return
        self.exhausted = not open_list

