"""Which of Map1-3's tasks can a forward-only car do at all? (planners.lattice, geometry only)

    python benchmarks/forward_feasibility.py [--max-expansions 400000]

Writes benchmarks/results/forward_feasibility.json (static_maps.py then also reports SR on
the tasks found feasible) and a section of BENCHMARKS.md. Reruns skip tasks already checked.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from tqdm.auto import tqdm

from planners import Problem
from planners.lattice import forward_path_exists
from report import BENCHMARKS_MD, ROOT, machine_line, write_section

MAPS = ("map1", "map2", "map3")
RESULTS = ROOT / "benchmarks" / "results" / "forward_feasibility.json"  # at the least turning radius


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=20)
    parser.add_argument("--max-expansions", type=int, default=400_000)
    parser.add_argument("--radius-margin", type=float, default=1.0,
                        help="arcs no tighter than this times the least turning radius (1.5: room for the "
                             "2 s the steering needs to reach full lock)")
    parser.add_argument("--out", type=Path, default=BENCHMARKS_MD)
    args = parser.parse_args()
    results = RESULTS if args.radius_margin == 1.0 else \
        RESULTS.with_name(f"forward_feasibility-r{args.radius_margin:g}.json")
    done = json.loads(results.read_text()) if results.exists() else {}
    todo = [(m, t) for m in MAPS for t in range(args.tasks) if f"{m}/{t}" not in done]
    for m, t in tqdm(todo, desc="tasks", unit="task"):
        started = time.perf_counter()
        found, expansions = forward_path_exists(Problem.from_scene(m, t), max_expansions=args.max_expansions,
                                                radius_margin=args.radius_margin)
        done[f"{m}/{t}"] = {"feasible": found, "expansions": expansions,
                            "seconds": round(time.perf_counter() - started, 2)}
        results.parent.mkdir(parents=True, exist_ok=True)
        results.write_text(json.dumps(done, indent=1) + "\n")
    lines = ["| map | tasks | forward path found | not found (tasks) |", "|---|---:|---:|---|"]
    for m in MAPS:
        rows = {int(k.split("/")[1]): v for k, v in done.items() if k.startswith(m + "/")}
        missing = [t for t, v in sorted(rows.items()) if not v["feasible"]]
        lines.append(f"| {m} | {len(rows)} | {len(rows) - len(missing)} | {', '.join(map(str, missing)) or '-'} |")
    table = "\n".join(lines)
    print(table)
    name = "forward_feasibility" + ("" if args.radius_margin == 1.0 else f"-r{args.radius_margin:g}")
    flag = "" if args.radius_margin == 1.0 else f" --radius-margin {args.radius_margin:g}"
    write_section(args.out, name, (
        f"## Which map tasks a forward-only car can do (`python benchmarks/forward_feasibility.py{flag}`)\n\n"
        f"Hybrid A* over exact arcs ({args.radius_margin:g} x the least turning radius, 1 m steps, 0.5 m / 5 deg "
        f"cells, {args.max_expansions:,} expansions at most), boxes and border only: a task not found is very "
        f"likely impossible without reversing. {machine_line()}.\n\n{table}\n"))


if __name__ == "__main__":
    main()
