"""What POLAMP-RRT and POLAMP-A* share: the time-stamped tree, the goal attempt within D,
the time budget, and the rule that a plan is returned only once the verifier passes it.

Every node carries the step at which the car reaches it, so RL-Steer from that node sees the
moving cars where they will be then. When the verifier rejects a path (the steer checks
collisions at the stamps; the verifier also between them), the first offending edge and
everything below it leave the tree, and the search goes on.
"""

from __future__ import annotations

import math
import numbers
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar, Protocol

import numpy as np
from tqdm.auto import tqdm

from planners.policy import PolicyLike, check_stop_pair, env_config_for, policy_net
from planners.problem import PlanningError, Problem, short
from planners.result import PlanResult, stitch
from planners.steer import RLSteer, Segment
from planners.verify import verify
from scenarios.kinematics import wrap_angle
from scenarios.tolerance import PLAN_TOLERANCE


class Steer(Protocol):
    """What a search needs of its steer (RLSteer has it): a batch of rollouts towards
    targets, a batch of stop-and-stand holds, and a count of the candidates steered."""

    rollouts: int

    def steer(self, starts: np.ndarray, first_steps: np.ndarray, targets: np.ndarray,
              tolerance: tuple[float, float] | None = None, max_steps: int | None = None) -> list[Segment]: ...

    def hold(self, starts: np.ndarray, first_steps: np.ndarray, seconds: float) -> list[Segment]: ...


class Tree:
    """Nodes are (state, step, parent, segment from the parent); node 0 is the start."""

    def __init__(self, start: np.ndarray, capacity: int = 1024) -> None:
        self.states = np.zeros((capacity, 5))
        self.steps = np.zeros(capacity, dtype=np.int64)
        self.parents = np.full(capacity, -1, dtype=np.int64)
        self.cost = np.zeros(capacity)
        self.alive = np.zeros(capacity, dtype=bool)
        self.segments: list[Segment | None] = [None]
        self.states[0], self.alive[0] = start, True
        self.size = 1

    def add(self, parent: int, segment: Segment, cost: float = 0.0) -> int:
        if self.size == len(self.states):
            for name in ("states", "steps", "parents", "cost", "alive"):
                arr = getattr(self, name)
                setattr(self, name, np.concatenate([arr, np.zeros_like(arr)]))
        i = self.size
        self.states[i], self.steps[i], self.parents[i] = segment.end, segment.last_step, parent
        self.cost[i], self.alive[i] = cost, True
        self.segments.append(segment)
        self.size += 1
        return i

    def path(self, node: int) -> list[Segment]:
        segments = []
        while node > 0:
            segments.append(self.segments[node])
            node = int(self.parents[node])
        return segments[::-1]

    def path_nodes(self, node: int) -> list[int]:
        nodes = []
        while node > 0:
            nodes.append(node)
            node = int(self.parents[node])
        return nodes[::-1]

    def prune(self, node: int) -> None:
        """Drop ``node`` and its descendants (they hang off an edge the verifier rejected)."""
        dead = {node}
        for i in range(node + 1, self.size):  # children always come after their parents
            if int(self.parents[i]) in dead:
                dead.add(i)
        self.alive[list(dead)] = False

    def edges(self) -> list[np.ndarray]:
        return [s.states[:, :2].astype(np.float32) for s in self.segments[1:] if s is not None]


# ------------------------------------------------------------ settings checks
def is_number(value) -> bool:
    """A real number that is not a bool (True would pass for 1 and hide a slip)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def is_positive(value) -> bool:
    return is_number(value) and math.isfinite(value) and value > 0


def is_non_negative(value) -> bool:
    return is_number(value) and math.isfinite(value) and value >= 0


def is_whole(value, least: int) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool) and value >= least


def is_positive_pair(value) -> bool:
    return isinstance(value, (tuple, list)) and len(value) == 2 and all(is_positive(v) for v in value)


def require(ok: bool, name: str, rule: str, value) -> None:
    """The PlanningError of every settings check: ``name must be <rule>, got <value>``. A bad
    value (0 neighbours, a negative radius or wait) would otherwise plan, find nothing and
    say only "no plan"."""
    if not ok:
        raise PlanningError(f"{name} must be {rule}, got {short(value)}")


@dataclass
class PlannerSettings:
    """What every planner's settings have: the goal tolerance, a wall-time budget, a seed and a
    progress bar. Checked when made and again when a search starts (in case a field was changed
    since); each planner's settings add theirs and extend ``check``."""

    tolerance: tuple[float, float] = PLAN_TOLERANCE.pair  # the plan's goal tolerance (m, rad)
    time_limit: float | None = 60.0  # s of wall time; None for no limit
    seed: int = 0
    progress: bool = False

    def __post_init__(self) -> None:
        self.check()

    def check(self) -> None:
        """Raise a PlanningError naming the first setting out of its range."""
        require(is_positive_pair(self.tolerance), "tolerance", "(metres, radians), both positive", self.tolerance)
        require(self.time_limit is None or is_non_negative(self.time_limit), "time_limit",
                "a number of seconds >= 0 or None (no limit)", self.time_limit)
        require(is_whole(self.seed, 0), "seed", "a whole number >= 0", self.seed)
        require(isinstance(self.progress, bool), "progress", "True or False", self.progress)


@dataclass
class SearchSettings(PlannerSettings):
    """Shared by both planners (paper, sec. V): D = 30 m, success within 0.5 m and pi/18."""

    goal_distance: float = 30.0             # D: attempt the goal from states this close
    # an intermediate state is wherever the steer arrives, so it only has to get near its target
    node_tolerance: tuple[float, float] = (1.0, math.radians(20))
    # None: an intermediate state may be reached at any speed (the paper). A speed in m/s: it must be
    # reached at most this fast and is then braked to rest (``stopped``), so every node is a place to
    # change gear (with reverse in stall lots, where the moving nodes of lot-stalls, median 3.8 m/s,
    # left the steer no room to back up); pair it with a policy trained to stop at its targets
    # (stage lot-stops, agents/checkpoints/polamp_ppo_lots.zip)
    node_speed: float | None = None
    steer_steps: int | None = None           # RL-Steer step limit towards the goal (default: the env's max_steps)
    node_steps: int = 80                     # ... and towards an intermediate state
    # None (the paper's Algs. 1 and 2): the goal is attempted from every state within D. A pair
    # (bearing, heading difference) in radians: only from states that face it within the first and
    # whose heading is within the second of the goal's, as the static-stage policy needed (it missed
    # goals attempted from the side). Re-tuned on Map1 for the moving-car policy
    # (benchmarks/tune_map1.py): with the cone (pi/4, pi/2) POLAMP-RRT solves 80 % (20 tasks x 5
    # seeds, goal bias 0.1) against 86 % without, POLAMP-A* (map h) 18 of 20 tasks against 19
    goal_cone: tuple[float, float] | None = None
    # > 0, and only among moving cars (not in the paper, whose policy brakes by itself): the
    # planner may stop and stand this many seconds. Every goal attempt (and every RRT
    # extension) is steered both at once and after standing; A* also gets a stop-and-wait
    # successor (A*-CMP has such primitives); docs/planning/README.md has what it measured
    wait: float = 0.0
    # among moving cars (not in the paper): stand-still durations in s to try, shortest first, where
    # a steer at once fails: each extension (and goal attempt) may go on after the first of them that
    # is safe to stand and then arrives; A* gets a stop-and-wait successor of each. () : ``wait`` alone
    wait_choices: tuple[float, ...] = ()
    # > 0 s (not in the paper): RL-Steer's safety filter (``planners.safety``) checks each policy
    # step against the cars' known futures this far ahead and, where it leads into one, takes the
    # nearest safe action (brake, keep the speed, speed up; the policy's steering, straight, full lock)
    safety_horizon: float = 0.0

    @property
    def extension_tolerance(self) -> tuple[float, ...]:
        """The steer's tolerance towards an intermediate state: ``node_tolerance``, and
        ``node_speed`` when set."""
        return tuple(self.node_tolerance) + (() if self.node_speed is None else (self.node_speed,))

    def check(self) -> None:
        """Raise a PlanningError naming the first setting out of its range."""
        super().check()
        require(is_positive(self.goal_distance), "goal_distance", "a positive number of metres", self.goal_distance)
        require(is_positive_pair(self.node_tolerance), "node_tolerance", "(metres, radians), both positive",
                self.node_tolerance)
        require(self.steer_steps is None or is_whole(self.steer_steps, 1), "steer_steps",
                "a whole number >= 1 or None (the env's max_steps)", self.steer_steps)
        require(is_whole(self.node_steps, 1), "node_steps", "a whole number >= 1", self.node_steps)
        require(self.node_speed is None or is_non_negative(self.node_speed), "node_speed",
                "a speed in m/s >= 0, or None (any speed)", self.node_speed)
        require(self.goal_cone is None or is_positive_pair(self.goal_cone), "goal_cone",
                "(bearing, heading difference) in radians, both positive, or None (no cone)", self.goal_cone)
        require(is_non_negative(self.wait), "wait", "a number of seconds >= 0 (0: never stand still)", self.wait)
        require(isinstance(self.wait_choices, (tuple, list)) and all(is_positive(d) for d in self.wait_choices),
                "wait_choices", "a list of seconds, each > 0 (empty: wait alone)", self.wait_choices)
        require(is_non_negative(self.safety_horizon), "safety_horizon",
                "a number of seconds >= 0 (0: no safety filter)", self.safety_horizon)


def check_node_speed(settings: PlannerSettings) -> None:
    """Refuse a stop policy for settings without node_speed: its arrivals would not be braked to rest."""
    if getattr(settings, "node_speed", None) is None:
        raise PlanningError("a stop policy steers the extensions to stops: set node_speed, the speed (m/s) at "
                            "which they may arrive before braking to rest (e.g. 0.5)")


def check_steer(steer: Steer) -> None:
    """Refuse a steer without RLSteer's interface (``Steer``) before the search calls into it."""
    missing = [name for name in ("steer", "hold") if not callable(getattr(steer, name, None))]
    missing += [] if is_number(getattr(steer, "rollouts", None)) else ["rollouts"]
    if missing:
        raise PlanningError("steer must have RLSteer's interface: steer(starts, first_steps, targets, tolerance=None, "
                            "max_steps=None), hold(starts, first_steps, seconds) and a rollouts counter; "
                            f"{type(steer).__name__} lacks {', '.join(missing)}")


class Search(ABC):
    """One query's search state; subclasses grow the tree (``_run``).

    The search steers with ``steer`` when given (anything with RLSteer's interface: a steer
    shared between queries, a recording or stub one in tests), else with an RLSteer it builds
    from ``policy`` (a PolicyNet, an SB3 PPO model, a checkpoint path, or None for the planners'
    default policy). Goal attempts always use the settings' tolerance and steer_steps. Whether
    the policy is of the planner's algorithm is the registry's question (``planners.prepare``,
    which ``planners.plan`` goes through), asked before a search is made.

    ``stop_policy`` (or ``stop_steer``), with node_speed set: a second policy, trained to stop
    at its targets (stage lot-stops), steers every extension a second time, to a stop; both
    arrivals join the tree, so the tree holds moving nodes (from which the driving policy goes on
    at speed) and nodes at rest (where the gear may change). Goal attempts are steered by both.
    """

    name = "search"
    settings_type: ClassVar[type[SearchSettings]] = SearchSettings

    def __init__(self, problem: Problem, policy: PolicyLike = None, settings: SearchSettings | None = None, *,
                 steer: Steer | None = None, stop_policy: PolicyLike = None, stop_steer: Steer | None = None) -> None:
        settings = self.settings_type() if settings is None else settings
        if not isinstance(settings, self.settings_type):
            raise PlanningError(f"{self.name} takes {self.settings_type.__name__}, got {type(settings).__name__}")
        settings.check()
        self.problem, self.settings = problem, settings
        if steer is None:
            steer = self.make_steer(policy)
        elif policy is not None:
            raise PlanningError("give a policy or a steer, not both")
        check_steer(steer)
        self.steer = steer
        # a car that may reverse (its policy trained so): the searches' targets lie behind it too
        self.reverse = self.problem.limits.v_min < 0
        self.stop_steer = self.make_stop_steer(stop_policy, stop_steer)
        # a shared steer has counted other searches' rollouts
        self._rollouts_before = self.rollouts()
        self.rng = np.random.default_rng(settings.seed)
        self.tree = Tree(problem.start)
        # waiting only pays among moving cars; in a static scene it would just revisit states later
        self.wait = settings.wait if len(problem.npcs) else 0.0
        self.wait_choices = tuple(sorted(settings.wait_choices)) if len(problem.npcs) else ()
        self.samples = 0
        self.rejected: list[str] = []
        self.exhausted = False  # set by a search whose frontier emptied before its sample limit
        self.found: tuple[list[Segment], np.ndarray, list[str]] | None = None
        self._started = time.perf_counter()
        self._bar = tqdm(desc=self.name, unit="sample", disable=not settings.progress, leave=False)

    def make_steer(self, policy: PolicyLike) -> Steer:
        """The search's own steer when it is given none: RL-Steer with ``policy`` (a baseline
        with a classical controller builds that instead)."""
        s, net = self.settings, policy_net(policy)
        self.problem = self.problem.for_policy(env_config_for(net))  # observed as the policy was trained
        return RLSteer(net, self.problem, s.tolerance, s.steer_steps, s.safety_horizon)

    def make_stop_steer(self, stop_policy: PolicyLike, stop_steer: Steer | None) -> Steer | None:
        """The steer to stops (``stop_policy``'s RL-Steer, or ``stop_steer`` as given), or None
        without either. Refused without node_speed (its arrivals would not be braked to rest), and
        for a policy that observes the problem otherwise than the search's policy or drives in
        another gear."""
        if stop_policy is None and stop_steer is None:
            return None
        if stop_policy is not None and stop_steer is not None:
            raise PlanningError("give a stop policy or a stop steer, not both")
        check_node_speed(self.settings)
        if stop_steer is None:
            net = policy_net(stop_policy)
            check_stop_pair(self.problem, net)
            stop_steer = RLSteer(net, self.problem, self.settings.tolerance, self.settings.steer_steps,
                                 self.settings.safety_horizon)
        check_steer(stop_steer)
        return stop_steer

    def steers(self) -> list[Steer]:
        """The search's steers: its policy's, then its stop policy's when it has one."""
        return [self.steer] + ([] if self.stop_steer is None else [self.stop_steer])

    def rollouts(self) -> int:
        return sum(steer.rollouts for steer in self.steers())

    # ------------------------------------------------------------ shared steps
    def out_of_time(self) -> bool:
        limit = self.settings.time_limit
        return limit is not None and time.perf_counter() - self._started >= limit

    def count_samples(self, n: int) -> None:
        self.samples += n
        self._bar.update(n)

    def steer_to_states(self, nodes: list[int], targets: np.ndarray) -> list[Segment]:
        """RL-Steer from tree ``nodes`` to intermediate ``targets``, as one batch (A*'s
        primitives): ``extend_or_wait``'s segments, without waiting."""
        return [segment for _, _, segment in self.extend_or_wait(nodes, targets, wait=False)]

    def extend_or_wait(self, nodes: list[int], targets: np.ndarray,
                       wait: bool = True) -> list[tuple[int, Segment | None, Segment]]:
        """``steer_or_wait`` towards intermediate ``targets`` (RRT's extensions), each arrival
        brought to rest where node_speed asks for stops: (node, hold, segment) per node, and with
        a stop steer a second one per node, steered to a stop by it (the first then by the
        search's policy at any speed)."""
        s = self.settings
        # (steer, tolerance, whether its arrivals brake to rest)
        batches = ([(self.steer, s.extension_tolerance, True)] if self.stop_steer is None else
                   [(self.steer, tuple(s.node_tolerance), False), (self.stop_steer, s.extension_tolerance, True)])
        out: list[tuple[int, Segment | None, Segment]] = []
        for steer, tolerance, brake in batches:
            pairs = self.steer_or_wait(nodes, targets, tolerance, s.node_steps, steer, wait)
            segments = [segment for _, segment in pairs]
            out += zip(nodes, [hold for hold, _ in pairs], self.stopped(segments) if brake else segments)
        return out

    def braking_steps(self, speed: float) -> int:
        """Steps the car needs to brake from ``speed`` to rest at a_max."""
        limits = self.problem.limits
        return math.ceil(abs(speed) / (limits.a_max * limits.dt) - 1e-9)

    def stopped(self, segments: list[Segment]) -> list[Segment]:
        """With node_speed, each segment that arrives (at most that fast) brakes on to v = 0 (the
        steer's hold, checked against the moving cars like a steer): every node is then a stop,
        where the gear may change, as the verifier asks. Without it, ``segments`` as they are."""
        moving = [i for i, seg in enumerate(segments) if seg.reached and seg.end[3] != 0.0]
        if self.settings.node_speed is None or not moving:
            return segments
        fastest = max(abs(segments[i].end[3]) for i in moving)
        holds = self.steer.hold(np.array([segments[i].end for i in moving]),
                                np.array([segments[i].last_step for i in moving]),
                                max(self.braking_steps(fastest), 1) * self.problem.dt)
        out = list(segments)
        for i, hold in zip(moving, holds):
            seg = segments[i]
            out[i] = Segment(np.concatenate([seg.states, hold.states[1:]]),
                             np.concatenate([seg.controls, hold.controls]), seg.first_step,
                             seg.outcome if hold.reached else hold.outcome)
        return out

    def steer_or_wait(self, nodes: list[int], targets: np.ndarray, tolerance=None, max_steps: int | None = None,
                      steer: Steer | None = None, wait: bool = True) -> list[tuple[Segment | None, Segment]]:
        """Per node (hold, segment): ``steer`` (the search's own by default) at once, or (when
        ``wait`` is on and that fails) after standing ``wait`` seconds (``hold``, None if not
        used); all in one batch."""
        tree, steer = self.tree, self.steer if steer is None else steer
        if self.wait_choices and wait and nodes:
            return self._steer_after_waits(nodes, targets, tolerance, max_steps, steer)
        if not (self.wait and wait) or not nodes:
            segments = steer.steer(tree.states[nodes], tree.steps[nodes], targets, tolerance, max_steps)
            return [(None, s) for s in segments]
        holds = self.steer.hold(tree.states[nodes], tree.steps[nodes], self.wait)
        waited = [i for i, h in enumerate(holds) if h.reached]
        starts = np.concatenate([tree.states[nodes], np.array([holds[i].end for i in waited]).reshape(-1, 5)])
        steps = np.concatenate([tree.steps[nodes], np.array([holds[i].last_step for i in waited], dtype=np.int64)])
        segments = steer.steer(starts, steps, np.concatenate([targets, targets[waited]]), tolerance, max_steps)
        out = [(None, s) for s in segments[:len(nodes)]]
        for i, late in zip(waited, segments[len(nodes):]):
            if not out[i][1].reached and late.reached:
                out[i] = (holds[i], late)
        return out

    def salvage(self, failed: list[tuple[int, Segment | None, Segment]], seconds: float
                ) -> list[tuple[int, Segment | None, Segment]]:
        """Rollouts that did not arrive keep their collision-free prefix, braked to rest where
        standing there ``seconds`` stays clear of the cars (the steer's hold checks it): a node
        from which the car may go on once the traffic has passed, instead of nothing. A prefix
        backs off from a collision far enough to brake before it; one under a metre is dropped."""
        kept = []
        for node, hold, segment in failed:
            n = len(segment.controls)
            if segment.outcome == "collision":
                n -= self.braking_steps(segment.states[max(n - 1, 0), 3]) + 1
            elif segment.outcome != "timeout":
                continue
            if n < 1 or np.hypot(*(segment.states[n, :2] - segment.states[0, :2])) < 1.0:
                continue
            kept.append((node, hold, segment, n))
        if not kept:
            return []
        ends = np.array([seg.states[n] for _, _, seg, n in kept])
        braking = self.braking_steps(np.abs(ends[:, 3]).max()) * self.problem.dt
        holds = self.steer.hold(ends, np.array([seg.first_step + n for _, _, seg, n in kept], dtype=np.int64),
                                braking + seconds)
        return [(node, hold, Segment(np.concatenate([seg.states[:n + 1], stand.states[1:]]),
                                     np.concatenate([seg.controls[:n], stand.controls]), seg.first_step, "reached"))
                for (node, hold, seg, n), stand in zip(kept, holds) if stand.reached]

    def _steer_after_waits(self, nodes: list[int], targets: np.ndarray, tolerance, max_steps: int | None,
                           steer: Steer) -> list[tuple[Segment | None, Segment]]:
        """``steer_or_wait`` with ``wait_choices``: at once, then for the nodes still failing after
        standing each duration in turn (one batch per duration), the shortest wait that arrives kept."""
        tree = self.tree
        out = [(None, s) for s in steer.steer(tree.states[nodes], tree.steps[nodes], targets, tolerance, max_steps)]
        for seconds in self.wait_choices:
            failing = [i for i, (_, segment) in enumerate(out) if not segment.reached]
            if not failing:
                break
            holds = self.steer.hold(tree.states[[nodes[i] for i in failing]], tree.steps[[nodes[i] for i in failing]],
                                    seconds)
            stood = [(i, hold) for i, hold in zip(failing, holds) if hold.reached]
            if not stood:
                continue
            late = steer.steer(np.array([hold.end for _, hold in stood]),
                               np.array([hold.last_step for _, hold in stood], dtype=np.int64),
                               targets[[i for i, _ in stood]], tolerance, max_steps)
            for (i, hold), segment in zip(stood, late):
                if segment.reached:
                    out[i] = (hold, segment)
        return out

    def add_edge(self, node: int, hold: Segment | None, segment: Segment) -> int:
        """``segment`` below ``node``, through a standing node first when it was steered after a wait."""
        if hold is not None:
            node = self.tree.add(node, hold)
        return self.tree.add(node, segment)

    def try_goal(self, nodes: list[int]) -> bool:
        """Steer to the goal from every node within D of it (one batch per steer: the search's,
        then the stop steer's); keep the first verified plan."""
        tree, goal = self.tree, self.problem.goal
        near = [i for i in nodes if tree.alive[i] and self._goal_in_reach(tree.states[i])]
        if not near:
            return False
        s = self.settings
        targets = np.repeat(goal[None], len(near), 0)
        return any(self._accept_first(near, self.steer_or_wait(near, targets, s.tolerance, s.steer_steps, steer))
                   for steer in self.steers())

    def _accept_first(self, near: list[int], attempts: list[tuple[Segment | None, Segment]]) -> bool:
        """Verify the goal ``attempts`` from ``near`` in turn; True at the first that passes."""
        tree = self.tree
        for node, (hold, segment) in zip(near, attempts):
            if not (segment.reached and tree.alive[node]):
                continue
            if hold is not None:
                node = tree.add(node, hold, cost=tree.cost[node])
            if self._accept(node, segment):
                return True
        return False

    def _goal_in_reach(self, state: np.ndarray) -> bool:
        goal, cone = self.problem.goal, self.settings.goal_cone
        delta = goal[:2] - state[:2]
        if math.hypot(*delta) > self.settings.goal_distance:
            return False
        if cone is None:
            return True
        bearing = abs(wrap_angle(math.atan2(delta[1], delta[0]) - state[2]))
        return bearing <= cone[0] and abs(wrap_angle(goal[2] - state[2])) <= cone[1]

    def _accept(self, node: int, goal_segment: Segment) -> bool:
        """Verify the path start -> node -> goal; on a fault prune the edge it lies on."""
        path = self.tree.path(node) + [goal_segment]
        traj = stitch(path, self.problem.dt)
        result = verify_trajectory(traj, self.problem, self.settings.tolerance)
        if result.ok:
            self.found = (path, traj, result.problems)
            return True
        self.rejected.append(result.problems[0])
        row, owners = result.first_bad_row or 0, self.tree.path_nodes(node)
        lengths = np.cumsum([len(s.controls) for s in path])
        edge = int(np.searchsorted(lengths, max(row, 1), side="left"))
        if edge < len(owners):
            self.tree.prune(owners[edge])
        return False

    def plan(self) -> PlanResult:
        try:
            if self.settings.time_limit != 0 and not self.try_goal([0]):
                self._run()
        finally:
            self._bar.close()
        runtime = time.perf_counter() - self._started
        common = dict(planner=self.name, samples=self.samples, rollouts=self.rollouts() - self._rollouts_before,
                      runtime=runtime, tree=self.tree.edges())
        if self.found is not None:
            path, traj, _ = self.found
            return PlanResult(success=True, trajectory=traj, time_to_reach=float(traj[-1, 0]),
                              message=f"reached the goal ({len(path)} edges)", verification=[], **common)
        why = ("time budget spent" if self.out_of_time() else
               "the search ran out of states to expand" if self.exhausted else "no plan within the sample limit")
        if self.rejected:
            why += f"; {len(self.rejected)} paths failed verification, the first: {self.rejected[0]}"
        return PlanResult(success=False, trajectory=np.zeros((0, 8)), time_to_reach=None, message=why, **common)

    @abstractmethod
    def _run(self) -> None:
        """Grow the tree until the goal is reached (``self.found``), the limit, or the time budget."""



def verify_trajectory(traj: np.ndarray, problem: Problem, tolerance=PLAN_TOLERANCE.pair):
    """The independent verifier on ``traj``, fed plain numbers from ``problem``."""
    steps = np.rint(traj[:, 0] / problem.dt).astype(np.int64)
    npcs = problem.npc_poses_at_steps(steps) if len(problem.npcs) else np.zeros((0, len(traj), 3))
    return verify(traj, problem.size, problem.scene.box_array(), npcs, problem.goal, problem.car, problem.limits,
                  problem.start, tolerance, polygons=[p.points for p in problem.scene.polygons])
