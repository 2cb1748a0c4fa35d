"""Pictures of the shipped maps and their tasks, for the docs.

    python -m scenarios.plot --out docs/maps

Boxes and polygon obstacles are grey, robot starts green, goals red (an arrow gives the heading), NPC starts blue
with their scripted path (rolled out with ``scenarios.kinematics.rollout``) as a thin line.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Polygon as Patch  # noqa: E402

import scenarios  # noqa: E402
from scenarios.generators import parking_lot  # noqa: E402
from scenarios.kinematics import box_corners, footprint, rollout  # noqa: E402
from scenarios.scene import Scene  # noqa: E402


def draw(scene: Scene, ax, tasks: int | None = None, npc_horizon: float = 60.0) -> None:
    """Draw ``scene`` (its boxes, its polygons and its first ``tasks`` tasks, all by default) on ``ax``."""
    w, h = scene.size
    ax.add_patch(Patch([(0, 0), (w, 0), (w, h), (0, h)], closed=True, fill=False, lw=1.5, ec="k"))
    for b in scene.boxes:
        ax.add_patch(Patch(box_corners(b.x, b.y, b.theta, b.length, b.width), closed=True, fc="0.6", ec="0.3"))
    for polygon in scene.polygons:
        ax.add_patch(Patch(polygon.points, closed=True, fc="0.6", ec="0.3"))
    for task in scene.tasks[:tasks]:
        for npc in task.npcs:
            path = rollout(npc.state, npc.controls, int(npc_horizon * 10), scene.control_period)
            ax.plot(path[:, 0], path[:, 1], lw=0.6, color="tab:blue", alpha=0.6)
            ax.add_patch(Patch(footprint(npc.state), closed=True, fc="tab:blue", alpha=0.5))
        ax.plot([task.start[0], task.goal[0]], [task.start[1], task.goal[1]], ":", color="0.4", lw=0.6)
        for pose, colour in ((task.start, "tab:green"), (task.goal, "tab:red")):
            ax.add_patch(Patch(footprint(pose), closed=True, fc=colour, alpha=0.45, ec=colour))
            ax.arrow(pose[0], pose[1], 2 * np.cos(pose[2]), 2 * np.sin(pose[2]), width=0.15, color=colour)
    ax.set_xlim(-1, w + 1)
    ax.set_ylim(-1, h + 1)
    ax.set_aspect("equal")
    ax.set_title(f"{scene.name} ({len(scene.tasks)} tasks)", fontsize=9)


def save(scene: Scene, path: Path, tasks: int | None = None) -> None:
    fig, ax = plt.subplots(figsize=(10, 10 * scene.size[1] / scene.size[0] + 0.5))
    draw(scene, ax, tasks)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def save_lot(scene: Scene, path: Path) -> None:
    """A stall lot (``scenarios.lots``): its stall outlines, and each task numbered at its goal
    with its kind's initial (A aisle to aisle, H head-in, R reverse-in, O out of a stall)."""
    fig, ax = plt.subplots(figsize=(10, 10 * scene.size[1] / scene.size[0] + 0.5))
    width, depth = scene.meta["params"]["stall"]
    for x, y, theta in scene.meta["stalls"]:
        ax.add_patch(Patch(box_corners(x, y, theta, depth, width), closed=True, fill=False, ec="0.75", lw=0.6))
    draw(scene, ax)
    for k, (task, info) in enumerate(zip(scene.tasks, scene.meta["tasks"])):
        ax.annotate(f"{k}{info['kind'][0].upper()}", task.goal[:2], fontsize=7, ha="center", va="center",
                    color="darkred", weight="bold")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/maps"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for name in ("map1", "map2", "map3"):
        save(scenarios.load(name), args.out / f"{name}.png")
    fig, axes = plt.subplots(3, 4, figsize=(16, 12.5))
    for k, ax in enumerate(axes.flat):
        draw(scenarios.load(f"fragment{k}-val"), ax)
    fig.tight_layout()
    fig.savefig(args.out / "fragments.png", dpi=80)
    plt.close(fig)
    save(scenarios.load("fragment3-dyn-val"), args.out / "fragment3-dyn-val.png", tasks=6)
    save(scenarios.load("map3-dyn-20"), args.out / "map3-dyn-20.png", tasks=1)
    save(parking_lot(np.random.default_rng(0), n_tasks=4), args.out / "parking-lot.png")
    save_lot(scenarios.load("lot-stalls"), args.out / "lot-stalls.png")
    print(f"wrote pictures to {args.out}")


if __name__ == "__main__":
    main()
