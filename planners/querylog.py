"""A steer that records every RL-Steer query a planner makes: what the planners ask of the policy.

Wrap a problem's steer and hand it to a planner; the plan is the same as without it (the
wrapper passes every call through and only looks at what comes back)::

    log = QueryLog.for_problem(problem)          # RL-Steer with the shipped policy, logged
    result = plan(problem, "rrt", steer=log, seed=0)
    log.table()   # one row per candidate steered: start, first step, target, kind, outcome, ...

A row is one candidate of a ``steer`` batch: its start state (5), the step its rollout starts
at, its target (5), its kind, its outcome (reached / collision / timeout / horizon, RL-Steer's),
the rollout's length in steps, the state it ended in, and the tolerance and step limit it was
steered with. Stop-and-stand ``hold`` calls are no steer queries; they pass through unlogged.

**Kind.** A goal attempt is a rollout towards the problem's goal (``Search.try_goal`` steers to
``problem.goal`` itself, from the nodes within D and the cone, with the goal tolerance); an
extension is any other target: an RRT extension's tangent-circle end or an A* primitive's end,
which the search computes from a node and never equals the goal pose bit for bit. So the kind
is ``"goal"`` exactly when the target row equals the goal, and the wrapper needs nothing from
the search but its calls. The tolerance is kept per row as well, so the label can be checked
against the second signal (goal attempts pass ``settings.tolerance``, extensions
``settings.node_tolerance``), which tests/test_querylog.py does.
"""

from __future__ import annotations

import numpy as np

from planners.policy import PolicyLike, env_config_for, policy_net
from planners.problem import Problem
from planners.search import Steer
from planners.steer import OUTCOMES, RLSteer, Segment
from scenarios.tolerance import PLAN_TOLERANCE

KINDS = ("extension", "goal")
COLUMNS = ("start", "first_step", "target", "kind", "outcome", "steps", "end", "tolerance", "max_steps", "batch")


class QueryLog:
    """``steer`` (anything with RLSteer's interface) with a record of every candidate it steered.

    ``goal`` is the problem's goal state (a target equal to it is a goal attempt). The wrapper
    has the Steer interface itself (``steer``, ``hold``, ``rollouts``), so a search takes it
    as its ``steer``; ``rollouts`` is the wrapped steer's own counter.
    """

    def __init__(self, steer: Steer, goal: np.ndarray) -> None:
        self.inner = steer
        self.goal = np.asarray(goal, dtype=np.float64).reshape(5)
        self.batches = 0
        self._parts: list[dict[str, np.ndarray]] = []

    @classmethod
    def for_problem(cls, problem: Problem, policy: PolicyLike = None, tolerance=PLAN_TOLERANCE.pair,
                    max_steps: int | None = None) -> QueryLog:
        """A logged RLSteer on ``problem``, built as a search builds its own (``policy`` as the
        planners take it; None for the planners' default policy; ``tolerance`` and
        ``max_steps`` the settings' goal tolerance and steer_steps)."""
        net = policy_net(policy)
        problem = problem.for_policy(env_config_for(net))  # observed as the policy was trained
        return cls(RLSteer(net, problem, tolerance, max_steps), problem.goal)

    @property
    def rollouts(self) -> int:
        return self.inner.rollouts

    def steer(self, starts: np.ndarray, first_steps: np.ndarray, targets: np.ndarray,
              tolerance: tuple[float, float] | None = None, max_steps: int | None = None) -> list[Segment]:
        segments = self.inner.steer(starts, first_steps, targets, tolerance, max_steps)
        if segments:
            self._record(starts, first_steps, targets, tolerance, max_steps, segments)
        return segments

    def hold(self, starts: np.ndarray, first_steps: np.ndarray, seconds: float) -> list[Segment]:
        return self.inner.hold(starts, first_steps, seconds)

    def _record(self, starts, first_steps, targets, tolerance, max_steps, segments: list[Segment]) -> None:
        n = len(segments)
        targets = np.asarray(targets, dtype=np.float64).reshape(n, 5).copy()
        tol = np.full(3, np.nan)  # distance, heading and speed; nan: the steer's own, or speed not checked
        if tolerance is not None:
            tol[:len(tolerance)] = [np.nan if t is None else float(t) for t in tolerance]
        self._parts.append({
            "start": np.asarray(starts, dtype=np.float64).reshape(n, 5).copy(),
            "first_step": np.asarray(first_steps, dtype=np.int64).reshape(n).copy(),
            "target": targets,
            "kind": np.where((targets == self.goal).all(axis=1), KINDS.index("goal"), KINDS.index("extension")),
            "outcome": np.array([OUTCOMES.index(s.outcome) for s in segments], dtype=np.int64),
            "steps": np.array([len(s.controls) for s in segments], dtype=np.int64),
            "end": np.array([s.end for s in segments], dtype=np.float64).reshape(n, 5),
            "tolerance": np.tile(tol, (n, 1)),
            "max_steps": np.full(n, -1 if max_steps is None else int(max_steps), dtype=np.int64),
            "batch": np.full(n, self.batches, dtype=np.int64),
        })
        self.batches += 1

    def __len__(self) -> int:
        return sum(len(p["kind"]) for p in self._parts)

    def table(self) -> dict[str, np.ndarray]:
        """Every logged candidate, in call order, as columns (``COLUMNS``): ``kind`` and
        ``outcome`` are indices into ``KINDS`` and ``planners.steer.OUTCOMES``; ``tolerance`` (distance,
        heading, speed) is nan and ``max_steps`` -1 where the call left them to the steer's own, and
        its speed nan where the call checked none."""
        if not self._parts:
            empty = {"start": (0, 5), "target": (0, 5), "end": (0, 5), "tolerance": (0, 3)}
            return {c: np.zeros(empty.get(c, (0,)), dtype=np.float64 if c in empty else np.int64) for c in COLUMNS}
        return {c: np.concatenate([p[c] for p in self._parts]) for c in COLUMNS}

    def kinds(self) -> list[str]:
        return [KINDS[k] for k in self.table()["kind"]]

    def outcomes(self) -> list[str]:
        return [OUTCOMES[k] for k in self.table()["outcome"]]

    def counts(self) -> dict[str, dict[str, int]]:
        """``{kind: {outcome: n}}`` over the log."""
        t = self.table()
        return {kind: {o: int(((t["kind"] == k) & (t["outcome"] == j)).sum()) for j, o in enumerate(OUTCOMES)}
                for k, kind in enumerate(KINDS)}
