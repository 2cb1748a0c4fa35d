"""POLAMP-RRT and POLAMP-A* on Map1-3 (20 tasks each): the paper's static table.

    python benchmarks/static_maps.py [--repeats 5] [--checkpoint X.zip]

RRT runs every task ``--repeats`` times (seeds 0..repeats-1), A* (deterministic) once.
Prints SR, TTR, samples and runtime per map and planner plus the median runtime per query,
and writes the table to BENCHMARKS.md. Results go to benchmarks/results/static_maps.jsonl as
they finish: rerun the same command to continue an interrupted sweep.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from planning import ROOT, fmt, machine_line, run_sweep, summarise, write_section

MAPS = ("map1", "map2", "map3")
PLANNERS = (("rrt", "POLAMP-RRT"), ("astar", "POLAMP-A*"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="RRT seeds per task (paper: 30)")
    parser.add_argument("--tasks", type=int, default=20)
    parser.add_argument("--checkpoint", default=None, help="SB3 .zip (default: the shipped static-stage policy)")
    parser.add_argument("--time-limit", type=float, default=60.0)
    parser.add_argument("--results", type=Path, default=ROOT / "benchmarks" / "results" / "static_maps.jsonl")
    parser.add_argument("--out", type=Path, default=ROOT / "BENCHMARKS.md")
    parser.add_argument("--shard", default="0/1", help="K/N: plan only every N-th query from the K-th (run N at once)")
    parser.add_argument("--report-only", action="store_true",
                        help="tabulate the results written so far without planning more (a partial sweep)")
    args = parser.parse_args()
    queries = [{"planner": p, "scene": m, "task": t, "seed": s}
               for m in MAPS for t in range(args.tasks) for p, _ in PLANNERS
               for s in range(args.repeats if p == "rrt" else 1)]
    shard = tuple(int(x) for x in args.shard.split("/"))
    rows = run_sweep(queries, args.results, args.checkpoint, args.time_limit, run=not args.report_only, shard=shard)
    partial = f" **Partial: {len(rows)} of {len(queries)} queries done.**" if len(rows) < len(queries) else ""
    feasibility = ROOT / "benchmarks" / "results" / "forward_feasibility.json"
    feasible = json.loads(feasibility.read_text()) if feasibility.exists() else {}
    lines = ["| map | planner | queries | SR | SR on forward-feasible tasks | TTR, s | samples | runtime, s | median runtime, s |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for m in MAPS:
        for p, label in PLANNERS:
            mine = [r for r in rows if r["scene"] == m and r["planner"] == p]
            s = summarise(mine)
            ok = summarise([r for r in mine if feasible.get(f"{m}/{r['task']}", {}).get("feasible")])
            lines.append(f"| {m} | {label} | {s['queries']} | {fmt(s['sr'], '.1f')} % | "
                         f"{fmt(ok['sr'], '.1f')} % of {ok['queries']} | {fmt(s['ttr'], '.1f')} | "
                         f"{fmt(s['samples'], '.0f')} | {fmt(s['runtime'], '.2f')} | {fmt(s['median_runtime'], '.2f')} |")
    table = "\n".join(lines)
    print(table)
    cmd = f"python benchmarks/static_maps.py --repeats {args.repeats}" + (f" --checkpoint {args.checkpoint}" if args.checkpoint else "")
    write_section(args.out, "static_maps", (
        f"## Planning on the static maps (`{cmd}`)\n\n"
        f"{args.tasks} tasks per map, RRT {args.repeats} seeds per task, A* once; time limit {args.time_limit:g} s; "
        f"TTR and samples average the successes, runtimes all queries; targets: SR >= 95 % on every map, median "
        f"runtime <= 2 s. Forward-feasible: a forward path exists (`benchmarks/forward_feasibility.py`). {machine_line()}.{partial}\n\n{table}\n"))


if __name__ == "__main__":
    main()
