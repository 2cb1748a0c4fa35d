"""One entry point for every planner: ``plan(problem, "rrt")``.

The CLI, the benchmarks and the notebooks name a planner rather than import its class, so
they all get the same variants ("+wait") and the same checks: an unknown planner or setting
is a PlanningError that lists the valid ones (not a TypeError from a dataclass), and a bad
value is refused before the search starts (see ``SearchSettings.check``).
"""

from __future__ import annotations

from dataclasses import fields

from planners.astar import POLAMPAStar
from planners.astar_cmp import AStarCMP
from planners.ompl_support import OMPLPlanner
from planners.problem import PlanningError, Problem
from planners.result import PlanResult
from planners.rl_rrt import RLRRT
from planners.rrt import POLAMPRRT
from planners.rrt_baselines import RRTDWA, RRTES
from planners.rrtx_dubins import RRTXDubins
from planners.search import (
    PolicyLike,
    Search,
    SearchSettings,
    Steer,
    check_algo,
    check_node_speed,
    env_config_for,
    planning_config,
)
from planners.sst import SST
from planners.steer import PolicyNet

WAIT = 2.0  # s: how long the "+wait" forms stand still before a steer, unless told otherwise

# name: (search, settings that name implies). The "+wait" forms may stop and stand among
# moving cars (``SearchSettings.wait``; not in the paper, whose planners are "rrt" and "astar").
# "astar-cmp" is the paper's A*-CMP baseline: it drives its own primitives (no policy, no steer);
# "rrt-es" and "rrt-dwa" are its RRT-ES and RRT-DWA: POLAMP-RRT with a classical controller as
# its steer (they refuse a policy and a steer); "sst" and "rrtx-dubins" are its SST* and
# RRTX-Dubins, OMPL's planners with the car model (they too refuse a policy; OMPL is the "ompl" extra);
# "rl-rrt" is its RL-RRT: POLAMP-RRT's search steered by a DDPG policy (it takes only DDPG policies,
# the POLAMP planners only PPO ones)
PLANNERS: dict[str, tuple[type[Search] | type[AStarCMP] | type[OMPLPlanner], dict]] = {
    "rrt": (POLAMPRRT, {}),
    "astar": (POLAMPAStar, {}),
    "rrt+wait": (POLAMPRRT, {"wait": WAIT}),
    "astar+wait": (POLAMPAStar, {"wait": WAIT}),
    "astar-cmp": (AStarCMP, {}),
    "rrt-es": (RRTES, {}),
    "rrt-dwa": (RRTDWA, {}),
    "rl-rrt": (RLRRT, {}),
    "sst": (SST, {}),
    "rrtx-dubins": (RRTXDubins, {}),
}


# the planners that can drive backwards when the problem's config has reverse: True: A*-CMP (its
# braking primitives go on below v = 0) and those steered by a policy trained with reverse gear.
# The classical steers (exponential stabilisation, DWA) and the OMPL baselines drive forward only
REVERSING = ("rrt", "astar", "rrt+wait", "astar+wait", "astar-cmp", "rl-rrt")


# the planners that take a stop policy (``plan(..., stop_policy=...)``): POLAMP's own, which steer
# every extension a second time with it, to a stop
STOPPING = ("rrt", "astar", "rrt+wait", "astar+wait")


def check_stop_policy(planner: str, stop_policy: PolicyLike, settings: SearchSettings) -> None:
    """Refuse a stop policy for a planner without stops (``STOPPING``) or without node_speed."""
    if stop_policy is None:
        return
    if planner not in STOPPING:
        raise PlanningError(f"{planner} takes no stop policy; {', '.join(STOPPING)} do (with node_speed)")
    check_node_speed(settings)


def check_reverse(planner: str) -> None:
    """Refuse reverse gear for a planner that cannot use it (``REVERSING``)."""
    if planner not in REVERSING:
        raise PlanningError(f"{planner} drives forward only; reverse gear is planned by {', '.join(REVERSING)} "
                            "(the policy planners with a reverse-trained policy)")


def problem_config(planner: str, policy: PolicyNet | None, reverse: bool = False) -> dict | None:
    """The env options to build a problem with for the named planner: a policy planner's are its
    policy's, refused if the policy was trained for the other gear (``planning_config``); A*-CMP
    ignores the policy it is handed, so its gear is ``reverse``'s; a planner given no policy plans
    with the defaults. The CLI and the sweeps build their problems with it, so that they agree."""
    if reverse:
        check_reverse(planner)
    if policy is None:
        return {"reverse": True} if reverse else None
    if steers_with_policy(planner):
        return planning_config(policy, reverse)
    config = env_config_for(policy)
    return config if bool(config.get("reverse", False)) == reverse else {**config, "reverse": reverse}


def settings_for(planner: str, **settings) -> SearchSettings:
    """The named planner's settings object, checked. Cheap, so a caller can refuse a bad
    command line before it loads a policy or builds a problem."""
    if planner not in PLANNERS:
        raise PlanningError(f"unknown planner {planner!r}; the planners are {', '.join(PLANNERS)}")
    search, implied = PLANNERS[planner]
    valid = [f.name for f in fields(search.settings_type)]
    unknown = sorted(set(settings) - set(valid))
    if unknown:
        raise PlanningError(f"unknown setting{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))} "
                            f"for {planner}; its settings are {', '.join(valid)}")
    made = search.settings_type(**{**implied, **settings})
    if implied.get("wait") and not made.wait > 0:
        raise PlanningError(f"{planner} stands still before it steers: its wait must be > 0 seconds, got "
                            f"{made.wait!r} (plan with {planner.split('+')[0]} for no wait)")
    return made


def uses_policy(planner: str) -> bool:
    """Whether the named planner steers with a policy: a caller that loads one for every
    planner (the CLI, the sweeps) hands it only to these (the baselines with their own
    controllers refuse one; A*-CMP ignores it)."""
    return bool(getattr(PLANNERS[planner][0], "takes_policy", True)) if planner in PLANNERS else True


def steers_with_policy(planner: str) -> bool:
    """Whether the named planner's motion comes from the policy it is handed: not A*-CMP's, which
    takes one and ignores it, so a policy's gear (reverse or not) says nothing of its plans."""
    return uses_policy(planner) and not getattr(PLANNERS[planner][0], "ignores_policy", False)


def check_policy(planner: str, policy: PolicyNet | None) -> None:
    """Refuse, before a problem is built, what the named planner would refuse of ``policy``: None
    where it has no default policy (RL-RRT: none ships with the package), or a policy of another algorithm."""
    search = PLANNERS[planner][0]
    wanted = getattr(search, "policy_algo", None)
    if wanted is None or not uses_policy(planner):
        return
    if policy is None:
        if wanted != "ppo":
            raise PlanningError(f"{planner} steers with a {wanted.upper()} policy and none ships with the package: "
                                f"give a checkpoint (--checkpoint X.zip): one of the repository's "
                                f"agents/checkpoints/{wanted}/, or one trained with polamp train --algo {wanted}")
        return
    check_algo(search.name, wanted, policy)


def plan(problem: Problem, planner: str = "rrt", policy: PolicyLike = None, steer: Steer | None = None,
         stop_policy: PolicyLike = None, **settings) -> PlanResult:
    """Plan ``problem`` with the named planner (a key of ``PLANNERS``).

    ``policy`` is a PolicyNet, an SB3 PPO model, a checkpoint path, or None (the shipped
    moving-car policy, ``agents.policy.PLANNERS_DEFAULT``; "rl-rrt" needs a DDPG one and has no
    default); or pass ``steer``, a ready object with RLSteer's interface, instead
    ("astar-cmp" ignores the policy and refuses a steer; "rrt-es" and "rrt-dwa" refuse both: see
    ``uses_policy``).
    ``settings`` are the planner's settings fields (RRTSettings, AStarSettings, CMPSettings,
    ESSettings, DWASettings), e.g. seed, time_limit, max_samples, wait; the "+wait" forms wait
    ``WAIT`` s unless given ``wait``.
    ``stop_policy`` (with node_speed; ``STOPPING`` planners): a second policy that steers every
    extension again, to a stop, e.g. ``plan(problem, "rrt", REVERSE, stop_policy=LOTS,
    node_speed=0.5)`` with ``agents.policy``'s reverse-driving and parking policies.
    """
    checked = settings_for(planner, **settings)
    check_stop_policy(planner, stop_policy, checked)
    search = PLANNERS[planner][0]
    stops = {} if stop_policy is None else {"stop_policy": stop_policy}
    return search(problem, policy, checked, steer=steer, **stops).plan()
