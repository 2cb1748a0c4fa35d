"""The paper's results, from the sweeps' results files: its static table in its own layout, its
dynamic figure and a table of that figure, beside the paper's numbers.

The paper is B. Angulo, A. Panov and K. Yakovlev, "Policy Optimization to Learn Adaptive Motion
Primitives in Path Planning With Dynamic Obstacles", IEEE RA-L 2023. Its static table gives SR in %
and TTR, samples and runtime in % of POLAMP-RRT's on the same map (``PAPER_STATIC``); its dynamic
figure is not in its text as numbers, only the claim that POLAMP-RRT, POLAMP-A* and A*-CMP keep SR
above 92 % up to 50 moving cars.

Every formula of those tables and figures lives here once: ``benchmarks/reproduce.py`` and
``notebooks/reproduction.ipynb`` both call these functions. Nothing here plans: it reads the JSON-lines
files ``static_maps.py`` and ``dynamic_maps.py`` write (every ``static_maps*.jsonl`` and
``dynamic_maps*.jsonl`` of a folder), with ``polamp.sweeps.read_rows`` and ``summarise``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import dynamic_maps
import static_maps
from polamp.sweeps import fmt, made_by, read_rows, scene_sha, summarise

# the paper's static table: SR in %, then TTR, samples and time in % of POLAMP-RRT's on the same map
PAPER_STATIC = {
    "map1": {"POLAMP-RRT": (100, 100, 100, 100), "POLAMP-A*": (100, 93, 179, 103), "RRT-ES": (90, 120, 3851, 104),
             "RL-RRT": (40, 96, 2424, 578), "SST*": (85, 140, 4124, 111)},
    "map2": {"POLAMP-RRT": (100, 100, 100, 100), "POLAMP-A*": (100, 78, 121, 85), "RRT-ES": (62.5, 143, 1322, 107),
             "RL-RRT": (4.5, 153, 677, 308), "SST*": (82.5, 123, 1225, 102)},
    "map3": {"POLAMP-RRT": (100, 100, 100, 100), "POLAMP-A*": (100, 84, 143, 89), "RRT-ES": (31, 102, 3426, 98),
             "RL-RRT": (8, 126, 1532, 407), "SST*": (58.8, 141, 3560, 101)},
}
PAPER_SR_LINE = 92.0  # the paper's dynamic claim: SR above 92 % up to 50 moving cars
PAPER_SR_UP_TO = 50
STATIC_MAPS = static_maps.MAPS
DYNAMIC_MAPS = dynamic_maps.MAPS
LABEL = dict(static_maps.PLANNERS) | dict(dynamic_maps.PLANNERS)
KINDS = ("static_maps", "dynamic_maps")


@dataclass
class Results:
    """The rows of one results folder, grouped into the series a table shows: one per planner and
    setting (checkpoint, time limit, planner settings), so that rows of two settings never average."""

    folder: Path
    files: dict[str, list[Path]]
    static: dict[str, list[dict]] = field(default_factory=dict)   # series label -> rows
    dynamic: dict[str, list[dict]] = field(default_factory=dict)
    feasible: dict = field(default_factory=dict)  # forward_feasibility.json: "map1/4" -> {"feasible": ...}


def load(folder: Path | str) -> Results:
    """Every sweep results file in ``folder``; a folder that is not there is an error (a mistyped
    path would otherwise give empty tables)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"no results folder {folder}")
    # the paper's rows only: a sweep on another scene (lot-stalls) or with reverse gear has a file here too
    files = {kind: [p for p in sorted(folder.glob(f"{kind}*.jsonl")) if any(map(paper_row, read_rows(p)))]
             for kind in KINDS}
    feasibility = folder / "forward_feasibility.json"
    feasible = json.loads(feasibility.read_text()) if feasibility.exists() else {}
    return Results(folder, files, _series(files["static_maps"], static_maps.PLANNERS),
                   _series(files["dynamic_maps"], dynamic_maps.PLANNERS), feasible)


def paper_row(row: dict) -> bool:
    """Whether a sweep row is one of the paper's experiments: Map1-3 (with or without moving cars),
    driven forward only."""
    return not row["reverse"] and row["scene"].split("-dyn-")[0] in static_maps.MAPS


def _series(paths: list[Path], table: tuple) -> dict[str, list[dict]]:
    """Rows by planner, in the sweep's planner order (unknown planners after, by name); a planner
    swept with more than one setting gets one series per setting, its label naming the time limit
    (and settings) that tell them apart."""
    groups: dict[str, dict[tuple, list[dict]]] = {}
    for path in paths:
        for row in read_rows(path):
            groups.setdefault(row["planner"], {}).setdefault(made_by(row), []).append(row)
    order = [p for p, _ in table if p in groups] + sorted(set(groups) - set(LABEL))
    out = {}
    for p in order:
        for made, rows in groups[p].items():
            label = LABEL.get(p, p)
            if len(groups[p]) > 1:
                # what tells them apart (made_by: a classical baseline's rows name no checkpoint)
                settings = "" if made[2] == "{}" else f", {made[2]}"
                policy = f", checkpoint {made[0][:8]}" if made[0] else ""
                label = f"{label} ({made[1]:g} s{policy}{settings})"
            out[label] = rows
    return out


def describe_files(results: Results) -> list[str]:
    """One line per results file: rows, planners, time limits and checkpoints, for a caption, and
    the scenes its rows were made on older versions of (regenerated since)."""
    lines = []
    for kind in KINDS:
        for path in results.files[kind]:
            rows = read_rows(path)
            stale = sorted({r["scene"].rsplit("-", 1)[0] if "-dyn-" in r["scene"] else r["scene"]
                            for r in rows if r["scene_sha"] != scene_sha(r["scene"])})
            older = (f", **made on older versions of {', '.join(stale)}** than the shipped scene files"
                     if stale else "")
            lines.append(f"{path.name}: {len(rows)} rows, planners {', '.join(sorted({r['planner'] for r in rows}))}, "
                         f"time limit {', '.join(f'{t:g}' for t in sorted({r['time_limit'] for r in rows}))} s, "
                         f"checkpoint {', '.join(sorted({r['checkpoint'] for r in rows}))}{older}")
    return lines


def static_summary(results: Results) -> dict[tuple[str, str], dict]:
    """``summarise`` of each (map, series) of the static maps."""
    return {(m, label): summarise([r for r in rows if r["scene"] == m])
            for m in STATIC_MAPS for label, rows in results.static.items()}


def static_table(results: Results) -> str:
    """The static maps in absolute numbers (as static_maps.py prints them, every series in one
    table), with SR on the forward-feasible tasks and the paper's SR beside."""
    summary = static_summary(results)
    lines = ["| map | planner | queries | SR | SR on forward-feasible tasks | TTR, s | samples | runtime, s | "
             "median runtime, s | paper: SR |", "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for m in STATIC_MAPS:
        for label, rows in results.static.items():
            s = summary[m, label]
            ok = summarise([r for r in rows if r["scene"] == m
                            and results.feasible.get(f"{m}/{r['task']}", {}).get("feasible")])
            paper = PAPER_STATIC[m].get(label)
            lines.append(f"| {m} | {label} | {s['queries']} | {fmt(s['sr'], '.1f')} % | {fmt(ok['sr'], '.1f')} % of "
                         f"{ok['queries']} | {fmt(s['ttr'], '.1f')} | {fmt(s['samples'], '.0f')} | "
                         f"{fmt(s['runtime'], '.2f')} | {fmt(s['median_runtime'], '.2f')} | "
                         f"{'-' if paper is None else f'{paper[0]:g} %'} |")
    return "\n".join(lines)


def relative(value: float | None, base: float | None) -> float | None:
    """``value`` in % of ``base`` (POLAMP-RRT's on the same map), as the paper's table gives TTR,
    samples and time; None where either is missing."""
    return None if value is None or not base else 100.0 * value / base


def paper_layout(results: Results) -> dict[tuple[str, str], tuple[list, list]]:
    """Per (map, planner) of the paper's table: ours and the paper's (SR %, TTR %, samples %, time %),
    TTR, samples and mean runtime relative to POLAMP-RRT = 100 on the same map. Every series with
    results, then the paper's planners that have none here (ours all None)."""
    summary = static_summary(results)
    labels = list(results.static) + [label for label in PAPER_STATIC["map1"] if label not in results.static]
    out = {}
    for m in STATIC_MAPS:
        base = summary.get((m, "POLAMP-RRT"))
        for label in labels:
            s = summary.get((m, label))
            ours = [None] * 4 if s is None or not s["queries"] else [
                s["sr"], *(relative(s[k], base and base[k]) for k in ("ttr", "samples", "runtime"))]
            out[m, label] = ours, list(PAPER_STATIC[m].get(label, [None] * 4))
    return out


def paper_static_table(results: Results) -> str:
    """The paper's static table in its layout: per map and planner SR, TTR, samples and time,
    the last three in % of POLAMP-RRT's, as "ours / paper"; with our queries and time limit."""
    limits = {label: sorted({r["time_limit"] for r in rows}) for label, rows in results.static.items()}
    lines = ["| map | planner | SR, % | TTR, % | samples, % | time, % | queries | time limit, s |",
             "|---|---|---:|---:|---:|---:|---:|---:|"]
    summary = static_summary(results)
    for (m, label), (ours, paper) in paper_layout(results).items():
        cells = [f"{fmt(a, '.0f')} / {fmt(b, 'g')}" for a, b in zip(ours, paper)]
        s = summary.get((m, label))
        queries = s["queries"] if s else 0
        limit = ", ".join(f"{t:g}" for t in limits.get(label, [])) or "-"
        lines.append(f"| {m} | {label} | " + " | ".join(cells) + f" | {queries} | {limit} |")
    return "\n".join(lines)


def _savefig(fig, target: Path | IO[bytes]) -> None:
    if isinstance(target, (str, Path)):
        Path(target).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(target, format="png", dpi=100)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def static_figure(results: Results, target: Path | IO[bytes]) -> None:
    """The paper-layout table as bars: per map, each series' SR and relative TTR, samples and time
    (ours, bars) with the paper's value as a black tick where the paper has that planner."""
    plt = _pyplot()
    layout = paper_layout(results)
    labels = list(results.static)
    titles = ("SR, %", "TTR, % of POLAMP-RRT", "samples, % of POLAMP-RRT (log)", "time, % of POLAMP-RRT")
    fig, axes = plt.subplots(1, 4, figsize=(16, 4.2))
    width = 0.8 / max(len(labels), 1)
    for k, (ax, title) in enumerate(zip(axes, titles)):
        for i, label in enumerate(labels):
            x = [j + (i - (len(labels) - 1) / 2) * width for j in range(len(STATIC_MAPS))]
            ours = [layout[m, label][0][k] for m in STATIC_MAPS]
            paper = [layout[m, label][1][k] for m in STATIC_MAPS]
            ax.bar(x, [float("nan") if v is None else v for v in ours], width, label=label, color=f"C{i}")
            ax.scatter(x, [float("nan") if v is None else v for v in paper], marker="_", s=300, color="k",
                       zorder=3, label="paper" if i == 0 and k == 0 else None)
        ax.set_xticks(range(len(STATIC_MAPS)), [m.capitalize() for m in STATIC_MAPS])
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3, axis="y")
        if k == 2:
            ax.set_yscale("log")
    axes[0].set_ylim(0, 105)
    handles, names = axes[0].get_legend_handles_labels()
    if handles:  # none from a folder without results
        fig.legend(handles, names, loc="lower center", ncol=min(len(names), 8), fontsize=8)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    _savefig(fig, target)
    plt.close(fig)


def dynamic_curves(results: Results) -> tuple[list[int], dict[tuple[str, str], list[dict]]]:
    """The car counts with results and, per (map, series), ``summarise`` at each count."""
    counts = sorted({r["npcs"] for rows in results.dynamic.values() for r in rows})
    curves = {(m, label): [summarise([r for r in rows if r["map"] == m and r["npcs"] == n]) for n in counts]
              for m in DYNAMIC_MAPS for label, rows in results.dynamic.items()}
    return counts, curves


def dynamic_figure(results: Results, target: Path | IO[bytes]) -> None:
    """The paper's dynamic figure: SR, TTR and samples against the number of moving cars, a row per
    map, a line per series; the paper's 92 % claim dotted on the SR panels."""
    plt = _pyplot()
    counts, curves = dynamic_curves(results)
    fig, axes = plt.subplots(len(DYNAMIC_MAPS), 3, figsize=(15, 4 * len(DYNAMIC_MAPS)), sharex=True, squeeze=False)
    for row, m in zip(axes, DYNAMIC_MAPS):
        for i, label in enumerate(results.dynamic):
            points = curves[m, label]
            for ax, key in zip(row, ("sr", "ttr", "samples")):
                ax.plot(counts, [float("nan") if s[key] is None else s[key] for s in points], marker="o",
                        color=f"C{i}", label=label)
        row[0].plot([0, PAPER_SR_UP_TO], [PAPER_SR_LINE] * 2, color="0.4", lw=1.2, ls=":",
                    label=f"paper: > {PAPER_SR_LINE:g} % up to {PAPER_SR_UP_TO} cars")
        row[0].set_ylim(-3, 103)
        row[2].set_yscale("log")  # A*-CMP's states run to 1e5, the policies' samples to 1e3
        for ax, title in zip(row, ("success rate, %", "time to reach, s", "samples (log)")):
            ax.set_title(f"{m.capitalize()}: {title}", fontsize=10)
            ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("moving cars")
    handles, names = axes[0][0].get_legend_handles_labels()
    if handles:  # none from a folder without results
        fig.legend(handles, names, loc="lower center", ncol=min(len(names), 6), fontsize=8)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    _savefig(fig, target)
    plt.close(fig)


def dynamic_table(results: Results) -> str:
    """The dynamic figure as a table: per map and series, SR (queries), TTR and samples at each count."""
    counts, curves = dynamic_curves(results)
    lines = ["| map | planner | metric | " + " | ".join(f"{n} cars" for n in counts) + " |",
             "|---|---|---|" + "---:|" * len(counts)]
    for m in DYNAMIC_MAPS:
        for label in results.dynamic:
            points = curves[m, label]
            lines.append(f"| {m} | {label} | SR, % (queries) | " + " | ".join(
                f"{fmt(s['sr'], '.0f')} ({s['queries']})" if s["queries"] else "-" for s in points) + " |")
            lines.append(f"| {m} | {label} | TTR, s | " + " | ".join(fmt(s["ttr"], ".1f") for s in points) + " |")
            lines.append(f"| {m} | {label} | samples | " + " | ".join(fmt(s["samples"], ".0f") for s in points)
                         + " |")
    return "\n".join(lines)


__all__ = ["PAPER_STATIC", "LABEL", "Results", "load", "describe_files", "static_summary", "static_table",
           "relative", "paper_layout", "paper_static_table", "static_figure", "dynamic_curves", "dynamic_figure",
           "dynamic_table"]
