"""One entry point for every planner: ``plan(problem, "rrt")``, and the one function that turns
what a caller names into a query a search can take (``prepare``).

The CLI, the sweeps and the notebooks name a planner rather than import its class, so they all
get the same variants ("+wait") and the same checks, all made before the search starts: an
unknown planner or setting is a PlanningError that lists the valid ones, a bad value is refused
(``SearchSettings.check``), and so are a policy of the wrong algorithm, reverse gear for a
planner that drives forward only, a policy of the other gear, and a stop policy where it cannot
serve. What a planner can do is read from its declaration (``planners.registry``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from planners.policy import PolicyLike, check_stop_pair, planning_config, policy_net
from planners.problem import PlanningError, Problem
from planners.registry import PLANNERS, PlannerSpec, planner
from planners.result import PlanResult
from planners.search import PlannerSettings, Steer, check_node_speed
from planners.steer import PolicyNet
from scenarios.scene import Scene


@dataclass(frozen=True, eq=False)
class Query:
    """A checked query: the planner, its settings, the policies it steers with (None where it
    takes none, or ``steer`` stands in for the policy) and the problem as its policy observes it
    (None where ``prepare`` was given no scene: the sweeps check each planner before any query)."""

    planner: PlannerSpec
    settings: PlannerSettings
    policy: PolicyNet | None
    stop_policy: PolicyNet | None
    problem: Problem | None
    steer: Steer | None = None

    def search(self, **changes):
        """The planner's search on the problem, with ``changes`` to the settings (seed, time_limit)."""
        settings = replace(self.settings, **changes) if changes else self.settings
        stops = {} if self.stop_policy is None else {"stop_policy": self.stop_policy}
        return self.planner.search(self.problem, self.policy, settings, steer=self.steer, **stops)

    def run(self, **changes) -> PlanResult:
        """Plan the query (``changes`` as for ``search``)."""
        return self.search(**changes).plan()


def prepare(name: str, where: Problem | Scene | str | None = None, task: int = 0, policy: PolicyLike = None,
            stop_policy: PolicyLike = None, reverse: bool = False, steer: Steer | None = None,
            **settings) -> Query:
    """The query of planner ``name`` on ``where`` (a Problem, or a scene or its name with ``task``),
    everything that can be refused refused now, before any search: the settings, reverse gear
    (``reverse``: a scene's problem is built with reverse: True), the policy and the stop policy.

    ``policy`` as for ``plan``: loaded once here, its algorithm checked and its gear (a Problem's own,
    or ``reverse``); a scene's problem is built with the env options it was trained in, a Problem is
    observed as the policy was trained (``Problem.for_policy``). A planner with its own controller refuses a
    policy; A*-CMP ignores one. ``steer`` stands in for the policy (the search checks it)."""
    spec = planner(name)
    checked = spec.make_settings(**settings)
    if reverse and not spec.reverses:
        raise PlanningError(f"{name} drives forward only; reverse gear is planned by {', '.join(_reversing())} "
                            "(the policy planners with a reverse-trained policy)")
    net = _policy(spec, policy, steer)
    stop = None
    if stop_policy is not None:
        if not spec.stops:
            raise PlanningError(f"{name} takes no stop policy; {', '.join(_stopping())} do (with node_speed)")
        check_node_speed(checked)
        stop = policy_net(stop_policy)
        spec.check_algo(stop)
    problem = where if isinstance(where, Problem) else None
    if problem is not None:
        reverse = problem.limits.v_min < 0
    config = {"reverse": True} if reverse else None
    if net is not None:
        try:  # the gear, before the steer would refuse it
            config = planning_config(net, reverse)
        except PlanningError as exc:
            raise PlanningError(f"{_named(policy)}: {exc}") from exc
    if problem is not None and net is not None:
        problem = problem.for_policy(config)
    elif where is not None and problem is None:
        problem = Problem.from_scene(where, task, config=config)
    if stop is not None and problem is not None:
        check_stop_pair(problem, stop)
    elif stop is not None:
        planning_config(stop, reverse)
    return Query(spec, checked, net, stop, problem, steer)


def _policy(spec: PlannerSpec, policy: PolicyLike, steer: Steer | None) -> PolicyNet | None:
    """``policy`` as ``spec``'s planner steers with it: loaded and of its algorithm, None for a
    planner that ignores it or where ``steer`` stands in."""
    if not spec.takes_policy:
        if policy is not None:
            raise PlanningError(f"{spec.name} steers with its own controller; it takes no policy, got "
                                f"{type(policy).__name__} (polamp plan: leave out --checkpoint)")
        return None
    if steer is not None:
        if policy is not None:
            raise PlanningError("give a policy or a steer, not both")
        return None
    if spec.ignores_policy:
        if policy is not None:
            policy_net(policy)  # a bad checkpoint is refused, though unused
        return None
    if policy is None and spec.policy != "ppo":
        raise PlanningError(f"{spec.search.name} steers with a {spec.policy.upper()} policy and none ships with the "
                            f"package: give a checkpoint (--checkpoint X.zip): one of the repository's "
                            f"agents/checkpoints/{spec.policy}/, or one trained with polamp train --algo {spec.policy}")
    net = policy_net(policy)
    spec.check_algo(net)
    return net


def _named(policy: PolicyLike) -> str:
    return str(policy) if isinstance(policy, (str, Path)) else "the shipped policy" if policy is None else "the policy"


def _reversing() -> list[str]:
    return [s.name for s in PLANNERS.values() if s.reverses]


def _stopping() -> list[str]:
    return [s.name for s in PLANNERS.values() if s.stops]


def plan(problem: Problem, planner: str = "rrt", policy: PolicyLike = None, steer: Steer | None = None,
         stop_policy: PolicyLike = None, **settings) -> PlanResult:
    """Plan ``problem`` with the named planner (a key of ``planners.registry.PLANNERS``).

    ``policy`` is a PolicyNet, an SB3 PPO model, a checkpoint path, or None (the shipped
    moving-car policy, ``agents.policy.PLANNERS_DEFAULT``; "rl-rrt" needs a DDPG one and has no
    default); or pass ``steer``, a ready object with RLSteer's interface, instead
    ("astar-cmp" ignores the policy and refuses a steer; the baselines with their own controllers
    refuse both).
    ``settings`` are the planner's settings fields (RRTSettings, AStarSettings, CMPSettings,
    ESSettings, DWASettings, ...), e.g. seed, time_limit, max_samples, wait; the "+wait" forms wait
    ``registry.WAIT`` s unless given ``wait``.
    ``stop_policy`` (with node_speed; the planners that stop): a second policy that steers every
    extension again, to a stop, e.g. ``plan(problem, "rrt", REVERSE, stop_policy=LOTS,
    node_speed=0.5)`` with ``agents.policy``'s reverse-driving and parking policies.
    """
    return prepare(planner, problem, policy=policy, stop_policy=stop_policy, steer=steer, **settings).run()
