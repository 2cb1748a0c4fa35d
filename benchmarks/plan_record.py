"""A recorded set of planning queries, to prove a refactor leaves every plan unchanged.

``--record`` plans each query and writes its outcome and a hash of its trajectory to
``benchmarks/results/plan_record.json``; ``--check`` (the default) plans them again and
lists every query whose plan differs. Deterministic: seeded planners, sample-limited
searches (no query here comes near its time limit).

    python benchmarks/plan_record.py [--record | --check]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

from planners import Problem, env_config_for, plan, policy_net

RECORD = Path(__file__).resolve().parent / "results" / "plan_record.json"

QUERIES = (
    [{"planner": "rrt", "scene": f"map{m}", "task": t, "seed": 0} for m in (1, 2, 3) for t in range(4)]
    + [{"planner": "astar", "scene": f"map{m}", "task": t, "seed": 0} for m in (1, 2, 3) for t in range(2)]
    + [{"planner": "rrt", "scene": "map2-dyn-20", "task": t, "seed": 1} for t in range(3)]
    + [{"planner": "astar", "scene": "map3-dyn-30", "task": t, "seed": 0} for t in range(2)]
    + [{"planner": "rrt+wait", "scene": "map3-dyn-20", "task": 0, "seed": 0},
       {"planner": "astar+wait", "scene": "map2-dyn-10", "task": 1, "seed": 0}]
)


def outcome(query: dict, policy) -> dict:
    problem = Problem.from_scene(query["scene"], query["task"], config=env_config_for(policy))
    result = plan(problem, query["planner"], policy, seed=query["seed"], time_limit=120.0)
    m = result.metrics()
    digest = hashlib.sha256(np.round(result.trajectory, 9).tobytes()).hexdigest()[:16]
    return {**query, "success": m["success"], "samples": m["samples"], "rollouts": m["rollouts"],
            "steps": m["trajectory_steps"], "trajectory_sha": digest}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--record", action="store_true", help="write the record (on the code to compare against)")
    args = parser.parse_args()
    policy = policy_net(None)
    rows = [outcome(q, policy) for q in QUERIES]
    if args.record:
        RECORD.write_text(json.dumps(rows, indent=1) + "\n")
        print(f"recorded {len(rows)} queries in {RECORD}")
        return 0
    old = json.loads(RECORD.read_text())
    differ = [(a, b) for a, b in zip(old, rows) if a != b]
    for a, b in differ:
        print(f"DIFFERS: {a}\n   now: {b}")
    print(f"{len(rows) - len(differ)} of {len(rows)} plans identical to the record")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
