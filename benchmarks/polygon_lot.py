"""Plan on a lot with polygon obstacles, some non-convex, verify every plan, draw them.

    python benchmarks/polygon_lot.py [--time-limit 30] [--seed 0]

The lot is ``scenarios.polygon_lot`` (an L-shaped building, a U-shaped island whose notch holds
task 0's goal, a triangle, a star, a hexagon and four parked cars as boxes). Each task is planned
with POLAMP-RRT (the shipped policy) and A*-CMP; every plan is checked by the independent
verifier against the polygons' outlines as drawn (shapely), not the convex parts the planners
collide with. Writes docs/planning/polygon_lot.png and benchmarks/results/polygon_lot.json.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import planners  # noqa: E402
from planners.search import verify_trajectory  # noqa: E402
from scenarios.plot import draw  # noqa: E402
from scenarios.polygon_lot import polygon_lot  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PICTURE = ROOT / "docs" / "planning" / "polygon_lot.png"
RESULTS = ROOT / "benchmarks" / "results" / "polygon_lot.json"
PLANNERS = {"rrt": "tab:purple", "astar-cmp": "tab:orange"}


def run(time_limit: float, seed: int) -> list[dict]:
    """Every task of the lot with every planner: metrics, verification, trajectory."""
    scene = polygon_lot()
    rows = []
    for task in range(len(scene.tasks)):
        problem = planners.Problem.from_scene(scene, task)
        for name in PLANNERS:
            options = {"seed": seed} if name == "rrt" else {}
            result = planners.plan(problem, name, time_limit=time_limit, **options)
            check = verify_trajectory(result.trajectory, problem) if result.success else None
            rows.append({"task": task, **result.metrics(), "name": name,
                         "verified": bool(check.ok) if check is not None else None,
                         "problems": check.problems if check is not None else [],
                         "trajectory": result.trajectory[:, :6].round(4).tolist()})
    return rows


def picture(rows: list[dict], path: Path) -> None:
    scene = polygon_lot()
    fig, ax = plt.subplots(figsize=(10, 7.2))
    draw(scene, ax)
    for row in rows:
        if row["success"]:
            xy = [(r[1], r[2]) for r in row["trajectory"]]
            ax.plot(*zip(*xy), lw=2, color=PLANNERS[row["name"]],
                    label=f"task {row['task']}, {row['planner']}: TTR {row['time_to_reach_s']:.1f} s, "
                          f"{'verified' if row['verified'] else 'NOT verified'}")
    ax.legend(loc="upper right", fontsize=8, framealpha=0.9)
    parts = sum(len(p.parts) for p in scene.polygons)
    ax.set_title(f"{scene.name}: {len(scene.polygons)} polygons ({parts} convex parts), {len(scene.boxes)} boxes",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--time-limit", type=float, default=30.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--picture", type=Path, default=PICTURE)
    parser.add_argument("--results", type=Path, default=RESULTS)
    args = parser.parse_args()
    rows = run(args.time_limit, args.seed)
    for row in rows:
        print(f"task {row['task']} {row['planner']:>9}: success {row['success']}, TTR {row['time_to_reach_s']}, "
              f"runtime {row['runtime_s']:.2f} s, verified {row['verified']} {row['problems'][:1]}")
    picture(rows, args.picture)
    args.results.write_text(json.dumps([{k: v for k, v in r.items() if k != "trajectory"} for r in rows], indent=1)
                            + "\n")
    print(f"wrote {args.picture} and {args.results}")


if __name__ == "__main__":
    main()
