"""Build the Reeds-Shepp length table the env's ``progress: reeds_shepp`` shaping reads.

    python -m planners.rs_table [--extent 8] [--step 0.125] [--headings 72]

Writes ``polamp_env/data/reeds_shepp.npz``: OMPL's ``ReedsSheppStateSpace`` (radius 1) distance
from the origin (heading 0) to every grid pose (x, y in [0, extent] by step, heading in [-pi, pi]
in ``headings`` steps, both ends kept so interpolation needs no wrap), stored as whole multiples
of ``QUANTUM`` radii in uint16 (half the file of float32; 1 mm at the default car). It lives with
the planners because it needs OMPL (the "ompl" extra, imported through ``ompl_support``); the
env only reads the file (``polamp_env.reeds_shepp``). Same arguments, same arrays.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from planners.baselines.ompl_support import ompl
from polamp_env.reeds_shepp import TABLE

QUANTUM = 1.0 / 1024  # radii: the stored lengths' resolution (uint16 reaches 64 radii, the grid's far corner is 12.5)


class ReedsSheppLength:
    """OMPL's Reeds-Shepp path length (m) for a car of least turning radius ``radius`` (m)."""

    def __init__(self, radius: float = 1.0) -> None:
        base = ompl().base
        self.space = base.ReedsSheppStateSpace(float(radius))
        self._a, self._b = base.State(self.space), base.State(self.space)

    def __call__(self, start: tuple[float, float, float], goal: tuple[float, float, float]) -> float:
        for state, (x, y, yaw) in ((self._a, start), (self._b, goal)):
            state().setX(float(x))
            state().setY(float(y))
            state().setYaw(float(yaw))
        return float(self.space.distance(self._a(), self._b()))


def build(extent: float = 8.0, step: float = 0.125, headings: int = 72) -> tuple[np.ndarray, float]:
    """The table: lengths / radius over the (x, y, heading) grid, and its step."""
    n = int(round(extent / step))
    if not (n >= 1 and math.isclose(n * step, extent) and headings >= 4):
        raise ValueError(f"extent {extent} must be a whole number of steps {step}, headings >= 4")
    rs = ReedsSheppLength(1.0)
    xs = np.arange(n + 1) * step
    thetas = np.linspace(-math.pi, math.pi, headings + 1)
    out = np.empty((n + 1, n + 1, headings + 1), dtype=np.float32)
    for i, x in enumerate(xs):
        for j, y in enumerate(xs):
            for k, th in enumerate(thetas):
                out[i, j, k] = rs((0.0, 0.0, 0.0), (x, y, th))
    return out, step


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--extent", type=float, default=8.0, help="x and y reach of the grid, turning radii")
    parser.add_argument("--step", type=float, default=0.125, help="x and y step, turning radii")
    parser.add_argument("--headings", type=int, default=72, help="heading steps over 2 pi")
    parser.add_argument("--out", type=Path, default=TABLE)
    args = parser.parse_args()
    lengths, step = build(args.extent, args.step, args.headings)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    if lengths.max() / QUANTUM >= np.iinfo(np.uint16).max:
        raise ValueError(f"the grid reaches lengths of {lengths.max():.1f} radii, beyond uint16 at {QUANTUM} radii")
    stored = np.round(lengths / QUANTUM).astype(np.uint16)
    np.savez_compressed(args.out, lengths=stored, quantum=np.float64(QUANTUM), step=np.float64(step))
    print(f"wrote {args.out}: {lengths.shape} lengths, step {step} radii, {args.out.stat().st_size / 1e3:.0f} kB")


if __name__ == "__main__":
    main()
