"""Every planner, declared once: what it is called, which search plans with it, which policy it
takes, whether it can reverse and stop, and the settings its name implies. The CLI, the sweeps,
``planners.plan`` and the docs read what a planner can do from here and nowhere else."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from types import MappingProxyType

from planners.astar import POLAMPAStar
from planners.baselines.astar_cmp import AStarCMP
from planners.baselines.rl_rrt import RLRRT
from planners.baselines.rrt_baselines import RRTDWA, RRTES
from planners.baselines.rrtx_dubins import RRTXDubins
from planners.baselines.sst import SST
from planners.problem import PlanningError
from planners.rrt import POLAMPRRT
from planners.search import PlannerSettings
from planners.steer import PolicyNet

WAIT = 2.0  # s: how long the "+wait" forms stand still before a steer, unless told otherwise


@dataclass(frozen=True)
class PlannerSpec:
    """One planner. ``policy``: the algorithm of the policy it steers with ("ppo", "ddpg"), or None
    for one that drives its own controller and refuses a policy. ``ignores_policy``: it takes a
    policy (the sweeps hand every such planner the checkpoint) but its motion does not come from
    it (A*-CMP), so a policy's gear says nothing of its plans. ``reverses``: it can drive backwards
    when the problem's config has reverse: True; ``stops``: it takes a stop policy. ``implied``:
    the settings its name sets (the "+wait" forms' wait)."""

    name: str
    search: type  # its settings class is the search's ``settings_type``
    policy: str | None = None
    ignores_policy: bool = False
    reverses: bool = False
    stops: bool = False
    implied: Mapping = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "implied", MappingProxyType(dict(self.implied)))

    @property
    def settings(self) -> type[PlannerSettings]:
        return self.search.settings_type

    @property
    def takes_policy(self) -> bool:
        """Whether a caller that loads one policy for every planner hands it this one."""
        return self.policy is not None

    @property
    def steers_with_policy(self) -> bool:
        """Whether its motion comes from the policy it is handed."""
        return self.takes_policy and not self.ignores_policy

    def make_settings(self, **given) -> PlannerSettings:
        """Its settings object, checked: an unknown setting lists the valid ones. Cheap, so a
        caller can refuse a bad command line before it loads a policy or builds a problem."""
        valid = [f.name for f in fields(self.settings)]
        unknown = sorted(set(given) - set(valid))
        if unknown:
            raise PlanningError(f"unknown setting{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))} "
                                f"for {self.name}; its settings are {', '.join(valid)}")
        made = self.settings(**{**self.implied, **given})
        if self.implied.get("wait") and not made.wait > 0:
            raise PlanningError(f"{self.name} stands still before it steers: its wait must be > 0 seconds, got "
                                f"{made.wait!r} (plan with {self.name.split('+')[0]} for no wait)")
        return made

    def check_algo(self, net: PolicyNet) -> None:
        """Refuse a policy of another algorithm than its own: a DDPG policy in POLAMP-RRT is the
        paper's RL-RRT, and results named after one planner must not come from the other."""
        if self.policy is not None and not self.ignores_policy and net.algo != self.policy:
            users = [s.name for s in PLANNERS.values() if s.policy == net.algo and not s.ignores_policy]
            other = (f"the POLAMP planners ({', '.join(users)})" if net.algo == "ppo" else ", ".join(users)
                     or "another planner")
            raise PlanningError(f"{self.search.name} steers with a {self.policy.upper()} policy; this is a "
                                f"{net.algo.upper()} policy: plan it with {other}")


# "rrt" and "astar" are the paper's POLAMP planners; the "+wait" forms may stop and stand among moving
# cars (``SearchSettings.wait``; not in the paper). The rest are the paper's baselines
# (``planners.baselines``): A*-CMP drives its own primitives; RRT-ES and RRT-DWA are POLAMP-RRT with a
# classical controller as its steer; SST* and RRTX-Dubins are OMPL's planners with the car model (the
# "ompl" extra); RL-RRT is POLAMP-RRT's search steered by a DDPG policy. Reversing takes A*-CMP's
# braking primitives or a policy trained with reverse gear: the classical steers and OMPL's drive forward
_POLAMP = dict(policy="ppo", reverses=True, stops=True)
PLANNERS: dict[str, PlannerSpec] = {spec.name: spec for spec in (
    PlannerSpec("rrt", POLAMPRRT, **_POLAMP),
    PlannerSpec("astar", POLAMPAStar, **_POLAMP),
    PlannerSpec("rrt+wait", POLAMPRRT, **_POLAMP, implied={"wait": WAIT}),
    PlannerSpec("astar+wait", POLAMPAStar, **_POLAMP, implied={"wait": WAIT}),
    PlannerSpec("astar-cmp", AStarCMP, policy="ppo", ignores_policy=True, reverses=True),
    PlannerSpec("rrt-es", RRTES),
    PlannerSpec("rrt-dwa", RRTDWA),
    PlannerSpec("rl-rrt", RLRRT, policy="ddpg", reverses=True),
    PlannerSpec("sst", SST),
    PlannerSpec("rrtx-dubins", RRTXDubins),
)}


def planner(name: str) -> PlannerSpec:
    """The planner called ``name``; an unknown name lists the planners."""
    if name not in PLANNERS:
        raise PlanningError(f"unknown planner {name!r}; the planners are {', '.join(PLANNERS)}")
    return PLANNERS[name]


def settings_for(name: str, **settings) -> PlannerSettings:
    """The named planner's settings object, checked (``PlannerSpec.make_settings``)."""
    return planner(name).make_settings(**settings)
