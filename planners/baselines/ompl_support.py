"""What the two OMPL baselines (SST*, RRTX-Dubins) share: the guarded import of OMPL's Python
bindings, their seeding, and the car model and collision test as compiled kernels that OMPL's
Python callbacks (state propagator, validity checker) call once per state.

OMPL is an optional extra (``pip install "polamp[ompl]"``): the planners import it when a query
is made, so ``import planners`` works without it and the planner names say how to get it.
The kernels are ``polamp_env.core``'s step and collision tests, unchanged; only the robot's
rectangle may be grown by a margin, the slack that a plan checked at 0.1 s stamps needs so that
the verifier, which also checks between stamps, passes it.
"""

from __future__ import annotations

import math
import sys
from types import SimpleNamespace

import numba
import numpy as np

from planners.problem import PlanningError, Problem
from planners.search import PlannerSettings
from polamp_env import core

OMPL_VERSION = "1.7.0"  # the wheel whose bindings have control.SST, geometric.RRTXstatic, base.DubinsStateSpace


def ompl() -> SimpleNamespace:
    """OMPL's base, control, geometric and util modules, or a PlanningError that says how to
    install them (a plain ImportError deep inside a search would not)."""
    try:
        import ompl as package

        # The 1.7.0 wheel's ``ompl.dll_loader`` loads a second copy of libompl (the one at the
        # top of site-packages) beside the one its extension modules link to (in ompl.libs);
        # the two copies' static destructors then crash the interpreter at exit (a segfault
        # after every script, test run included). The extension modules find their own copy
        # without the loader, so it is switched off before the submodules are imported.
        if callable(getattr(package, "dll_loader", None)) and "ompl.util" not in sys.modules:
            package.dll_loader = _no_preload
        from ompl import base, control, geometric, util
    except ImportError as exc:
        raise PlanningError(f"the OMPL planners need OMPL's Python bindings (ompl=={OMPL_VERSION}): "
                            f'pip install "polamp[ompl]" ({exc})') from exc
    return SimpleNamespace(base=base, control=control, geometric=geometric, util=util)


def _no_preload(lib: str, path: str) -> None:
    """Stands in for ``ompl.dll_loader`` (see ``ompl()``): the library is already linked."""


def seed_ompl(lib: SimpleNamespace, seed: int) -> None:
    """Seed OMPL's generator of generator seeds, so that the random generators of the state
    space, sampler and planner made after this call draw the same numbers for the same seed.
    OMPL logs an error when it is re-seeded after its first draw (it still re-seeds); that
    message is silenced here; afterwards OMPL reports errors only (RRTXstatic warns at every plan that
    Dubins distances are asymmetric, which is what a forward-driving car needs)."""
    util = lib.util
    util.setLogLevel(util.LogLevel.LOG_NONE)
    util.RNG.setSeed(int(seed) + 1)  # OMPL refuses a seed of 0
    util.setLogLevel(util.LogLevel.LOG_ERROR)


class OMPLSettings(PlannerSettings):
    """The settings both OMPL planners have (each planner's settings add theirs and extend ``check``)."""


class OMPLPlanner:
    """What both OMPL planners do with their arguments: refuse a policy and a steer (they drive
    their own controls), check the settings, and refuse a missing OMPL now, not mid-sweep."""

    name = "OMPL"
    settings_type: type[OMPLSettings] = OMPLSettings

    def __init__(self, problem: Problem, policy=None, settings: OMPLSettings | None = None, *, steer=None) -> None:
        settings = self.settings_type() if settings is None else settings
        if policy is not None:
            raise PlanningError(f"{self.name} plans with its own controls and takes no policy; plan with policy=None")
        if steer is not None:
            raise PlanningError(f"{self.name} plans with its own controls; it takes no steer")
        if not isinstance(settings, self.settings_type):
            raise PlanningError(f"{self.name} takes {self.settings_type.__name__}, got {type(settings).__name__}")
        settings.check()
        ompl()
        self.problem, self.settings = problem, settings


def goal_error(x: float, y: float, theta: float, goal: np.ndarray, tolerance: tuple[float, float]) -> float:
    """The larger of the distance and heading errors to ``goal``, each over its tolerance: at most
    1 exactly when the pose is within the goal tolerance (the goal test of ``core.goal_reached``)."""
    return max(math.hypot(goal[0] - x, goal[1] - y) / tolerance[0],
               abs(float(core.wrap(goal[2] - theta))) / tolerance[1])


@numba.njit(cache=True)
def car_step(x, y, theta, v, gamma, a, omega, p):
    """One 0.1 s step of the car model (``core.step_into``) from a state given as numbers."""
    state = np.empty((1, 5))
    state[0, 0], state[0, 1], state[0, 2], state[0, 3], state[0, 4] = x, y, theta, v, gamma
    out, wanted = np.empty((1, 5)), np.empty((1, 2))
    core.step_into(state, np.array([a]), np.array([omega]), p, out, wanted)
    return out[0, 0], out[0, 1], out[0, 2], out[0, 3], out[0, 4]


@numba.njit(cache=True)
def car_free(x, y, theta, packed, p, poses, n_poses, static_margin, car_margin):
    """Whether the car with rear axle at (x, y, theta), its rectangle grown by ``static_margin``
    m on every side, stays inside the map and off every box, and, grown by ``car_margin``, off
    the first ``n_poses`` cars at body-centre ``poses`` (core.hits_static, core.hits_cars)."""
    state = np.zeros(5)
    state[0], state[1], state[2] = x, y, theta
    car = np.empty(core.RECT)
    core.car_rect(state, p, car)
    grown = car.copy()
    grown[4] += static_margin
    grown[5] += static_margin
    grown[6] = math.hypot(grown[4], grown[5])
    if core.hits_static(grown, packed, 0):
        return False
    if n_poses == 0:
        return True
    car[4] += car_margin
    car[5] += car_margin
    car[6] = math.hypot(car[4], car[5])
    return not core.hits_cars(car, poses, n_poses, p)


def edges_of(lib: SimpleNamespace, planner_data, xy) -> list[np.ndarray]:
    """The tree in OMPL's ``planner_data`` as (x, y) chords parent -> child, for figures; ``xy``
    reads a vertex's state."""
    chords = []
    targets = lib.util.vectorUint()
    for i in range(planner_data.numVertices()):
        a = xy(planner_data.getVertex(i).getState())
        planner_data.getEdges(i, targets)
        for j in targets:
            chords.append(np.array([a, xy(planner_data.getVertex(j).getState())], dtype=np.float32))
    return chords
