"""Learning curves of a training run (from its state.json), as a PNG."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

# the validation sets a moving-car stage reports, their history keys (success at 0.3 m / 10 deg) and targets
VALIDATION_SETS = {
    "one-NPC sets": ("success_paper_tolerance", 0.90),
    "planner queries": ("success_queries", 0.90),
    "traffic": ("success_traffic", None),
    "static sets": ("success_static", 0.95),
}


def load_state(run: str | Path) -> dict:
    """A run's state: its folder's ``state.json`` or a record of it (e.g. under docs/training/)."""
    path = Path(run)
    return json.loads((path if path.suffix == ".json" else path / "state.json").read_text())


def plot_curves(runs: dict[str, str | Path], out: str | Path, max_steps: float | None = None) -> Path:
    """Validation success (at the tolerance in force and at the paper's) and training return
    against steps, one line style per run; stage changes are marked. A run is its folder or
    its state file (e.g. a record under docs/training/), a continued run shifted by the steps behind the
    checkpoint it began from (``init_steps``); ``max_steps`` cuts every run at that many of its own steps, to
    compare runs at equal steps."""
    fig, (ax_s, ax_r) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for label, run in runs.items():
        state = load_state(run)
        h = [e for e in state["history"] if max_steps is None or e["timesteps"] <= max_steps]
        if not h:
            continue
        # a run continued from another's checkpoint is drawn where its lineage stands
        offset = state.get("init_steps") or 0
        steps = [(offset + e["timesteps"]) / 1e6 for e in h]
        line, = ax_s.plot(steps, [100 * e["success"] for e in h], label=f"{label}: success at the stage's tolerance")
        ax_s.plot(steps, [100 * e["success_paper_tolerance"] for e in h], "--", color=line.get_color(),
                  label=f"{label}: success at 0.3 m / 10 deg")
        ax_r.plot(steps, [e["train_return"] if e["train_return"] is not None else float("nan") for e in h],
                  color=line.get_color(), label=label)
        for s in (s for s in state["stages"] if max_steps is None or s["end_timesteps"] <= max_steps):
            for ax in (ax_s, ax_r):
                ax.axvline((offset + s["end_timesteps"]) / 1e6, color=line.get_color(), alpha=0.3)
            ax_s.text((offset + s["end_timesteps"]) / 1e6, 2, f" end of {s['stage']}", rotation=90, fontsize=7)
    ax_s.set_ylabel("validation success (%)")
    ax_s.set_ylim(0, 100)
    ax_s.axhline(80, color="grey", lw=0.5, ls=":")
    ax_s.legend(fontsize=7, loc="upper left")
    ax_r.set_ylabel("training episode return")
    ax_r.set_xlabel("environment steps (millions)")
    ax_r.legend(fontsize=7)
    return _save(fig, out)


def lineage_points(segments: dict[str, str | Path]) -> tuple[dict[str, list[tuple[float, float]]], list[int]]:
    """Each validation set's (lineage steps, success) along a campaign's segments, in lineage order,
    and the steps at which each segment began. A segment is cut where the next one began (a later
    segment may start from an earlier checkpoint than the last one's end)."""
    states = [load_state(run) for run in segments.values()]
    starts = [state.get("init_steps") or 0 for state in states]
    if starts != sorted(starts):
        raise ValueError(f"segments {list(segments)} are not in lineage order: they start at {starts} steps")
    points: dict[str, list[tuple[float, float]]] = {name: [] for name in VALIDATION_SETS}
    for i, state in enumerate(states):
        end = starts[i + 1] if i + 1 < len(starts) else float("inf")
        for e in state["history"]:
            steps = starts[i] + e["timesteps"]
            if steps > end:
                break
            for name, (key, _) in VALIDATION_SETS.items():
                if e.get(key) is not None:
                    points[name].append((steps, e[key]))
    return points, starts


def plot_lineage(segments: dict[str, str | Path], out: str | Path, window: int = 10) -> Path:
    """One campaign that moved from run to run (each ``--init-from`` the one before), drawn along its
    lineage (``lineage_points``): the success of every validation set it reports, at the paper's
    tolerance, with each set's target. Thin lines are the validations, thick ones their running mean
    over ``window`` validations (one set of 240 tasks is noisy by about +-3 points)."""
    points, starts = lineage_points(segments)
    fig, ax = plt.subplots(figsize=(10, 5.5))
    for label, start in zip(segments, starts):
        ax.axvline(start / 1e6, color="grey", lw=0.5)
        ax.text(start / 1e6, 1, f" {label}", rotation=90, fontsize=7, va="bottom")
    targets: dict[float, list[str]] = {}
    for name, (_, target) in VALIDATION_SETS.items():
        if not points[name]:
            continue
        x = [steps / 1e6 for steps, _ in points[name]]
        y = [100 * success for _, success in points[name]]
        line, = ax.plot(x, y, lw=0.6, alpha=0.5)
        mean = [sum(y[max(0, j - window + 1):j + 1]) / len(y[max(0, j - window + 1):j + 1]) for j in range(len(y))]
        ax.plot(x, mean, lw=2, color=line.get_color(), label=f"{name} (mean of {window})")
        if target is not None:
            targets.setdefault(target, []).append(name)
    for target, names in targets.items():
        ax.axhline(100 * target, color="grey", lw=0.8, ls=":")
        ax.text(0, 100 * target + 0.5, f" target {100 * target:.0f} %: {', '.join(names)}", fontsize=7,
                color="grey", va="bottom", transform=ax.get_yaxis_transform())
    ax.set_ylim(0, 100)
    ax.set_xlabel("environment steps along the lineage (millions)")
    ax.set_ylabel("validation success at 0.3 m / 10 deg (%)")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(0, 0.9))
    return _save(fig, out)


def _save(fig, out: str | Path) -> Path:
    """Write a figure as a PNG (its folder made if missing) and free it."""
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
