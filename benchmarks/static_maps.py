"""POLAMP-RRT and POLAMP-A* on Map1-3 (20 tasks each): the paper's static table; A*-CMP, the
paper's strongest baseline, on the same tasks with ``--planners astar-cmp``; its RRT-ES, RRT-DWA,
SST* and RRTX-Dubins baselines with ``--planners rrt-es,rrt-dwa,sst,rrtx-dubins`` (the last two
need the ``ompl`` extra); RL-RRT with ``--planners rl-rrt --checkpoint`` a DDPG checkpoint.

    python benchmarks/static_maps.py [--repeats 5] [--checkpoint X.zip]
    python benchmarks/static_maps.py --planners astar-cmp --time-limit 20

The RRTs run every task ``--repeats`` times (seeds 0..repeats-1), the A*s (deterministic) once.
Prints SR, TTR, samples and runtime per map and planner plus the median runtime per query,
and writes the table to BENCHMARKS.md. Results go to benchmarks/results/static_maps.jsonl as
they finish: rerun the same command to continue an interrupted sweep. A selection of planners
other than the default (POLAMP-RRT and POLAMP-A*) has its own results file and BENCHMARKS.md
section (``static_maps-<planners>``), since one results file holds one time limit's rows.
"""

from __future__ import annotations

import json

from planning import command_flags, fmt, policy_note, summarise, sweep, sweep_parser
from report import ROOT, machine_line, write_section

MAPS = ("map1", "map2", "map3")
PLANNERS = (("rrt", "POLAMP-RRT"), ("astar", "POLAMP-A*"), ("astar-cmp", "A*-CMP"), ("rrt-es", "RRT-ES"),
            ("rrt-dwa", "RRT-DWA"), ("rl-rrt", "RL-RRT"), ("sst", "SST*"), ("rrtx-dubins", "RRTX-Dubins"))
# randomised: --repeats seeds per task (the others once)
SEEDED = ("rrt", "rrt-es", "rrt-dwa", "rl-rrt", "sst", "rrtx-dubins")
DEFAULT = ("rrt", "astar")
RESULTS = "static_maps.jsonl"


def selection(parser, args, table=PLANNERS, default=DEFAULT, benchmark="static_maps"):
    """The planners ``--planners`` names, as (name, label) in ``table``'s order, and the name of
    their results file and BENCHMARKS.md section: ``benchmark`` for the ``default`` selection,
    ``benchmark-<names>`` for another (one results file holds one setting's rows, and a
    baseline may be swept with its own time limit). Moves ``args.results`` there unless given."""
    names = [p for p in args.planners.split(",") if p]
    known = dict(table)
    unknown = [p for p in names if p not in known]
    if unknown or not names:
        parser.error(f"--planners: unknown {', '.join(unknown) or '(none given)'}; choose from {', '.join(known)}")
    chosen = tuple((p, label) for p, label in table if p in names)
    name = results_name([p for p, _ in chosen], table, default, benchmark)
    if args.results == parser.get_default("results"):
        args.results = args.results.with_name(f"{name}.jsonl")
    return chosen, name


def results_name(planners, table=PLANNERS, default=DEFAULT, benchmark="static_maps") -> str:
    """The results file's stem (and BENCHMARKS.md section) of a sweep of ``planners``: ``benchmark``
    for the default selection, else ``benchmark-<names in the table's order>``; benchmarks/reproduce.py
    names the committed files with it, so that its sweeps resume them."""
    picked = tuple(p for p, _ in table if p in planners)
    return benchmark if picked == tuple(default) else f"{benchmark}-{'+'.join(picked)}"


def cmp_note(rows: list[dict]) -> str:
    """A caption's sentence on A*-CMP's rows (none without them): what its samples count, and
    how often the verifier rejected a path before the returned one."""
    mine = [r for r in rows if r["planner"] == "astar-cmp" and r["success"]]
    if not any(r["planner"] == "astar-cmp" for r in rows):
        return ""
    rejected = sum("failed verification" in r["message"] for r in mine)
    return (f" A*-CMP's samples are the states it generated (its primitive rollouts); it returns a plan only once "
            f"the verifier passes it (in {rejected} of its {len(mine)} successes an earlier path was rejected, a box "
            f"or car met between stamps, and pruned, and the search went on).")


def main() -> None:
    parser = sweep_parser(__doc__, RESULTS, repeats=5, tasks=20)
    parser.add_argument("--planners", default=",".join(DEFAULT),
                        help=f"comma-separated, of {', '.join(p for p, _ in PLANNERS)} (default: {','.join(DEFAULT)})")
    args = parser.parse_args()
    planners, name = selection(parser, args)
    queries = [{"planner": p, "scene": m, "task": t, "seed": s}
               for m in MAPS for t in range(args.tasks) for p, _ in planners
               for s in range(args.repeats if p in SEEDED else 1)]
    rows, partial = sweep(queries, args)
    feasibility = ROOT / "benchmarks" / "results" / "forward_feasibility.json"
    feasible = json.loads(feasibility.read_text()) if feasibility.exists() else {}
    lines = ["| map | planner | queries | SR | SR on forward-feasible tasks | TTR, s | samples | runtime, s | "
             "median runtime, s |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for m in MAPS:
        for p, label in planners:
            mine = [r for r in rows if r["scene"] == m and r["planner"] == p]
            s = summarise(mine)
            ok = summarise([r for r in mine if feasible.get(f"{m}/{r['task']}", {}).get("feasible")])
            lines.append(f"| {m} | {label} | {s['queries']} | {fmt(s['sr'], '.1f')} % | "
                         f"{fmt(ok['sr'], '.1f')} % of {ok['queries']} | {fmt(s['ttr'], '.1f')} | "
                         f"{fmt(s['samples'], '.0f')} | {fmt(s['runtime'], '.2f')} | "
                         f"{fmt(s['median_runtime'], '.2f')} |")
    table = "\n".join(lines)
    print(table)
    picked = [p for p, _ in planners]
    chosen = "" if name == "static_maps" else f" --planners {','.join(picked)}"
    seeded = [label for p, label in planners if p in SEEDED]
    repeats = f" --repeats {args.repeats}" if seeded else ""
    cmd = f"python benchmarks/static_maps.py{chosen}{repeats}{command_flags(args)}"
    seeds = [f"{' and '.join(seeded).replace('POLAMP-', '')} {args.repeats} seeds per task"] if seeded else []
    once = [label.replace("POLAMP-", "") for p, label in planners if p not in SEEDED]
    runs = ", ".join(seeds + ([f"{' and '.join(once)} once"] if once else []))
    extra = cmp_note(rows)
    write_section(args.out, name, (
        f"## Planning on the static maps (`{cmd}`)\n\n"
        f"{args.tasks} tasks per map, {runs}; time limit {args.time_limit:g} s; TTR and samples average the "
        f"successes, runtimes all queries; targets: SR >= 95 % on every map, median runtime <= 2 s. "
        f"Forward-feasible: a forward path exists (`benchmarks/forward_feasibility.py`).{extra}"
        f"{policy_note(rows, args.checkpoint)} "
        f"{machine_line()}.{partial}\n\n{table}\n"))


if __name__ == "__main__":
    main()
