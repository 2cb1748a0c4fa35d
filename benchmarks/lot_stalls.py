"""What can be solved on ``lot-stalls`` before the planners learn reverse gear?

    NUMBA_NUM_THREADS=1 python benchmarks/lot_stalls.py [--time-limit 20]

Per task: whether a forward-only path exists at all (``planners.lattice.forward_path_exists``,
geometry only, as benchmarks/results/forward_feasibility.json records for Map1-3), and A*-CMP (the classical
lattice, no policy, default settings, untuned) forward-only and with the env's ``reverse: True``
(its accelerations then drive v below 0), each plan checked by the independent verifier. Writes
benchmarks/results/lot_stalls.json (a rerun skips what is there) and prints the success per kind.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import scenarios
from planners import Problem, plan
from planners.lattice import forward_path_exists
from planners.result import gear_changes
from planners.search import verify_trajectory
from scenarios.lots import KINDS

RESULTS = Path(__file__).resolve().parent / "results" / "lot_stalls.json"
RUNS = {"astar-cmp": None, "astar-cmp+reverse": {"reverse": True}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--time-limit", type=float, default=20.0)
    parser.add_argument("--max-expansions", type=int, default=400_000)
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args()
    scene = scenarios.load("lot-stalls")
    done = json.loads(args.out.read_text()) if args.out.exists() else {}
    for config in RUNS.values():   # compile the kernels first, or the first timed plan spends its limit on that
        plan(Problem.from_scene(scene, 4, config=config), "astar-cmp", time_limit=args.time_limit)
    for k, info in enumerate(scene.meta["tasks"]):
        row = done.setdefault(str(k), {"kind": info["kind"]})
        if "forward_path" not in row:
            started = time.perf_counter()
            found, expansions = forward_path_exists(Problem.from_scene(scene, k), max_expansions=args.max_expansions)
            row["forward_path"] = {"found": found, "expansions": expansions,
                                   "seconds": round(time.perf_counter() - started, 2)}
        for name, config in RUNS.items():
            if name in row:
                continue
            problem = Problem.from_scene(scene, k, config=config)
            result = plan(problem, "astar-cmp", time_limit=args.time_limit)
            entry = {k2: v for k2, v in result.metrics().items() if isinstance(v, (bool, int, float, str))}
            if result.metrics()["success"]:
                traj = result.trajectory
                entry["verified"] = bool(verify_trajectory(traj, problem))
                entry["gear_changes"] = gear_changes(traj)
                entry["min_speed"] = round(float(traj[:, 4].min()), 3)
            row[name] = entry
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(done, indent=1) + "\n")
        print(k, json.dumps(row), flush=True)
    print("| kind | tasks | forward path exists | A*-CMP forward | A*-CMP with reverse "
          "| median TTR with reverse (s) | gear changes with reverse |")
    print("|---|---:|---:|---:|---:|---:|---|")
    for kind in KINDS:
        rows = [r for r in done.values() if r["kind"] == kind]
        solved = {name: [r[name] for r in rows if r[name].get("success") and r[name].get("verified")]
                  for name in RUNS}
        back = solved["astar-cmp+reverse"]
        ttr = f"{np.median([r['time_to_reach_s'] for r in back]):.1f}" if back else "-"
        gears = ", ".join(str(r["gear_changes"]) for r in back) or "-"
        print(f"| {kind} | {len(rows)} | {sum(r['forward_path']['found'] for r in rows)} | "
              f"{len(solved['astar-cmp'])} | {len(back)} | {ttr} | {gears} |")

if __name__ == "__main__":
    main()
