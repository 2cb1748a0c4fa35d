"""POLAMP-RRT's and POLAMP-A*'s free settings re-tuned for a policy on Map1 only (Map2 and Map3 stay unseen).

    python benchmarks/tune_map1.py [--variants default,cone_none] [--repeats 5]
        [--checkpoint agents/checkpoints/polamp_ppo_dynamic.zip]

The paper fixes N_max, R_ext, D and N_nbs; what it leaves open, and what this project added for a
forward-only steer, is tuned here: the goal cone (which nodes attempt the goal), the share of
samples drawn in the goal's approach cone, how far an extension may turn, how tight its circle may
be, and how near an intermediate state must get; A*'s goal cone and primitives (speed, horizon).
Each variant is one ``--settings`` of the static sweep for one planner, on Map1's 20 tasks (x
``--repeats`` seeds for RRT; A* is deterministic), with its own resumable results file
(``benchmarks/results/tune_map1/<variant>-<checkpoint>.jsonl``); rerun the same command to continue.
Prints SR (all tasks and the forward-feasible ones), samples and runtimes per variant and writes
the table to BENCHMARKS.md.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from agents.policy import DYNAMIC
from planners import PlanningError, Problem, env_config_for, plan, policy_net
from polamp.sweeps import ResultsError, checkpoint_id, fmt, run_sweep, summarise
from report import BENCHMARKS_MD, ROOT, machine_line, write_section

# What the tuning started from: POLAMP-RRT's defaults until it (the static-stage policy's), which
# every variant states in full, so that its rows keep their meaning when a default changes
FORMER = {"goal_cone": [math.pi / 4, math.pi / 2], "goal_bias": 0.1}
# POLAMP-A*'s goal cone until 2026-12-21 (its default since: none, the paper's Alg. 2), and the
# base of its variants, each changing one lever from it ("astar-cone_none" is the default)
CONE = {"goal_cone": [math.pi / 4, math.pi / 2]}
# name -> (planner, settings); one lever changed per variant, then the paper's combination
VARIANTS = {
    "former": ("rrt", FORMER),
    "cone_none": ("rrt", {**FORMER, "goal_cone": None}),   # the paper: attempt from every node within D
    "cone_wide": ("rrt", {**FORMER, "goal_cone": [math.pi / 3, 2.0]}),
    "bias0": ("rrt", {**FORMER, "goal_bias": 0.0}),
    "bias0.2": ("rrt", {**FORMER, "goal_bias": 0.2}),
    "margin1.2": ("rrt", {**FORMER, "turn_margin": 1.2}),
    "bearing45": ("rrt", {**FORMER, "max_bearing": math.pi / 4}),
    "node_tol0.5": ("rrt", {**FORMER, "node_tolerance": [0.5, math.radians(10)]}),
    # the paper's Alg. 1 as written: uniform samples, the goal attempted from every node within D
    # (POLAMP-RRT's defaults since)
    "paper": ("rrt", {"goal_cone": None, "goal_bias": 0.0}),
    "astar": ("astar", CONE),
    # h until 2026-12-21, the straight line (its default since: the map's cost-to-go): the moving-car
    # policy reaches most primitives, so A* meets many states, and an h that knows from which side
    # the goal is entered brings it there facing the goal
    "astar-euclidean": ("astar", {**CONE, "heuristic": "euclidean"}),
    "astar-cone_none": ("astar", {"goal_cone": None}),
    "astar-speed3": ("astar", {**CONE, "speed": 3.0}),
    "astar-horizon2": ("astar", {**CONE, "horizon": 2.0}),
    "astar-horizon4": ("astar", {**CONE, "horizon": 4.0}),
    # the moving-car policy reaches 72-79 % of A*'s primitives (the static-stage one 43-47 %), so A*
    # meets many more states: a greedier search may reach the goal within N_max expansions
    "astar-eps3": ("astar", {**CONE, "epsilon": 3.0}),
    "astar-eps5": ("astar", {**CONE, "epsilon": 5.0}),
}
SCENE = "map1"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", default=",".join(VARIANTS),
                        help=f"comma-separated, of {', '.join(VARIANTS)} (default: all)")
    parser.add_argument("--repeats", type=int, default=5, help="RRT seeds per task")
    parser.add_argument("--tasks", type=int, default=20)
    parser.add_argument("--checkpoint", default=str(DYNAMIC.relative_to(ROOT)),
                        help="SB3 .zip (default: the shipped moving-car policy)")
    parser.add_argument("--time-limit", type=float, default=60.0)
    parser.add_argument("--results", type=Path, default=ROOT / "benchmarks" / "results" / "tune_map1",
                        help="folder of the variants' results files")
    parser.add_argument("--out", type=Path, default=BENCHMARKS_MD)
    parser.add_argument("--report-only", action="store_true", help="tabulate what is done without planning more")
    args = parser.parse_args()
    names = [v for v in args.variants.split(",") if v]
    unknown = [v for v in names if v not in VARIANTS]
    if unknown or not names:
        parser.error(f"--variants: unknown {', '.join(unknown) or '(none given)'}; choose from {', '.join(VARIANTS)}")
    feasibility = ROOT / "benchmarks" / "results" / "forward_feasibility.json"
    feasible = json.loads(feasibility.read_text()) if feasibility.exists() else {}
    try:
        tag = checkpoint_id(args.checkpoint)[:8]
    except ResultsError as exc:
        raise SystemExit(f"tune_map1.py: {exc}") from None
    if not args.report_only:  # compile the kernels now, so that no variant's first query pays for it
        net = policy_net(args.checkpoint)
        problem = Problem.from_scene(SCENE, 0, config=env_config_for(net))
        for planner in sorted({VARIANTS[name][0] for name in names}):
            plan(problem, planner, net, max_samples=20)
    lines = ["| variant | planner | settings | queries | SR | SR on forward-feasible tasks | samples | runtime, s | "
             "median runtime, s |", "|---|---|---|---:|---:|---:|---:|---:|---:|"]
    for name in names:
        planner, settings = VARIANTS[name]
        queries = [{"planner": planner, "scene": SCENE, "task": t, "seed": s}
                   for t in range(args.tasks) for s in range(args.repeats if planner == "rrt" else 1)]
        results = args.results / f"{name}-{tag}.jsonl"
        try:
            rows = run_sweep(queries, results, args.checkpoint, args.time_limit, run=not args.report_only,
                             settings=settings)
        except (ResultsError, PlanningError) as exc:
            raise SystemExit(f"tune_map1.py: {exc}") from None
        s = summarise(rows)
        ok = summarise([r for r in rows if feasible.get(f"{SCENE}/{r['task']}", {}).get("feasible")])
        shown = f"`{json.dumps(settings)}`" if settings else "(defaults)"
        label = {"rrt": "POLAMP-RRT", "astar": "POLAMP-A*"}[planner]
        lines.append(f"| {name} | {label} | {shown} | {s['queries']} of {len(queries)} | {fmt(s['sr'], '.1f')} % | "
                     f"{fmt(ok['sr'], '.1f')} % of {ok['queries']} | {fmt(s['samples'], '.0f')} | "
                     f"{fmt(s['runtime'], '.2f')} | {fmt(s['median_runtime'], '.2f')} |")
        print(lines[-1], flush=True)
    table = "\n".join(lines)
    print(table)
    write_section(args.out, f"tune_map1-{tag}", (
        f"## The POLAMP planners' settings tuned on Map1 (`python benchmarks/tune_map1.py --checkpoint "
        f"{args.checkpoint} --repeats {args.repeats}`)\n\n"
        f"Map1's {args.tasks} tasks per variant (x {args.repeats} seeds for RRT, A* once), policy "
        f"`{args.checkpoint}` (sha256 {checkpoint_id(args.checkpoint)}), time limit {args.time_limit:g} s. "
        f"Each variant states the settings it tunes in full (`former`: POLAMP-RRT's defaults before this "
        f"tuning, `planners.rrt.RRTSettings`; POLAMP-A*'s variants change one lever from `astar`, its goal cone "
        f"until 2026-12-21 with the map's cost-to-go as h (`astar-euclidean`: the straight line it had "
        f"before; its defaults since: `astar-cone_none`); N_max, R_ext, D and N_nbs stay the paper's. "
        f"Map2 and Map3 are not used for tuning. {machine_line()}.\n\n"
        f"{table}\n"))


if __name__ == "__main__":
    main()
