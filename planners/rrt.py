"""POLAMP-RRT (paper, Alg. 1): a time-stamped RRT whose edges are RL-Steer rollouts.

Each iteration draws a free random pose, takes the ``n_neighbors`` nearest tree states
(distance plus the turn needed to face the sample), extends each towards it by at most
``extend_radius`` and steers all of them as one batch; the arrivals join the tree (the paper
tries the neighbours in turn until one arrives; ``keep_all=False`` keeps only the nearest),
and the goal is attempted from those within D of it.

The steer drives forwards and learned to reach states ahead of it, so an extension's target is
the end of the circle that leaves the node tangentially towards the sample (heading = node
heading + twice the bearing), the bearing clipped to ``max_bearing`` and the circle no tighter
than ``turn_margin`` times the least turning radius; a circle through a box is not steered.
A car that may reverse (a policy trained with reverse gear) leaves the node backwards when the
sample lies behind it: the circle then leaves tangentially to the rear, the bearing taken from
the rear, and the nearest metric counts the smaller of the turns to face the sample or to back
towards it. With ``metric="reeds_shepp"`` the nearest states are instead those with the shortest
Reeds-Shepp path (the car's least turning radius, reversing allowed) to the sample's pose, its
heading included: a state facing away from a goal-cone sample is then far from it, where the
turn-to-face metric counts backing towards it as near (see ``RRTSettings.metric``).
Measured on open ground, the static-stage policy reaches such 10 m targets in 99-100 % of
tries, against 16-82 % for a heading drawn near the bearing. With probability ``goal_bias``
(0 by default, as in the paper) the sample lies in the goal's approach cone (behind the goal,
facing it; with reverse, as often ahead of it, facing away), which grows states from which the
goal attempt can succeed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planners.search import Search, SearchSettings, is_non_negative, is_positive, is_whole, require
from polamp_env.reeds_shepp import turning_radius
from scenarios.kinematics import wrap_angle

METRICS = ("turn", "reeds_shepp")  # RRTSettings.metric


@dataclass
class RRTSettings(SearchSettings):
    max_samples: int = 1500       # N_max
    n_neighbors: int = 5          # N_nbs
    extend_radius: float = 10.0   # R_ext, m
    # the paper's Alg. 1: uniform samples (and, as every search's default, the goal attempted from
    # every tree state within D). Re-tuned on Map1 for the moving-car policy (benchmarks/tune_map1.py,
    # 20 tasks x 5 seeds): 86 % against 80 % with the goal cone (pi/4, pi/2) and a goal bias of 0.1
    goal_bias: float = 0.0        # share of samples drawn in the goal's approach cone
    max_bearing: float = math.pi / 3   # an extension turns at most this far towards the sample
    # the nearest-neighbour metric: "turn", the distance plus heading_weight x the turn to face the
    # sample (or, with reverse, to back towards it); "reeds_shepp", the Reeds-Shepp path length from
    # the state to the sample's pose (its heading too) at the car's least turning radius
    metric: str = "turn"
    heading_weight: float = 4.33  # m per rad of turning in the "turn" metric (the least turning radius)
    # the circle to a target must be this many times the least turning radius: steering
    # takes 2 s from straight to full lock, so the car cannot turn its tightest from rest
    turn_margin: float = 1.5
    # keep every neighbour's arrival (they were steered in one batch anyway), not only the nearest
    keep_all: bool = True
    # > 0 s, among moving cars (not in the paper): where no extension of a sample arrives, each one's
    # collision-free prefix, braked to rest, joins the tree if standing there this long is safe
    # (``Search.salvage``)
    partial: float = 0.0
    # > 0 (not in the paper): where no neighbour's tangent circle to a sample is clear of the boxes,
    # try this many random circles from the nearest node instead (``reachable_target``) and extend
    # along the clear one that ends nearest the sample; 0: such a sample is dropped (Alg. 1)
    reach_tries: int = 0

    def check(self) -> None:
        super().check()
        require(is_whole(self.max_samples, 0), "max_samples", "a whole number >= 0", self.max_samples)
        require(is_whole(self.n_neighbors, 1), "n_neighbors", "a whole number >= 1", self.n_neighbors)
        require(is_positive(self.extend_radius), "extend_radius", "a positive number of metres", self.extend_radius)
        require(is_non_negative(self.goal_bias) and self.goal_bias <= 1, "goal_bias", "a share in [0, 1]",
                self.goal_bias)
        require(is_positive(self.max_bearing) and self.max_bearing <= math.pi, "max_bearing",
                "an angle in (0, pi] radians", self.max_bearing)
        require(self.metric in METRICS, "metric", " or ".join(map(repr, METRICS)), self.metric)
        require(is_non_negative(self.heading_weight), "heading_weight", "a number of metres per radian >= 0",
                self.heading_weight)
        require(is_positive(self.turn_margin), "turn_margin", "a positive factor", self.turn_margin)
        require(is_whole(self.reach_tries, 0), "reach_tries", "a whole number >= 0", self.reach_tries)
        require(is_non_negative(self.partial), "partial", "a number of seconds >= 0 (0: failed extensions are dropped)",
                self.partial)


class POLAMPRRT(Search):
    name = "POLAMP-RRT"
    settings_type = RRTSettings
    settings: RRTSettings

    def random_pose(self) -> np.ndarray:
        """A pose where the car fits: uniform over the map, or (with probability goal_bias)
        5-25 m behind the goal within 30 deg of its axis, with the goal's heading; for a car that
        may reverse, as often ahead of the goal, whence it can back into it."""
        w, h = self.problem.size
        goal = self.problem.goal
        for _ in range(1000):
            if self.rng.uniform() < self.settings.goal_bias:
                back, side = self.rng.uniform(5, 25), self.rng.uniform(-math.pi / 6, math.pi / 6)
                ahead = self.reverse and self.rng.uniform() < 0.5
                direction = goal[2] + (0.0 if ahead else math.pi) + side
                pose = np.array([goal[0] + back * math.cos(direction), goal[1] + back * math.sin(direction),
                                 goal[2], 0, 0])
            else:
                pose = np.array([self.rng.uniform(0, w), self.rng.uniform(0, h), self.rng.uniform(-math.pi, math.pi),
                                 0, 0])
            if self.problem.pose_is_free(pose):
                return pose
        raise RuntimeError("1000 random poses in a row put the car in an obstacle; is the map full?")

    def nearest(self, target: np.ndarray) -> np.ndarray:
        """Up to N_nbs alive nodes closest to ``target`` by the settings' ``metric``."""
        tree, s = self.tree, self.settings
        alive = np.flatnonzero(tree.alive[:tree.size])
        if s.metric == "reeds_shepp":
            lengths = self.problem.reeds_shepp_lengths(tree.states[alive], target)
            return alive[np.argsort(lengths, kind="stable")[:s.n_neighbors]]
        delta = target[:2] - tree.states[alive, :2]
        distance = np.hypot(delta[:, 0], delta[:, 1])
        turn = np.abs(wrap_angle(np.arctan2(delta[:, 1], delta[:, 0]) - tree.states[alive, 2]))
        if self.reverse:
            turn = np.minimum(turn, math.pi - turn)  # or back towards it
        return alive[np.argsort(distance + s.heading_weight * turn, kind="stable")[:s.n_neighbors]]

    def _least_radius(self) -> float:
        car = self.problem.car
        return turning_radius(car.wheelbase, self.problem.limits.gamma_max) * self.settings.turn_margin

    def motion(self, origin: np.ndarray, point: np.ndarray) -> tuple[float, float]:
        """The direction (rad) in which the car leaves ``origin`` towards ``point``: its heading,
        or the opposite one when it may reverse and ``point`` lies behind it; and the bearing of
        ``point`` from that direction."""
        angle = math.atan2(point[1] - origin[1], point[0] - origin[0])
        bearing = wrap_angle(angle - origin[2])
        if self.reverse and abs(bearing) > math.pi / 2:
            return origin[2] + math.pi, wrap_angle(angle - origin[2] - math.pi)
        return origin[2], bearing

    def extend(self, node: int, target: np.ndarray) -> np.ndarray:
        """R_ext (or less, to stop at the sample) along the circle that leaves ``node``
        tangentially towards ``target`` (backwards, for a car that may reverse, when it lies
        behind), its turn limited to ``max_bearing`` and its radius to the car's; the target's
        heading is the circle's at that point."""
        origin, s = self.tree.states[node], self.settings
        direction, bearing = self.motion(origin, target)
        clipped = min(max(bearing, -s.max_bearing), s.max_bearing)
        distance = float(np.hypot(*(target[:2] - origin[:2])))
        step = min(distance if clipped == bearing else s.extend_radius, s.extend_radius)
        step = max(step, 2 * self._least_radius() * abs(math.sin(clipped)), 1.0)
        way = direction + clipped
        return np.array([origin[0] + step * math.cos(way), origin[1] + step * math.sin(way),
                         wrap_angle(origin[2] + 2 * clipped), 0.0, 0.0])

    def reachable(self, node: int, target: np.ndarray) -> bool:
        """The tangent circle from ``node`` to ``target`` is wide enough and clear of static boxes."""
        origin = self.tree.states[node]
        direction, bearing = self.motion(origin, target)
        chord = float(np.hypot(*(target[:2] - origin[:2])))
        if chord < 2 * self._least_radius() * abs(math.sin(bearing)) - 1e-9:
            return False
        n = max(int(chord), 1)
        for k in range(1, n + 1):  # poses on the circle, about 1 m apart, the last one the target
            f = k / n
            along = chord * math.sin(bearing * f) / math.sin(bearing) if abs(bearing) > 1e-9 else chord * f
            heading = direction + bearing * f
            point = origin[:2] + along * np.array([math.cos(heading), math.sin(heading)])
            if not self.problem.pose_is_free(np.array([point[0], point[1], origin[2] + 2 * bearing * f, 0, 0])):
                return False
        return True

    def reachable_target(self, node: int, sample: np.ndarray) -> np.ndarray | None:
        """Where the car at ``node`` can go towards ``sample``: of ``reach_tries`` random circles
        leaving it (bearing within ``max_bearing``, 2 m to R_ext), the end of the clear one
        nearest ``sample``; None when none is clear."""
        origin, s = self.tree.states[node], self.settings
        best, best_distance = None, math.inf
        for _ in range(s.reach_tries):
            bearing = self.rng.uniform(-s.max_bearing, s.max_bearing)
            chord = self.rng.uniform(2.0, s.extend_radius)
            backwards = self.reverse and self.rng.uniform() < 0.5
            way = origin[2] + (math.pi if backwards else 0.0) + bearing
            point = np.array([origin[0] + chord * math.cos(way), origin[1] + chord * math.sin(way),
                              wrap_angle(origin[2] + 2 * bearing), 0.0, 0.0])
            distance = float(np.hypot(*(point[:2] - sample[:2])))
            if distance < best_distance and self.reachable(node, point):
                best, best_distance = point, distance
        return best

    def _run(self) -> None:
        for _ in range(self.settings.max_samples):
            if self.out_of_time():
                return
            target = self.random_pose()
            self.count_samples(1)
            nodes, goals = [], []
            for node in self.nearest(target):
                goal = self.extend(int(node), target)
                if self.reachable(int(node), goal):
                    nodes.append(int(node))
                    goals.append(goal)
            if not nodes and self.settings.reach_tries > 0:
                node = int(self.nearest(target)[0])
                reach = self.reachable_target(node, target)
                if reach is not None:
                    nodes, goals = [node], [reach]
            added = []
            if nodes:
                arrivals = self.extend_or_wait(nodes, np.array(goals))
                for node, hold, segment in arrivals:
                    if segment.reached:
                        added.append(self.add_edge(node, hold, segment))
                        if not self.settings.keep_all:
                            break
                if not added and self.settings.partial > 0 and len(self.problem.npcs):
                    for node, hold, segment in self.salvage(arrivals, self.settings.partial):
                        added.append(self.add_edge(node, hold, segment))
            if added and self.try_goal(added):
                return

