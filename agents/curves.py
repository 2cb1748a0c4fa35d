"""Learning curves of a training run (from its state.json), as a PNG."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def plot_curves(runs: dict[str, str | Path], out: str | Path, max_steps: float | None = None) -> Path:
    """Validation success (at the tolerance in force and at the paper's) and training return
    against steps, one line style per run; stage changes are marked. A run is its folder or
    its state file (e.g. a record under docs/training/), a continued run shifted by the steps behind the
    checkpoint it began from (``init_steps``); ``max_steps`` cuts every run at that many of its own steps, to
    compare runs at equal steps."""
    fig, (ax_s, ax_r) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for label, run in runs.items():
        path = Path(run)
        state = json.loads((path if path.suffix == ".json" else path / "state.json").read_text())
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
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
