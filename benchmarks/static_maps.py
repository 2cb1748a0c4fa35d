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

from polamp.sweeps import command_flags, fmt, read_rows, summarise, sweep, sweep_parser
from report import BENCHMARKS_MD, ROOT, machine_line, policy_note, write_section

MAPS = ("map1", "map2", "map3")
PLANNERS = (("rrt", "POLAMP-RRT"), ("astar", "POLAMP-A*"), ("astar-cmp", "A*-CMP"), ("rrt-es", "RRT-ES"),
            ("rrt-dwa", "RRT-DWA"), ("rl-rrt", "RL-RRT"), ("sst", "SST*"), ("rrtx-dubins", "RRTX-Dubins"))
# randomised: --repeats seeds per task (the others once)
SEEDED = ("rrt", "rrt-es", "rrt-dwa", "rl-rrt", "sst", "rrtx-dubins")
DEFAULT = ("rrt", "astar")
# per selection of scenes: the caption's targets, and the file that says which tasks a forward path solves
TARGETS = {MAPS: "SR >= 95 % on every map, median runtime <= 2 s", ("lot-stalls",): "SR >= 90 %"}
FEASIBILITY = {MAPS: "results/forward_feasibility.json", ("lot-stalls",): "lot_stalls.py"}
RESULTS = ROOT / "benchmarks" / "results" / "static_maps.jsonl"


def selection(parser, args, table=PLANNERS, default=DEFAULT, benchmark="static_maps", maps=MAPS):
    """The planners ``--planners`` names, as (name, label) in ``table``'s order, and the name of
    their results file and BENCHMARKS.md section (``results_name``: one results file holds one
    setting's rows, and a baseline may be swept with its own time limit). Moves ``args.results``
    there unless given."""
    names = [p for p in args.planners.split(",") if p]
    known = dict(table)
    unknown = [p for p in names if p not in known]
    if unknown or not names:
        parser.error(f"--planners: unknown {', '.join(unknown) or '(none given)'}; choose from {', '.join(known)}")
    chosen = tuple((p, label) for p, label in table if p in names)
    name = results_name([p for p, _ in chosen], table, default, benchmark, maps, getattr(args, "reverse", False))
    if args.results == parser.get_default("results"):
        args.results = args.results.with_name(f"{name}.jsonl")
    return chosen, name


def results_name(planners, table=PLANNERS, default=DEFAULT, benchmark="static_maps", maps=MAPS,
                 reverse: bool = False) -> str:
    """The results file's stem (and BENCHMARKS.md section) of a sweep of ``planners``: ``benchmark``
    for the default selection, else ``benchmark-<names in the table's order>``; then ``-on-<scenes>``
    for scenes other than the benchmark's maps, ``-reverse`` with reverse gear. benchmarks/reproduce.py
    names the committed files with it, so that its sweeps resume them."""
    picked = tuple(p for p, _ in table if p in planners)
    name = benchmark if picked == tuple(default) else f"{benchmark}-{'+'.join(picked)}"
    name += "" if tuple(maps) == MAPS else f"-on-{'+'.join(maps)}"
    return name + ("-reverse" if reverse else "")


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


def forward_feasible() -> dict[str, bool]:
    """Whether a forward path exists, per "scene/task": Map1-3's from
    ``benchmarks/results/forward_feasibility.json`` (BENCHMARKS.md says what made it), lot-stalls'
    from ``benchmarks/lot_stalls.py`` (what has been checked so far; a task not in them is left out)."""
    results = ROOT / "benchmarks" / "results"
    maps, lot = results / "forward_feasibility.json", results / "lot_stalls.json"
    known = {k: v["feasible"] for k, v in json.loads(maps.read_text()).items()} if maps.exists() else {}
    if lot.exists():
        known.update({f"lot-stalls/{k}": v["forward_path"]["found"] for k, v in json.loads(lot.read_text()).items()
                      if "forward_path" in v})
    return known


def forward_rows(args, planners, maps) -> list[dict]:
    """With ``--reverse``: the rows of the same queries driven forward only, from the committed
    results file of that sweep (none if it has not been run)."""
    name = results_name(planners, maps=maps)
    path = ROOT / "benchmarks" / "results" / f"{name}.jsonl"
    return read_rows(path) if args.reverse and path.exists() else []


def main() -> None:
    parser = sweep_parser(__doc__, RESULTS, BENCHMARKS_MD, repeats=5, tasks=20)
    parser.add_argument("--planners", default=",".join(DEFAULT),
                        help=f"comma-separated, of {', '.join(p for p, _ in PLANNERS)} (default: {','.join(DEFAULT)})")
    parser.add_argument("--maps", default=",".join(MAPS),
                        help="comma-separated scene names (default: map1,map2,map3; lot-stalls: the parking lot "
                             "with stalls)")
    args = parser.parse_args()
    maps = tuple(m for m in args.maps.split(",") if m)
    planners, name = selection(parser, args, maps=maps)
    queries = [{"planner": p, "scene": m, "task": t, "seed": s}
               for m in maps for t in range(args.tasks) for p, _ in planners
               for s in range(args.repeats if p in SEEDED else 1)]
    rows, partial = sweep(queries, args)
    feasible = forward_feasible()
    picked = [p for p, _ in planners]
    forward = {tuple(r[k] for k in ("planner", "scene", "task", "seed")): r
               for r in forward_rows(args, picked, maps)}
    head = ["map", "planner", "queries", "SR", "SR on forward-feasible tasks"]
    head += ["SR on the others", "gear changes per success (mean, max)", "SR forward only"] if args.reverse else []
    head += ["TTR, s", "samples", "runtime, s", "median runtime, s"]
    lines = ["| " + " | ".join(head) + " |", "|---|---|" + "---:|" * (len(head) - 2)]
    for m in maps:
        for p, label in planners:
            mine = [r for r in rows if r["scene"] == m and r["planner"] == p]
            s = summarise(mine)
            ok = summarise([r for r in mine if feasible.get(f"{m}/{r['task']}")])
            cells = [m, label, str(s["queries"]), f"{fmt(s['sr'], '.1f')} %",
                     f"{fmt(ok['sr'], '.1f')} % of {ok['queries']}"]
            if args.reverse:
                rest = summarise([r for r in mine if feasible.get(f"{m}/{r['task']}") is False])
                gears = [r["gear_changes"] for r in mine if r["success"]]
                fwd = summarise([forward[k] for r in mine
                                 if (k := tuple(r[c] for c in ("planner", "scene", "task", "seed"))) in forward])
                cells += [f"{fmt(rest['sr'], '.1f')} % of {rest['queries']}",
                          f"{sum(gears) / len(gears):.2f}, {max(gears)}" if gears else "-",
                          f"{fmt(fwd['sr'], '.1f')} % of {fwd['queries']}"]
            cells += [fmt(s["ttr"], ".1f"), fmt(s["samples"], ".0f"), fmt(s["runtime"], ".2f"),
                      fmt(s["median_runtime"], ".2f")]
            lines.append("| " + " | ".join(cells) + " |")
    table = "\n".join(lines)
    print(table)
    chosen = "" if picked == list(DEFAULT) else f" --planners {','.join(picked)}"
    chosen += "" if maps == MAPS else f" --maps {','.join(maps)}"
    seeded = [label for p, label in planners if p in SEEDED]
    repeats = f" --repeats {args.repeats}" if seeded else ""
    cmd = f"python benchmarks/static_maps.py{chosen}{repeats}{command_flags(args)}"
    seeds = [f"{' and '.join(seeded).replace('POLAMP-', '')} {args.repeats} seeds per task"] if seeded else []
    once = [label.replace("POLAMP-", "") for p, label in planners if p not in SEEDED]
    runs = ", ".join(seeds + ([f"{' and '.join(once)} once"] if once else []))
    extra = cmp_note(rows)
    where = "the static maps" if maps == MAPS else ", ".join(maps)
    gear = (" With reverse gear (`--reverse`): the others are the tasks with no forward path; a gear change is a "
            "switch between forward and reverse (through a stop, which the verifier checks); SR forward only is "
            "the same queries' in the forward sweep's committed results file, where it has been run."
            if args.reverse else "")
    write_section(args.out, name, (
        f"## Planning on {where} (`{cmd}`)\n\n"
        f"{args.tasks} tasks per map, {runs}; time limit {args.time_limit:g} s; TTR and samples average the "
        f"successes, runtimes all queries; targets: {TARGETS.get(maps, TARGETS[MAPS])}. "
        f"Forward-feasible: a forward path exists (`benchmarks/{FEASIBILITY.get(maps, FEASIBILITY[MAPS])}`)."
        f"{gear}{extra}"
        f"{policy_note(rows, args.checkpoint, args.stop_checkpoint)} "
        f"{machine_line()}.{partial}\n\n{table}\n"))


if __name__ == "__main__":
    main()
