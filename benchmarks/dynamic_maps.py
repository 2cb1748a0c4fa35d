"""POLAMP-RRT and POLAMP-A* on Map2 and Map3 with 0-70 moving cars: SR, TTR and samples vs
the number of NPCs (the paper's dynamic figure), as a table and a PNG; A*-CMP, the paper's
strongest baseline, on the same tasks with ``--planners astar-cmp``; its RRT-ES, RRT-DWA, SST*
and RRTX-Dubins baselines with ``--planners rrt-es,rrt-dwa,sst,rrtx-dubins`` (``--repeats`` seeds
per task, as RRT; SST* and RRTX-Dubins need the ``ompl`` extra); RL-RRT with ``--planners rl-rrt
--checkpoint`` a DDPG checkpoint.

    python benchmarks/dynamic_maps.py [--repeats 10] [--wait-repeats 3] [--counts 0,10,...,70]
    python benchmarks/dynamic_maps.py --planners astar-cmp --time-limit 20

Each ``mapK-dyn-N`` scene holds 10 tasks (2 start-goal pairs x 5 NPC sets). RRT runs every
task ``--repeats`` times (``--wait-repeats`` with the 2 s wait, not in the paper), the A*s once.
Results go to benchmarks/results/dynamic_maps.jsonl as they finish: rerun the same command to continue.
A selection of planners other than the default (the four POLAMP rows) has its own results file,
figure and BENCHMARKS.md section (``dynamic_maps-<planners>``), as in static_maps.py.
"""

from __future__ import annotations

from pathlib import Path

from polamp.sweeps import command_flags, fmt, summarise, sweep, sweep_parser
from report import BENCHMARKS_MD, ROOT, machine_line, policy_note, shown, write_section
from static_maps import cmp_note, selection

MAPS = ("map2", "map3")
PLANNERS = (("rrt", "POLAMP-RRT"), ("astar", "POLAMP-A*"), ("rrt+wait", "POLAMP-RRT + 2 s wait"),
            ("astar+wait", "POLAMP-A* + 2 s wait"), ("astar-cmp", "A*-CMP"), ("rrt-es", "RRT-ES"),
            ("rrt-dwa", "RRT-DWA"), ("rl-rrt", "RL-RRT"), ("sst", "SST*"), ("rrtx-dubins", "RRTX-Dubins"))
DEFAULT = ("rrt", "astar", "rrt+wait", "astar+wait")
# randomised: --repeats seeds per task, as RRT
BASELINES = ("rrt-es", "rrt-dwa", "rl-rrt", "sst", "rrtx-dubins")


def main() -> None:
    parser = sweep_parser(__doc__, ROOT / "benchmarks" / "results" / "dynamic_maps.jsonl", BENCHMARKS_MD,
                          repeats=10, tasks=10)
    parser.add_argument("--counts", default="0,10,20,30,40,50,60,70")
    parser.add_argument("--wait-repeats", type=int, default=3, help="seeds per task for RRT with the 2 s wait")
    parser.add_argument("--figure", type=Path, default=ROOT / "docs" / "planning" / "dynamic_maps.png")
    parser.add_argument("--planners", default=",".join(DEFAULT),
                        help=f"comma-separated, of {', '.join(p for p, _ in PLANNERS)} (default: {','.join(DEFAULT)})")
    args = parser.parse_args()
    planners, name = selection(parser, args, PLANNERS, DEFAULT, "dynamic_maps")
    if name != "dynamic_maps" and args.figure == parser.get_default("figure"):
        args.figure = args.figure.with_name(f"{name}.png")
    counts = [int(c) for c in args.counts.split(",")]
    queries = [{"planner": p, "scene": f"{m}-dyn-{n}", "task": t, "seed": s, "map": m, "npcs": n}
               for n in counts for m in MAPS for t in range(args.tasks) for p, _ in planners
               for s in range({"rrt": args.repeats, "rrt+wait": args.wait_repeats,
                               **dict.fromkeys(BASELINES, args.repeats)}.get(p, 1))]
    rows, partial = sweep(queries, args)
    lines = ["| map | NPCs | planner | queries | SR | TTR, s | samples | median runtime, s |",
             "|---|---:|---|---:|---:|---:|---:|---:|"]
    curves = {}
    for m in MAPS:
        for p, label in planners:
            for n in counts:
                s = summarise([r for r in rows if r["map"] == m and r["npcs"] == n and r["planner"] == p])
                curves.setdefault((m, label), []).append((n, s))
                lines.append(f"| {m} | {n} | {label} | {s['queries']} | {fmt(s['sr'], '.1f')} % | "
                             f"{fmt(s['ttr'], '.1f')} | {fmt(s['samples'], '.0f')} | "
                             f"{fmt(s['median_runtime'], '.2f')} |")
    table = "\n".join(lines)
    print(table)
    _figure(curves, args.figure)
    picked = [p for p, _ in planners]
    chosen = "" if name == "dynamic_maps" else f" --planners {','.join(picked)}"
    repeats = (f" --repeats {args.repeats}" if {"rrt", *BASELINES} & set(picked) else "") + \
        (f" --wait-repeats {args.wait_repeats}" if "rrt+wait" in picked else "")
    cmd = f"python benchmarks/dynamic_maps.py{chosen}{repeats} --counts {args.counts}{command_flags(args)}"
    if name == "dynamic_maps":
        runs = f"RRT {args.repeats} seeds per task ({args.wait_repeats} with the wait), A* once"
    else:
        runs = ", ".join([f"RRT {args.repeats} seeds per task"] * ("rrt" in picked)
                         + [f"RRT {args.wait_repeats} seeds per task with the wait"] * ("rrt+wait" in picked)
                         + [f"{label} {args.repeats} seeds per task" for p, label in planners if p in BASELINES]
                         + [f"{label} once" for p, label in planners
                            if p not in ("rrt", "rrt+wait", *BASELINES)])
    write_section(args.out, name, (
        f"## Planning among moving cars (`{cmd}`)\n\n"
        f"{args.tasks} tasks per point, {runs}; time limit {args.time_limit:g} s; target: SR >= 92 % up to 50 NPCs."
        f"{cmp_note(rows)}{policy_note(rows, args.checkpoint, args.stop_checkpoint)} Figure: `{shown(args.figure)}`. "
        f"{machine_line()}.{partial}\n\n{table}\n"))


def _figure(curves: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    for (m, label), points in curves.items():
        n = [p[0] for p in points]
        style = dict(marker="o", ls="-" if m == "map2" else "--", label=f"{label}, {m}")
        axes[0].plot(n, [p[1]["sr"] if p[1]["sr"] is not None else float("nan") for p in points], **style)
        axes[1].plot(n, [p[1]["ttr"] if p[1]["ttr"] is not None else float("nan") for p in points], **style)
        axes[2].plot(n, [p[1]["samples"] if p[1]["samples"] is not None else float("nan") for p in points], **style)
    for ax, title in zip(axes, ("success rate, %", "time to reach, s", "samples")):
        ax.set_xlabel("moving cars")
        ax.set_title(title)
        ax.grid(alpha=0.3)
    axes[0].axhline(92, color="0.5", lw=0.8, ls=":")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


if __name__ == "__main__":
    main()
