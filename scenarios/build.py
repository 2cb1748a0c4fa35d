"""Rebuild the shipped scenes under ``scenarios/data/`` from the authors' published task files.

    python -m scenarios.build --reference /path/to/polamp-original [--jobs 2]
    python -m scenarios.build --only lots      # the generated lots alone (no authors' files needed)

The authors' files are not shipped (only the JSON made from them is); every random choice
here is seeded and the seed is recorded in the scene's ``meta``, so a rebuild gives the same
files. The authors' poses are read as body centres (see docs/scenarios.md).
"""

from __future__ import annotations

import argparse
import math
from multiprocessing import Pool
from pathlib import Path

import numpy as np

from scenarios import generators as gen, lots
from scenarios.geometry import car_rect, corners_of, hits_any, inside_map
from scenarios.io import check_scene, read, read_authors_boxes, read_authors_tasks, write
from scenarios.kinematics import CarShape, footprint
from scenarios.scene import Box, NPCScript, Scene, Task

DATA = Path(__file__).parent / "data"
SHAPE = CarShape()
FRAGMENT = (40.0, 40.0)
BIG = (100.0, 60.0)
# the start-goal pairs of the authors' dynamic experiments (their trajectory files are not shipped), body centres
DYNAMIC_PAIRS = {
    "map2": [((5, 5, math.pi / 2), (95, 55, math.pi / 2)), ((5, 55, 0.0), (90, 5, 0.0))],
    "map3": [((5, 5, math.pi / 2), (95, 55, 0.0)), ((5, 55, 0.0), (95, 15, 0.0))],
}
DYNAMIC_SETS, DYNAMIC_MAX_NPCS, DYNAMIC_DURATION = 5, 70, 60.0
# the scripts drawn for DYNAMIC_DURATION then drive on to this: a plan among 50 cars takes up to
# about 65 s, and cars that stop for good at 60 s block the aisles (the sweep then measured blockades)
DYNAMIC_EXTENDED_DURATION = 150.0
# like the authors' obstacle, the one-NPC car keeps its heading and changes only its speed
ONE_NPC_STYLE = gen.NPCStyle(min_speed=0.0, max_speed=2.0, steer=0.0, candidates=8, fallback=0.0,
                              backtracks=0, lookahead=0.0)
ONE_NPC_DURATION = 15.0


NO_RECTS = np.zeros((0, 4, 2))  # no extra rectangles (read-only: it is a shared default)
NO_RECTS.setflags(write=False)


def _free(state, size, box_c, others=NO_RECTS) -> bool:
    car = footprint(state, SHAPE)
    return bool(inside_map(car, size) and not hits_any(car[None], box_c)[0] and not hits_any(car[None], others)[0])


def repair(state: np.ndarray, size, box_c, others=NO_RECTS, reach: float = 3.0) -> np.ndarray | None:
    """The free pose nearest to ``state`` with the same heading, moved by at most ``reach`` metres
    (rings of 0.1 m, 32 directions), or None. ``others`` are extra rectangles to keep off."""
    if _free(state, size, box_c, others):
        return state
    for r in np.arange(0.1, reach + 1e-9, 0.1):
        for a in np.linspace(0, 2 * math.pi, 32, endpoint=False):
            s = state.copy()
            s[:2] += np.round(r * np.array([math.cos(a), math.sin(a)]), 3)
            if _free(s, size, box_c, others):
                return s
    return None


def big_map(index: int, reference: Path) -> Scene:
    """Map ``index + 1`` with its 20 evaluation tasks (``static_experiments_map{index}``)."""
    folder = reference / "maps" / f"static_experiments_map{index}"
    boxes = read_authors_boxes(folder / "obstacles.txt")
    tasks = [Task(s, g) for s, g, _ in read_authors_tasks(folder / "tasks.txt", SHAPE)]
    meta = {"source": f"authors' published task files: maps/static_experiments_map{index}",
            "paper_name": f"Map{index + 1}", "pose_reading": "body centre"}
    return Scene(f"map{index + 1}", BIG, boxes, tasks, 10, meta)


def fragment(k: int, reference: Path) -> list[Scene]:
    """The four task sets of fragment ``k``: train, val, dyn-train, dyn-val."""
    maps = reference / "maps"
    boxes = read_authors_boxes(maps / f"obstacle_map{k}.txt")
    box_c = corners_of(boxes)
    scenes = []
    for split in ("train", "val", "dyn_train", "dyn_val"):
        rng = np.random.default_rng([k, ("train", "val", "dyn_train", "dyn_val").index(split)])
        raw = read_authors_tasks(maps / f"{split}_map{k}.txt", SHAPE)
        tasks, repaired, dropped = [], [], []
        npc_stats = {"kept": 0, "moved": 0, "replaced": 0, "full_duration": 0}
        for i, (start, goal, obstacle) in enumerate(raw):
            fixed = [repair(p, FRAGMENT, box_c) for p in (start, goal)]
            if fixed[0] is None or fixed[1] is None:
                dropped.append(i)
                continue
            if any(f is not p for f, p in zip(fixed, (start, goal))):
                repaired.append(i)
            start, goal = fixed
            npcs = ()
            if obstacle is not None:
                npcs = (_authors_npc(rng, Task(start, goal), obstacle, boxes, box_c, npc_stats),)
            tasks.append(Task(start, goal, npcs))
        meta = {"source": f"authors' published task files: maps/{split}_map{k}.txt, maps/obstacle_map{k}.txt",
                "pose_reading": "body centre", "authors_tasks": len(raw),
                "repaired": {"count": len(repaired), "tasks": repaired,
                             "how": "start/goal moved to the nearest free pose (same heading, <= 3 m)"},
                "dropped": {"count": len(dropped), "tasks": dropped}}
        if split.startswith("dyn"):
            meta.update(npc_generator="scenarios.build._authors_npc + scenarios.generators.npc_script",
                        npc_seed=[k, ("train", "val", "dyn_train", "dyn_val").index(split)], npc=npc_stats,
                        npc_duration_s=ONE_NPC_DURATION)
        name = f"fragment{k}-" + split.replace("_", "-")
        scenes.append(Scene(name, FRAGMENT, boxes, tasks, 10, meta))
    return scenes


def _authors_npc(rng, task: Task, obstacle: np.ndarray, boxes, box_c, stats: dict) -> NPCScript:
    """The authors' moving obstacle (moved to the nearest free pose off the boxes and the
    robot if needed, else replaced by an adversarial NPC, else by a random one) with a
    generated script."""
    robots = car_rect(np.stack([task.start, task.goal]), 0.5, SHAPE)
    s = repair(np.round(obstacle, 3), FRAGMENT, box_c, robots)
    if s is not None:   # it must at least be able to stop where it is
        tail = gen.rollout(s, np.array([[-5.0, 0.0]]), 10)[None, 1:]
        if not gen._clear(tail, FRAGMENT, box_c, SHAPE, robots, robots, np.ones(10, bool))[0]:
            s = None
    if s is None:
        stats["replaced"] += 1
        try:
            npc = gen.adversarial_npc(rng, task, FRAGMENT, boxes, duration=ONE_NPC_DURATION, style=ONE_NPC_STYLE)
            stats["full_duration"] += 1
        except RuntimeError:   # no room for a crossing car: a random one instead
            (npc,), info = gen.place_npcs(rng, 1, FRAGMENT, boxes, [task.start, task.goal], ONE_NPC_DURATION,
                                          ONE_NPC_STYLE, clearance=0.5)
            stats["full_duration"] += info["npcs_full_duration"]
        return npc
    stats["kept" if s is obstacle or np.array_equal(s, np.round(obstacle, 3)) else "moved"] += 1
    controls, full = gen.npc_script(rng, s, FRAGMENT, box_c, ONE_NPC_DURATION, ONE_NPC_STYLE,
                                    rest_forbidden=robots, early_forbidden=robots)
    stats["full_duration"] += full
    return NPCScript(s, controls)


def dynamic_map(name: str, reference: Path, placed: list[tuple[list[NPCScript], dict]] | None = None) -> Scene:
    """Map2 or Map3 with the authors' two start-goal pairs and 5 sets of 70 NPCs each: placed
    with scripts of DYNAMIC_DURATION (``placed``: those sets and their counts, as
    ``gen.place_npcs`` gave them, when they are at hand), then driven on to
    DYNAMIC_EXTENDED_DURATION.

    ``scenarios.load("map2-dyn-30")`` keeps the first 30 NPCs of every set: the sets are
    nested, so a scene with more NPCs holds the NPCs of every smaller one.
    """
    base = big_map(int(name[-1]) - 1, reference)
    pairs = [(np.array([*gen.rear_axle_pose(np.array(s), SHAPE), 0, 0]),
              np.array([*gen.rear_axle_pose(np.array(g), SHAPE), 0, 0])) for s, g in DYNAMIC_PAIRS[name]]
    robot_poses = [p for pair in pairs for p in pair]
    tasks, stats = [], []
    for j in range(DYNAMIC_SETS):
        seed = [int(name[-1]), j]
        if placed is None:
            npcs, info = gen.place_npcs(np.random.default_rng(seed), DYNAMIC_MAX_NPCS, BIG, base.boxes, robot_poses,
                                        duration=DYNAMIC_DURATION)
        else:
            npcs, info = placed[j]
        longer = [*seed, int(DYNAMIC_EXTENDED_DURATION)]
        npcs, more = gen.extend_npcs(np.random.default_rng(longer), npcs, BIG, base.boxes, robot_poses,
                                     DYNAMIC_EXTENDED_DURATION)
        stats.append({"set": j, "seed": seed, **info, "extended": {"seed": longer, **more}})
        tasks += [Task(start, goal, tuple(npcs)) for start, goal in pairs]
    meta = {"source": "start-goal pairs of the authors' dynamic experiments (reference README), "
                      "boxes from maps/static_experiments_map" + str(int(name[-1]) - 1),
            "pose_reading": "body centre",
            "npc_generator": "scenarios.generators.place_npcs, then scenarios.generators.extend_npcs",
            "npc_duration_s": DYNAMIC_EXTENDED_DURATION,
            "npc_extension": f"scripts drawn for {DYNAMIC_DURATION:g} s (the scenes' before 2026-12-16), then "
                             f"driven on to {DYNAMIC_EXTENDED_DURATION:g} s; a car with no way on had its last "
                             "rows drawn again (npcs_with_rows_redrawn)",
            "npc_sets": stats,
            "task_order": "set 0 pair 0, set 0 pair 1, set 1 pair 0, ..."}
    return Scene(f"{name}-dyn", BIG, base.boxes, tuple(tasks), 10, meta)


# 40 x 40 m windows of Map2 and Map3 (never seen in training) for the static-stage policy's
# generalisation report: 6 per map, 20 tasks each drawn by the static stage's sampler
WINDOW_ORIGINS = ((0.0, 0.0), (30.0, 0.0), (60.0, 0.0), (0.0, 20.0), (30.0, 20.0), (60.0, 20.0))
WINDOW_TASKS = 20


def window(big: Scene, k: int) -> Scene:
    """Window ``k`` of an evaluation map: its boxes clipped to the 40 x 40 m square, shifted to
    the window's frame, with seeded static-stage tasks (the sampler does not prove them solvable)."""
    x0, y0 = WINDOW_ORIGINS[k]
    w, h = FRAGMENT
    boxes = []
    for b in big.boxes:
        if abs(math.sin(2 * b.theta)) > 1e-9:
            raise ValueError(f"{big.name}: window() clips axis-aligned boxes only, got theta = {b.theta}")
        half_x, half_y = (b.length / 2, b.width / 2) if abs(math.cos(b.theta)) > 0.5 else (b.width / 2, b.length / 2)
        lo_x, hi_x = max(b.x - half_x, x0), min(b.x + half_x, x0 + w)
        lo_y, hi_y = max(b.y - half_y, y0), min(b.y + half_y, y0 + h)
        if hi_x - lo_x > 0.1 and hi_y - lo_y > 0.1:
            boxes.append(Box((lo_x + hi_x) / 2 - x0, (lo_y + hi_y) / 2 - y0, 0.0, hi_x - lo_x, hi_y - lo_y))
    rng = np.random.default_rng([int(big.name[-1]), k])
    tasks = tuple(gen.sample_static_task(rng, boxes, FRAGMENT) for _ in range(WINDOW_TASKS))
    meta = {"source": f"{big.name}, the 40 x 40 m window with origin ({x0:g}, {y0:g}); tasks by "
                      "scenarios.generators.sample_static_task", "seed": [int(big.name[-1]), k],
            "solvable": "not checked (the authors checked theirs with RRT-ES)"}
    return Scene(f"{big.name}-window{k}", FRAGMENT, tuple(boxes), tasks, 10, meta)


# training traffic like the evaluation maps': each one-NPC task of a fragment, plus extra cars from
# the dynamic maps' generator (turning, stopping, crossing). "traffic": 0-10 extra cars; "dense":
# 5-30, about as many as a 40 x 40 m window of Map2 or Map3 holds at 50-70 cars
TRAFFIC_DURATION = 32.0  # s: longer than an episode (300 steps)
TRAFFIC_NPCS = {"traffic": (0, 10), "dense": (5, 30)}
# tasks per split; dense ones take the generator about 10 s each (a car's script is checked
# against the boxes step by step), so their sets are half as long
TRAFFIC_TASKS = {"traffic": {"train": 40, "val": 10}, "dense": {"train": 20, "val": 5}}
TRAFFIC_SEED_TAG = {"traffic": 7, "dense": 8}


def traffic(k: int, kind: str = "traffic") -> list[Scene]:
    """Fragment ``k``'s traffic task sets of ``kind`` ("traffic" or "dense"): its first one-NPC
    tasks (start, goal and adversarial car), each with a seeded number of extra cars drawn from
    ``TRAFFIC_NPCS[kind]``."""
    low, high = TRAFFIC_NPCS[kind]
    scenes = []
    for split, n_tasks in TRAFFIC_TASKS[kind].items():
        source = read(DATA / f"fragment{k}-dyn-{split}.json.gz") if split == "train" else \
            read(DATA / f"fragment{k}-dyn-{split}.json")
        seed = [k, list(TRAFFIC_TASKS[kind]).index(split), TRAFFIC_SEED_TAG[kind]]
        rng = np.random.default_rng(seed)
        tasks, counts = [], []
        for task in source.tasks[:n_tasks]:
            count = int(rng.integers(low, high + 1))
            # the one-NPC car's start is kept clear like the robot's (NPC starts may not overlap)
            keep_clear = [task.start, task.goal] + [npc.state for npc in task.npcs]
            extra, _ = gen.place_npcs(rng, count, source.size, source.boxes, keep_clear,
                                      duration=TRAFFIC_DURATION, placements=1)
            tasks.append(Task(task.start, task.goal, task.npcs + tuple(extra)))
            counts.append(count)
        meta = {"source": f"the first {n_tasks} tasks of fragment{k}-dyn-{split} (start, goal, one-NPC car)",
                "npc_generator": "scenarios.generators.place_npcs (the dynamic maps' generator), placements=1: "
                                 "a car whose script ends early stops there",
                "npc_seed": seed, "extra_npcs": counts, "npc_duration_s": TRAFFIC_DURATION}
        scenes.append(Scene(f"fragment{k}-{kind}-{split}", source.size, source.boxes, tuple(tasks), 10, meta))
    return scenes


def _job(args) -> list[str]:
    kind, arg, reference = args
    scenes = {"big": lambda: [big_map(arg, reference)], "fragment": lambda: fragment(arg, reference),
              "dynamic": lambda: [dynamic_map(arg, reference)], "traffic": lambda: traffic(arg),
              "dense": lambda: traffic(arg, "dense"),
              "window": lambda: [window(read(DATA / f"{arg}.json"), k) for k in range(len(WINDOW_ORIGINS))],
              "lots": lambda: [lots.lot_stalls()]}[kind]()
    out = []
    for scene in scenes:
        check_scene(scene)
        big = sum(len(t.npcs) for t in scene.tasks) > 50
        path = DATA / (scene.name + (".json.gz" if big else ".json"))
        write(scene, path)
        out.append(path.name)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reference", type=Path, help="folder of the authors' files (with maps/); "
                                                         "not needed with --only lots")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--only", choices=["big", "fragment", "dynamic", "window", "traffic", "dense", "lots"],
                        default=None)
    parser.add_argument("--fragments", default=None,
                        help="comma-separated fragment indices: build only these of the per-fragment sets")
    args = parser.parse_args()
    if args.reference is None and args.only != "lots":
        parser.error("--reference is required (unless --only lots)")
    DATA.mkdir(exist_ok=True)
    jobs = [("dynamic", "map2", args.reference), ("dynamic", "map3", args.reference)]
    jobs += [("big", i, args.reference) for i in range(3)]
    jobs += [("fragment", k, args.reference) for k in range(12)]
    jobs += [("window", m, args.reference) for m in ("map2", "map3")]  # after "big": they read its files
    jobs += [("traffic", k, args.reference) for k in range(12)]  # after "fragment": they read its files
    jobs += [("dense", k, args.reference) for k in range(12)]
    jobs += [("lots", None, None)]
    jobs = [j for j in jobs if args.only in (None, j[0])]
    if args.fragments is not None:
        chosen = {int(k) for k in args.fragments.split(",")}
        jobs = [j for j in jobs if j[0] not in ("fragment", "traffic", "dense") or j[1] in chosen]
    with Pool(args.jobs) as pool:
        for names in pool.imap_unordered(_job, jobs):
            print(" ".join(names), flush=True)


if __name__ == "__main__":
    main()
