"""The traffic levers on and off, on a fixed diagnostic subset: the 20 hardest moving-car tasks.

The subset is read from the committed POLAMP-RRT sweep (benchmarks/results/dynamic_maps.jsonl):
the 20 (scene, task) pairs of map2/map3-dyn-N with the lowest success over their seeds, the
busier scene first among equals. Each lever setting is a sweep of its own (its own results file,
``traffic_levers-<lever>.jsonl``; rerun the same command to continue), with the same seeds.

    python benchmarks/traffic_levers.py [--levers off,safety] [--repeats 2] [--planners rrt]

Levers (planner settings; "off" is the paper's algorithm as shipped):
- ``safety``: RL-Steer's safety filter, 2 s ahead (``safety_horizon``; ``planners.safety``);
- ``partial``: RRT keeps the braked, collision-free prefix of extensions that do not arrive, where
  standing there 3 s is safe (``partial``; ``Search.salvage``);
- ``waits``: where a steer fails, it is tried again after standing 1, 2, 4 or 8 s, the first that
  is safe to stand and then arrives kept; POLAMP-A* gets a stop-and-wait successor of each
  (``wait_choices``);
- ``reach``: a sample whose tangent circles are all refused by the static check is not dropped:
  RRT extends from the nearest node along the clear one of 8 random circles that ends nearest it
  (``reach_tries``);
- ``no-safety``: reach, partial and waits (the filter is the slow one);
- ``all``: the four together.

With ``--counts 50`` (say) the queries are every task of map2/map3-dyn-N instead of the hardest 20,
in files and a section of their own (``traffic_levers-<lever>-n50``).
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

from polamp.sweeps import fmt, read_rows, summarise, sweep, sweep_parser
from report import BENCHMARKS_MD, ROOT, machine_line, shown, write_section

RESULTS = ROOT / "benchmarks" / "results"
WAITS = [1.0, 2.0, 4.0, 8.0]
LEVERS = {"off": {}, "safety": {"safety_horizon": 2.0}, "partial": {"partial": 3.0}, "waits": {"wait_choices": WAITS},
          "reach": {"reach_tries": 8},
          "no-safety": {"partial": 3.0, "wait_choices": WAITS, "reach_tries": 8},
          "all": {"safety_horizon": 2.0, "partial": 3.0, "wait_choices": WAITS, "reach_tries": 8}}
N_HARDEST = 20


def hardest_tasks(n: int = N_HARDEST, source: Path = RESULTS / "dynamic_maps.jsonl") -> list[tuple[str, int]]:
    """The ``n`` (scene, task) pairs on which POLAMP-RRT succeeded least often in ``source``."""
    runs = defaultdict(list)
    for row in read_rows(source):
        if row["planner"] == "rrt":
            runs[(row["scene"], row["task"])].append(row["success"])
    ranked = sorted(runs, key=lambda k: (sum(runs[k]) / len(runs[k]), -int(k[0].rsplit("-", 1)[1]), k))
    return ranked[:n]


def main() -> None:
    parser = sweep_parser(__doc__, RESULTS / "traffic_levers.jsonl", BENCHMARKS_MD, repeats=2, tasks=N_HARDEST)
    parser.add_argument("--levers", default=",".join(LEVERS), help=f"comma-separated, of {', '.join(LEVERS)}")
    parser.add_argument("--planners", default="rrt", help="comma-separated: rrt, astar")
    parser.add_argument("--counts", default=None,
                        help="comma-separated car counts: all tasks of map2/map3-dyn-N (default: the 20 hardest)")
    args = parser.parse_args()
    levers = args.levers.split(",")
    unknown = [lever for lever in levers if lever not in LEVERS]
    if unknown:
        parser.error(f"unknown lever(s) {', '.join(unknown)}; the levers are {', '.join(LEVERS)}")
    if args.settings:
        parser.error("--settings: each lever sets its own (see --levers)")
    if args.counts:
        counts = [int(n) for n in args.counts.split(",")]
        tasks = [(f"{m}-dyn-{n}", t) for n in counts for m in ("map2", "map3") for t in range(10)]
        tag, what = "-n" + "-".join(map(str, counts)), f"every task of map2/map3-dyn-{args.counts}"
    else:
        tasks, tag = hardest_tasks(args.tasks), ""
        what = "the 20 hardest moving-car tasks (lowest POLAMP-RRT success in the committed dynamic sweep)"
    planners = args.planners.split(",")
    tag += "" if planners == ["rrt"] else "-" + "-".join(planners)  # its own files and section
    results = {}
    for lever in levers:
        queries = [{"planner": p, "scene": scene, "task": task, "seed": s, "map": scene.split("-")[0],
                    "npcs": int(scene.rsplit("-", 1)[1])}
                   for scene, task in tasks for p in planners for s in range(args.repeats if p == "rrt" else 1)]
        lever_args = argparse.Namespace(**{**vars(args), "settings": LEVERS[lever],
                                           "results": args.results.with_name(f"traffic_levers-{lever}{tag}.jsonl")})
        rows, partial = sweep(queries, lever_args)
        results[lever] = (rows, partial, lever_args.results)
    lines = ["| lever | settings | planner | queries | SR | TTR, s | median runtime, s |",
             "|---|---|---|---:|---:|---:|---:|"]
    for lever, (rows, partial, _) in results.items():
        for p in planners:
            s = summarise([r for r in rows if r["planner"] == p])
            lines.append(f"| {lever}{' (partial)' if partial else ''} | `{json.dumps(LEVERS[lever])}` | {p} | "
                         f"{s['queries']} | {fmt(s['sr'], '.0f')} % | {fmt(s['ttr'], '.1f')} | "
                         f"{fmt(s['median_runtime'], '.1f')} |")
    table = "\n".join(lines)
    print(table)
    subset = ", ".join(f"{scene} #{task}" for scene, task in tasks) if not args.counts else what
    files = ", ".join(f"`{shown(path)}`" for _, _, path in results.values())
    counts_flag = f" --counts {args.counts}" if args.counts else ""
    section = (f"## Traffic levers on {what} (`python benchmarks/traffic_levers.py "
               f"--levers {args.levers} --repeats {args.repeats} --planners {args.planners}{counts_flag}`)\n\n"
               f"The queries: {subset}. "
               f"{args.repeats} seeds for RRT, {args.time_limit:g} s per query, every success verified; "
               f"rows in {files}; {machine_line()}.\n\n{table}\n")
    write_section(args.out, "traffic_levers" + tag, section)


if __name__ == "__main__":
    main()
