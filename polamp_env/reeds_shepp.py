"""The Reeds-Shepp path length to the goal, tabulated, for the ``progress: reeds_shepp`` shaping.

Euclidean progress shaping stalls a car that may reverse on goals behind and beside it (issue 13:
9-21 % after 3M steps): the straight-line distance says nothing of the turns the car needs. The
Reeds-Shepp length (the shortest path of a car with a least turning radius r that may reverse,
J. A. Reeds and L. A. Shepp, 1990) does. It is a function of the goal's pose relative to the car
(dx, dy in the car's frame, dtheta), and scales with r: L(dx, dy, dtheta) = r * l(dx / r, dy / r,
dtheta). ``l`` is tabulated once, with OMPL's ``ReedsSheppStateSpace`` (``python -m
planners.rs_table`` writes ``TABLE``), so the env reads a small file and needs no OMPL; the
kernel that interpolates it is ``polamp_env.core.reeds_shepp_length``.

The table covers dx, dy in [0, extent] (in radii) and dtheta in [-pi, pi]: the length is unchanged
by mirroring the goal across the car's axis (dy, dtheta -> -dy, -dtheta) and by driving the same
path the other way (dx, dtheta -> -dx, -dtheta), so one quadrant holds every case.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np

from polamp_env.core import Shaping

TABLE = Path(__file__).parent / "data" / "reeds_shepp.npz"
PROGRESS = ("euclidean", "reeds_shepp")  # the values of the env config's "progress"


@functools.lru_cache(maxsize=1)
def table() -> tuple[np.ndarray, float]:
    """The shipped table: lengths / r, float32 (x, y, heading), and its x and y step (radii)."""
    if not TABLE.exists():
        raise FileNotFoundError(f"no Reeds-Shepp table at {TABLE}: rebuild it with python -m planners.rs_table "
                                '(needs OMPL: pip install -e ".[ompl]")')
    with np.load(TABLE) as data:
        lengths = np.ascontiguousarray(data["lengths"] * data["quantum"], dtype=np.float32)
        step = float(data["step"])
    lengths.setflags(write=False)
    return lengths, step


def turning_radius(wheelbase: float, gamma_max: float) -> float:
    """The car's least turning radius (m), of its rear axle: L / tan(gamma_max)."""
    return wheelbase / math.tan(gamma_max)


def shaping(progress: str, wheelbase: float, gamma_max: float) -> Shaping:
    """What the kernels need to measure r_field's distance (``core.progress_distance``)."""
    if progress == "euclidean":
        return Shaping(0.0, 1.0, np.zeros((1, 1, 1), dtype=np.float32))
    if progress == "reeds_shepp":
        lengths, step = table()
        return Shaping(turning_radius(wheelbase, gamma_max), step, lengths)
    raise ValueError(f"progress must be one of {', '.join(PROGRESS)}, got {progress!r}")
