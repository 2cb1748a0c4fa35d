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
- ``all``: the four together.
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
    args = parser.parse_args()
    levers = args.levers.split(",")
    unknown = [lever for lever in levers if lever not in LEVERS]
    if unknown:
        parser.error(f"unknown lever(s) {', '.join(unknown)}; the levers are {', '.join(LEVERS)}")
    if args.settings:
        parser.error("--settings: each lever sets its own (see --levers)")
    tasks = hardest_tasks(args.tasks)
    planners = args.planners.split(",")
    results = {}
    for lever in levers:
        queries = [{"planner": p, "scene": scene, "task": task, "seed": s, "map": scene.split("-")[0],
                    "npcs": int(scene.rsplit("-", 1)[1])}
                   for scene, task in tasks for p in planners for s in range(args.repeats if p == "rrt" else 1)]
        lever_args = argparse.Namespace(**{**vars(args), "settings": LEVERS[lever],
                                           "results": args.results.with_name(f"traffic_levers-{lever}.jsonl")})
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
    subset = ", ".join(f"{scene} #{task}" for scene, task in tasks)
    files = ", ".join(f"`{shown(path)}`" for _, _, path in results.values())
    section = (f"## Traffic levers on the 20 hardest moving-car tasks (`python benchmarks/traffic_levers.py "
               f"--levers {args.levers} --repeats {args.repeats} --planners {args.planners}`)\n\n"
               f"The subset (lowest POLAMP-RRT success in the committed dynamic sweep): {subset}. "
               f"{args.repeats} seeds for RRT, {args.time_limit:g} s per query, every success verified; "
               f"rows in {files}; {machine_line()}.\n\n{table}\n")
    write_section(args.out, "traffic_levers", section)


if __name__ == "__main__":
    main()
