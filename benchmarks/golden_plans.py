"""Golden plans: a fixed set of queries (static, moving cars, reverse gear; every planner) whose
trajectories must not change under a refactor.

    python benchmarks/golden_plans.py record   # writes benchmarks/results/golden_plans.json
    python benchmarks/golden_plans.py check    # replays them: exit 1 where a trajectory differs

Every query is bounded by its sample limit, not by time (the time limit is far away), so a
replay on the same machine and package versions is byte for byte the same. A digest covers the
trajectory's float64 bytes, the success flag, the sample and rollout counts and the message.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).parent / "results" / "golden_plans.json"
FAR = 600.0  # s: a time limit no query comes near
REVERSE_SETUP = {"node_speed": 0.5, "goal_bias": 0.1, "metric": "reeds_shepp", "max_samples": 600}

# (scene, task, planner, settings, reverse); policy planners use their shipped defaults
QUERIES = [
    ("map1", 0, "rrt", {"max_samples": 400}, False),
    ("map1", 3, "rrt", {"max_samples": 400}, False),
    ("map1", 0, "astar", {"max_samples": 600}, False),
    ("map1", 3, "astar", {"max_samples": 600}, False),
    ("map1", 0, "astar-cmp", {"max_samples": 20000}, False),
    ("map1", 0, "rrt-es", {"max_samples": 400}, False),
    ("map1", 0, "rrt-dwa", {"max_samples": 300}, False),
    ("map1", 0, "rl-rrt", {"max_samples": 300}, False),
    ("map1", 0, "sst", {"max_samples": 1500}, False),
    ("map1", 0, "rrtx-dubins", {"plan_samples": 800}, False),
    ("map2-dyn-20", 0, "rrt", {"max_samples": 400}, False),
    ("map2-dyn-20", 1, "rrt", {"max_samples": 400, "seed": 1}, False),
    ("map2-dyn-20", 0, "astar", {"max_samples": 600}, False),
    ("map2-dyn-20", 0, "rrt+wait", {"max_samples": 400}, False),
    ("map2-dyn-20", 0, "astar+wait", {"max_samples": 600}, False),
    ("map2-dyn-20", 0, "astar-cmp", {"max_samples": 20000}, False),
    ("map3-dyn-50", 2, "rrt", {"max_samples": 400}, False),
    ("map3-dyn-50", 2, "astar", {"max_samples": 600}, False),
    ("map2-dyn-20", 0, "rrt-dwa", {"max_samples": 300}, False),
    ("lot-stalls", 0, "rrt", REVERSE_SETUP, True),
    ("lot-stalls", 0, "astar", {"max_samples": 600, "node_speed": 0.5}, True),
    ("lot-stalls", 0, "astar-cmp", {"max_samples": 20000}, True),
    ("map1", 1, "rrt", {"max_samples": 400}, True),
]


def run_query(scene: str, task: int, planner: str, settings: dict, reverse: bool) -> dict:
    """Plan one golden query as ``polamp plan`` would and return its digest and headline."""
    from agents import policy as shipped
    from planners import plan, policy_net, prepare

    steered = planner in ("rrt", "astar", "rrt+wait", "astar+wait")
    policy = stop = None
    if planner == "rl-rrt":
        policy = policy_net(shipped.CHECKPOINTS / "ddpg" / "ddpg-dynamic.zip")
    elif reverse and steered:
        policy, stop = policy_net(shipped.REVERSE), policy_net(shipped.LOTS)
    elif steered:
        policy = policy_net(None)
    problem = prepare(planner, scene, task, policy, reverse=reverse).problem
    extra = {"stop_policy": stop} if stop is not None and "node_speed" in settings else {}
    result = plan(problem, planner, policy, time_limit=FAR, **settings, **extra)
    digest = hashlib.sha256(np.ascontiguousarray(result.trajectory, dtype=np.float64).tobytes())
    digest.update(json.dumps([result.success, result.samples, result.rollouts, result.message]).encode())
    return {"query": [scene, task, planner, settings, reverse], "sha256": digest.hexdigest(),
            "success": result.success, "steps": len(result.trajectory), "samples": result.samples,
            "runtime_s": round(result.runtime, 2)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mode", choices=["record", "check"])
    parser.add_argument("--only", type=int, nargs="*", help="query indices (default: all)")
    args = parser.parse_args()
    picked = args.only if args.only else range(len(QUERIES))
    rows = [run_query(*QUERIES[i]) for i in picked]
    if args.mode == "record":
        RESULTS.parent.mkdir(parents=True, exist_ok=True)
        RESULTS.write_text(json.dumps(rows, indent=1) + "\n")
        for row in rows:
            print(row)
        return 0
    recorded = {json.dumps(r["query"]): r for r in json.loads(RESULTS.read_text())}
    failed = 0
    for row in rows:
        want = recorded.get(json.dumps(row["query"]))
        same = want is not None and want["sha256"] == row["sha256"]
        failed += not same
        print(("same     " if same else "DIFFERENT"), row["query"], row["success"], row["steps"], row["runtime_s"])
    print(f"{len(rows) - failed} of {len(rows)} identical")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
