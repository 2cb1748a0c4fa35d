"""POLAMP-RRT and POLAMP-A* on Map1-3 (20 tasks each): the paper's static table.

    python benchmarks/static_maps.py [--repeats 5] [--checkpoint X.zip]

RRT runs every task ``--repeats`` times (seeds 0..repeats-1), A* (deterministic) once.
Prints SR, TTR, samples and runtime per map and planner plus the median runtime per query,
and writes the table to BENCHMARKS.md. Results go to benchmarks/results/static_maps.jsonl as
they finish: rerun the same command to continue an interrupted sweep.
"""

from __future__ import annotations

import json

from planning import command_flags, fmt, summarise, sweep, sweep_parser
from report import ROOT, machine_line, write_section

MAPS = ("map1", "map2", "map3")
PLANNERS = (("rrt", "POLAMP-RRT"), ("astar", "POLAMP-A*"))


def main() -> None:
    args = sweep_parser(__doc__, "static_maps.jsonl", repeats=5, tasks=20).parse_args()
    queries = [{"planner": p, "scene": m, "task": t, "seed": s}
               for m in MAPS for t in range(args.tasks) for p, _ in PLANNERS
               for s in range(args.repeats if p == "rrt" else 1)]
    rows, partial = sweep(queries, args)
    feasibility = ROOT / "benchmarks" / "results" / "forward_feasibility.json"
    feasible = json.loads(feasibility.read_text()) if feasibility.exists() else {}
    lines = ["| map | planner | queries | SR | SR on forward-feasible tasks | TTR, s | samples | runtime, s | "
             "median runtime, s |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for m in MAPS:
        for p, label in PLANNERS:
            mine = [r for r in rows if r["scene"] == m and r["planner"] == p]
            s = summarise(mine)
            ok = summarise([r for r in mine if feasible.get(f"{m}/{r['task']}", {}).get("feasible")])
            lines.append(f"| {m} | {label} | {s['queries']} | {fmt(s['sr'], '.1f')} % | "
                         f"{fmt(ok['sr'], '.1f')} % of {ok['queries']} | {fmt(s['ttr'], '.1f')} | "
                         f"{fmt(s['samples'], '.0f')} | {fmt(s['runtime'], '.2f')} | "
                         f"{fmt(s['median_runtime'], '.2f')} |")
    table = "\n".join(lines)
    print(table)
    cmd = f"python benchmarks/static_maps.py --repeats {args.repeats}{command_flags(args)}"
    write_section(args.out, "static_maps", (
        f"## Planning on the static maps (`{cmd}`)\n\n"
        f"{args.tasks} tasks per map, RRT {args.repeats} seeds per task, A* once; time limit {args.time_limit:g} s; "
        f"TTR and samples average the successes, runtimes all queries; targets: SR >= 95 % on every map, median "
        f"runtime <= 2 s. Forward-feasible: a forward path exists (`benchmarks/forward_feasibility.py`). "
        f"{machine_line()}.{partial}\n\n{table}\n"))


if __name__ == "__main__":
    main()
