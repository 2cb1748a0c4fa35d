"""The planner-query task sets: what POLAMP-RRT and POLAMP-A* ask of RL-Steer, as scenes.

    python benchmarks/planner_queries.py build       # plan, log, sample, write scenarios/data/*queries*
    python benchmarks/planner_queries.py evaluate    # the static-stage policy on them, by kind

``build`` plans every source task with POLAMP-RRT (seeds 0, 1, 2) and POLAMP-A* (once; it is
deterministic) through ``planners.querylog.QueryLog`` and the shipped static-stage policy (the
planners' default), sample-limited with no time limit, so the logs and the files are the same on
every rerun. Each source scene's log is cached under ``--cache`` (one .npz per scene, keyed by
the settings and the checkpoint's hash), so a rerun or an interrupted build only plans what is
missing.

From each scene's log (duplicates removed: the first goal attempt from the root is the same in
every run) it draws a balanced set: half reached and half failed (collision, timeout or horizon;
over-weighted against the log where goal attempts fail more, as the planners' trouble lies
there), and within each outcome half extensions and half goal attempts; a cell with too few
valid queries gives its share to the other kind of the same outcome (goal attempts that reach
are rare), then to the other outcome. Inside a cell the draw spreads over the source
tasks (weight 1 / queries of that task in the cell). A drawn query becomes a task (start =
the tree state it was steered from, in motion; goal = its target) only if the start and the
target leave the car free (the simulation core's check and ``scenarios.io``'s), the start is not
already within the training tolerance of the target, the pymunk env accepts it, and a
forward-only path reaches the target (``planners.lattice.forward_path_exists``); the others are
dropped, counted by reason in the scene's ``meta["dropped"]``, and the draw goes on.

Sets (Map2 and Map3 stay out of training; their windows give the validation set):

* ``map1-queries-train`` (1200 tasks, Map1's 20 tasks planned) and ``fragmentK-queries-train``
  (150 tasks each, K = 0..11, from 50 of each fragment's 100 training tasks, drawn with a seed,
  and up to 10 generated tasks beyond D, see ``long_tasks``);
* ``map2-windowK-queries-val``, ``map3-windowK-queries-val`` (20 tasks each, K = 0..5, from
  all 20 tasks of each window and up to 10 generated ones): the "planner queries" validation
  set, 240 tasks.

``evaluate`` runs ``agents.evaluate.evaluate`` on the sets cut by kind, at 0.3 m / 10 deg,
0.5 m / 10 deg and 1 m / 20 deg (300 steps), and "as asked" (extensions 1 m / 20 deg in 80
steps, goal attempts 0.5 m / 10 deg in 300: the planners' own tests, which give back the
logged outcomes), and writes ``benchmarks/results/planner_queries.json``.

Per task, ``meta["queries"]`` keeps where it came from (kind, logged outcome, planner, seed,
source task, start step, rollout length).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import time
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import scenarios
from planners import Problem, plan, policy_net
from planners.lattice import forward_path_exists
from planners.querylog import KINDS, QueryLog
from planners.steer import OUTCOMES
from scenarios import tolerance
from scenarios.io import task_problems
from scenarios.scene import Scene, Task

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "scenarios" / "data"
RESULTS = ROOT / "benchmarks" / "results" / "planner_queries.json"
CACHE = ROOT / "runs" / "planner-queries"
SEED = 2023
RRT_SEEDS = (0, 1, 2)
RUNS = [("rrt", s) for s in RRT_SEEDS] + [("astar", 0)]
PLANNERS = ("rrt", "astar")
TRAIN_TOLERANCE = tolerance.TRAIN_TOLERANCE.pair
CELLS = [(kind, ok) for kind in KINDS for ok in (True, False)]  # (kind, reached?)


@dataclass(frozen=True)
class QuerySet:
    name: str          # the scene written
    source: str        # the scene planned
    size: int          # tasks drawn
    n_tasks: int | None = None  # plan a seeded sample of this many of the source's tasks (None: all)
    n_long: int = 0    # and this many generated tasks beyond D, with a forward path (see ``long_tasks``)
    split: str = "train"

    @property
    def path(self) -> Path:
        return DATA / f"{self.name}.json"  # plain: gzip would stamp the time, and a rerun must give the same bytes


SETS = ([QuerySet("map1-queries-train", "map1", 1200)]
        + [QuerySet(f"fragment{k}-queries-train", f"fragment{k}-train", 150, n_tasks=50, n_long=10) for k in range(12)]
        + [QuerySet(f"map{m}-window{k}-queries-val", f"map{m}-window{k}", 20, n_long=10, split="val")
           for m in (2, 3) for k in range(6)])


def checkpoint() -> tuple[str, str]:
    from agents.policy import STATIC

    return str(Path(STATIC).relative_to(ROOT)), hashlib.sha256(Path(STATIC).read_bytes()).hexdigest()


def source_tasks(qs: QuerySet, scene: Scene) -> list[int]:
    if qs.n_tasks is None or qs.n_tasks >= len(scene.tasks):
        return list(range(len(scene.tasks)))
    rng = np.random.default_rng([SEED, zlib.crc32(qs.source.encode())])
    return sorted(int(i) for i in rng.choice(len(scene.tasks), qs.n_tasks, replace=False))


LONG = {"min_distance": 25.0, "max_distance": 50.0, "max_heading_difference": math.pi, "max_bearing": math.pi,
        "margin": 1.0}


def long_tasks(qs: QuerySet, scene: Scene) -> list[Task]:
    """Up to ``qs.n_long`` tasks at rest, 25-50 m apart with any heading and bearing (so beyond D
    or out of the goal cone), drawn with a seed by ``scenarios.generators.sample_static_task``
    (at most 20 tries per task) and kept only with a forward path. The fragments' and windows'
    own tasks (15-30 m, the goal ahead) are mostly solved by the first goal attempt from the
    start, and where they are not the goal mostly has no forward path; these tasks make the
    planners grow a tree and attempt the goal from its states in motion, as on the maps."""
    from scenarios.generators import sample_static_task

    rng = np.random.default_rng([SEED, zlib.crc32(qs.source.encode()), 1])
    bare = Scene(scene.name, scene.size, scene.boxes, (), scene.control_period)
    out: list[Task] = []
    for _ in range(20 * qs.n_long):
        if len(out) == qs.n_long:
            break
        t = sample_static_task(rng, scene.boxes, scene.size, **LONG)
        if forward_path_exists(Problem(bare, t.start, t.goal, horizon=1.0))[0]:
            out.append(t)
    return out


def planned_tasks(qs: QuerySet, scene: Scene) -> list[tuple[int, Task]]:
    """(index, task): the chosen own tasks, then the long ones numbered on from the scene's count."""
    own = [(i, scene.tasks[i]) for i in source_tasks(qs, scene)]
    return own + [(len(scene.tasks) + j, t) for j, t in enumerate(long_tasks(qs, scene))]


# ------------------------------------------------------------------ logging
def log_scene(qs: QuerySet, net, cache: Path | None) -> dict[str, np.ndarray]:
    """Every steer query of every run on ``qs.source``'s chosen tasks, as columns (the log's
    and ``planner``, ``seed``, ``task``, ``solved``: which run asked it and whether it planned)."""
    scene = scenarios.load(qs.source)
    planned = planned_tasks(qs, scene)
    tasks = [i for i, _ in planned]
    signature = json.dumps({"runs": RUNS, "tasks": tasks, "long": [np.concatenate([t.start, t.goal]).tolist()
                                                                   for i, t in planned if i >= len(scene.tasks)],
                            "checkpoint": checkpoint()[1], "settings": "default, time_limit None"})
    path = None if cache is None else cache / f"{qs.source}.npz"
    if path is not None and path.exists():
        with np.load(path) as data:
            if str(data["signature"]) == signature:
                return {k: data[k] for k in data.files if k != "signature"}
    parts, started = [], time.perf_counter()
    for task, t in planned:
        problem = Problem(scene, t.start, t.goal)
        for planner, seed in RUNS:
            log = QueryLog.for_problem(problem, net)
            result = plan(problem, planner, steer=log, seed=seed, time_limit=None)
            table = log.table()
            n = len(table["kind"])
            table.update(planner=np.full(n, PLANNERS.index(planner)), seed=np.full(n, seed),
                         task=np.full(n, task), solved=np.full(n, result.success))
            parts.append(table)
    out = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    print(f"  {qs.source}: {len(tasks)} tasks x {len(RUNS)} runs, {len(out['kind'])} queries, "
          f"{time.perf_counter() - started:.0f} s", flush=True)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, signature=np.array(signature), **out)
    return out


def unique(log: dict[str, np.ndarray]) -> np.ndarray:
    """Indices of the first occurrence of each (start, start step, target) in log order."""
    keys = np.column_stack([np.round(log["start"], 9), log["first_step"], np.round(log["target"], 9)])
    _, first = np.unique(keys, axis=0, return_index=True)
    return np.sort(first)


# ------------------------------------------------------------------ sampling
def split(n: int, cap_a: int, cap_b: int) -> tuple[int, int]:
    """``n`` shared half and half (the odd one to ``a``), a side short of its cap giving the rest
    to the other."""
    a = min(n - n // 2, cap_a)
    b = min(n - a, cap_b)
    a = min(n - b, cap_a)
    return a, b


def quotas(n: int, caps: dict) -> dict:
    """Tasks per cell: half reached and half failed (the odd one failed), then within each outcome
    half extensions and half goal attempts; a short cell gives its share to the other kind of the
    same outcome first (goal attempts that reach are rare), then to the other outcome."""
    reached = [caps[(k, True)] for k in KINDS]
    failed = [caps[(k, False)] for k in KINDS]
    n_failed, n_reached = split(n, sum(failed), sum(reached))
    out = {}
    for ok, total, cap in ((True, n_reached, reached), (False, n_failed, failed)):
        ext, goal = split(total, cap[0], cap[1])
        out[("extension", ok)], out[("goal", ok)] = ext, goal
    return out


class Checker:
    """Is a query a valid task of ``scene``? ``why(start, target)`` is None or the reason not."""

    REASONS = ("start in collision", "target in collision", "fails the scene check", "already at the target",
               "refused by the env", "goal attempt on a task with no forward path", "no forward path")

    def __init__(self, scene: Scene) -> None:
        import gymnasium as gym

        import polamp_env  # noqa: F401

        self.scene = Scene(scene.name, scene.size, scene.boxes, (), scene.control_period)
        self.base = Problem(self.scene, scene.tasks[0].start, scene.tasks[0].goal, horizon=1.0)
        self.env = gym.make("polamp-parking-v0", config={"scene": scene.name})
        self.env.reset(seed=0)
        self._feasible: dict[int, bool] = {}

    def task_feasible(self, index: int, task: Task) -> bool:
        """A forward path from the source task's start to its goal (once per task)."""
        if index not in self._feasible:
            self._feasible[index] = forward_path_exists(Problem(self.scene, task.start, task.goal, horizon=1.0))[0]
        return self._feasible[index]

    def why(self, start: np.ndarray, target: np.ndarray, goal_of: tuple[int, Task] | None = None) -> str | None:
        """``goal_of``: the source task (index, task) of a goal attempt. Its goal has no forward
        path from a tree state if it has none from the task's start (the tree grew forwards from
        there), so such an attempt is dropped without a search of its own."""
        if self.base.pose_problem(start):
            return "start in collision"
        if self.base.pose_problem(target):
            return "target in collision"
        if task_problems(Scene("q", self.scene.size, self.scene.boxes, (Task(start, target),)), 0):
            return "fails the scene check"
        d = math.hypot(*(target[:2] - start[:2]))
        dh = abs(math.remainder(target[2] - start[2], 2 * math.pi))
        if d <= TRAIN_TOLERANCE[0] and dh <= TRAIN_TOLERANCE[1]:
            return "already at the target"
        if goal_of is not None and not self.task_feasible(*goal_of):
            return "goal attempt on a task with no forward path"
        try:
            self.env.reset(options={"config": {"start": start.tolist(), "goal": target.tolist()}})
        except ValueError:
            return "refused by the env"
        if not forward_path_exists(Problem(self.scene, start, target, horizon=1.0))[0]:
            return "no forward path"
        return None


def draw(qs: QuerySet, log: dict[str, np.ndarray], scene: Scene, planned: dict[int, Task]) -> tuple[list[int], dict]:
    """Log rows to keep (at most ``qs.size``) and the sampling record for the meta."""
    rows = unique(log)
    failed = log["outcome"][rows] != OUTCOMES.index("reached")
    kind = log["kind"][rows]
    order, caps = {}, {}
    for c, (k, ok) in enumerate(CELLS):
        mine = rows[(kind == KINDS.index(k)) & (failed != ok)]
        # spread over source tasks: weight 1 / (this task's queries in the cell), Efraimidis-Spirakis keys
        _, inverse, counts = np.unique(log["task"][mine], return_inverse=True, return_counts=True)
        rng = np.random.default_rng([SEED, zlib.crc32(qs.name.encode()), c])
        keys = np.log(rng.random(len(mine))) * counts[inverse]
        order[(k, ok)] = list(mine[np.argsort(-keys, kind="stable")])
        caps[(k, ok)] = len(mine)
    checker = Checker(scene)
    kept = {cell: [] for cell in CELLS}
    walked = {cell: 0 for cell in CELLS}
    dropped = {r: 0 for r in Checker.REASONS}
    while True:
        want = quotas(qs.size, caps)
        short = False
        for cell in CELLS:
            while len(kept[cell]) < want[cell] and walked[cell] < len(order[cell]):
                row = order[cell][walked[cell]]
                walked[cell] += 1
                task = int(log["task"][row])
                goal_of = (task, planned[task]) if cell[0] == "goal" else None
                why = checker.why(log["start"][row], log["target"][row], goal_of)
                if why is None:
                    kept[cell].append(row)
                else:
                    dropped[why] += 1
            if len(kept[cell]) < want[cell]:  # the cell ran dry: it holds no more than it kept
                caps[cell], short = len(kept[cell]), True
        if not short:
            break
    kept = {cell: kept[cell][:want[cell]] for cell in CELLS}
    label = {cell: f"{cell[0]} {'reached' if cell[1] else 'failed'}" for cell in CELLS}
    pool = {label[c]: len(order[c]) for c in CELLS}
    record = {
        "logged": {"queries": int(len(log["kind"])), "unique": int(len(rows)), "unique_by_cell": pool,
                   "by_kind_outcome": {k: {o: int(((log["kind"][rows] == i) & (log["outcome"][rows] == j)).sum())
                                           for j, o in enumerate(OUTCOMES)} for i, k in enumerate(KINDS)}},
        "kept_by_cell": {label[c]: len(kept[c]) for c in CELLS},
        "dropped": {"examined": int(sum(walked.values())), "count": int(sum(dropped.values())),
                    "reasons": {r: n for r, n in dropped.items() if n}},
        "source_tasks_without_forward_path": [i for i in sorted(planned) if not checker.task_feasible(i, planned[i])],
    }
    return sorted(r for cell in CELLS for r in kept[cell]), record


def build_set(qs: QuerySet, net, cache: Path | None) -> Scene:
    source = scenarios.load(qs.source)
    log = log_scene(qs, net, cache)
    planned = planned_tasks(qs, source)
    rows, record = draw(qs, log, source, dict(planned))
    tasks = tuple(Task(log["start"][r], log["target"][r]) for r in rows)
    ckpt, sha = checkpoint()
    meta = {
        "source": (f"RL-Steer queries logged (planners.querylog.QueryLog) while POLAMP-RRT and POLAMP-A* planned "
                   f"{qs.source}'s tasks; start = the tree state steered from (in motion), goal = its target"),
        "built_by": "python benchmarks/planner_queries.py build",
        "split": qs.split,
        "from_scene": qs.source,
        "from_tasks": source_tasks(qs, source),
        "long_tasks": {"rule": ("scenarios.generators.sample_static_task with " + json.dumps(LONG)
                                + ", kept with a forward path; numbered on from the source's task count"),
                       "seed": [SEED, zlib.crc32(qs.source.encode()), 1],
                       "tasks": [[t.start.tolist(), t.goal.tolist()] for i, t in planned if i >= len(source.tasks)]},
        "planners": {"rrt": {"seeds": list(RRT_SEEDS)}, "astar": {"seeds": [0]}},
        "planner_settings": "the planners' defaults (planners.plan), time_limit None: sample-limited, deterministic",
        "checkpoint": ckpt, "checkpoint_sha256": sha,
        "sampling": {"rule": ("unique queries; half reached, half failed (collision/timeout/horizon); within an "
                              "outcome half extensions, half goal attempts; a short cell gives its share to the other "
                              "kind of its outcome, then to the other outcome; inside a cell weighted 1 / (queries of "
                              "the same source task in the cell); drawn queries that fail a check are dropped and "
                              "the draw goes on"),
                     "seed": [SEED, zlib.crc32(qs.name.encode())], "size": qs.size},
        **record,
        "queries": {
            "kind": [KINDS[log["kind"][r]] for r in rows],
            "outcome": [OUTCOMES[log["outcome"][r]] for r in rows],
            "planner": [PLANNERS[log["planner"][r]] for r in rows],
            "seed": [int(log["seed"][r]) for r in rows],
            "source_task": [int(log["task"][r]) for r in rows],
            "first_step": [int(log["first_step"][r]) for r in rows],
            "steps": [int(log["steps"][r]) for r in rows],
        },
    }
    scene = Scene(qs.name, source.size, source.boxes, tasks, source.control_period, meta)
    scenarios.io.check_scene(scene)
    return scene


def build(args: argparse.Namespace) -> int:
    net = policy_net(None)
    chosen = [qs for qs in SETS if not args.only or qs.name in args.only]
    for qs in chosen:
        scene = build_set(qs, net, None if args.no_cache else args.cache)
        scenarios.write(scene, qs.path)
        scenarios.read(qs.path)  # reads back and passes check_scene
        m = scene.meta
        print(f"{qs.name}: {len(scene.tasks)} tasks {m['kept_by_cell']}, dropped {m['dropped']['count']} of "
              f"{m['dropped']['examined']} examined {m['dropped']['reasons']} -> {qs.path.relative_to(ROOT)}",
              flush=True)
    return 0


# ------------------------------------------------------------------ evaluation
GROUPS = {"planner queries (val)": [qs.name for qs in SETS if qs.split == "val"],
          "map1-queries-train": ["map1-queries-train"],
          "fragment queries (train)": [f"fragment{k}-queries-train" for k in range(12)]}
TOLERANCES = ((0.3, 10.0), (0.5, 10.0), (1.0, 20.0))


def by_kind(names: list[str]) -> dict[str, list[Scene]]:
    """The sets cut into their extensions and their goal attempts (scenes in memory)."""
    out: dict[str, list[Scene]] = {k: [] for k in KINDS}
    for name in names:
        scene = scenarios.load(name)
        kinds = scene.meta["queries"]["kind"]
        for k in KINDS:
            tasks = tuple(t for t, kk in zip(scene.tasks, kinds) if kk == k)
            if tasks:
                out[k].append(Scene(f"{name}-{k}", scene.size, scene.boxes, tasks, scene.control_period))
    return out


def evaluate_sets(args: argparse.Namespace) -> int:
    import polamp_env.config as env_config
    from agents.evaluate import evaluate, sb3_policy
    from agents.policy import load_policy

    c = env_config.default_config()
    policy = sb3_policy(load_policy(args.checkpoint, *env_config.spaces(c)))
    rows = []
    for group, names in GROUPS.items():
        parts = by_kind(names)
        n = {k: sum(len(s.tasks) for s in parts[k]) for k in KINDS}
        cells = {}
        for d, h in TOLERANCES:
            config = {"goal_tolerance": {"distance": d, "heading": math.radians(h)}, "max_steps": 300}
            sr = {k: evaluate(policy, parts[k], config).success_rate for k in KINDS if n[k]}
            sr["all"] = sum(sr[k] * n[k] for k in sr) / sum(n.values())
            cells[f"{d:g} m / {h:g} deg"] = sr
        # as the planners ask: extensions 1 m / 20 deg in 80 steps, goal attempts 0.5 m / 10 deg in 300
        asked = {}
        for k, (d, h, steps) in {"extension": (1.0, 20.0, 80), "goal": (0.5, 10.0, 300)}.items():
            if n[k]:
                config = {"goal_tolerance": {"distance": d, "heading": math.radians(h)}, "max_steps": steps}
                asked[k] = evaluate(policy, parts[k], config).success_rate
        asked["all"] = sum(asked[k] * n[k] for k in asked) / sum(n.values())
        cells["as asked"] = asked
        rows.append({"group": group, "scenes": names, "tasks": n, "success": cells})
        print(json.dumps(rows[-1]["success"]), flush=True)
    RESULTS.write_text(json.dumps({"checkpoint": str(args.checkpoint), "rows": rows}, indent=1) + "\n")
    print(table(rows))
    return 0


def table(rows: list[dict]) -> str:
    heads = [f"{d:g} m / {h:g} deg" for d, h in TOLERANCES] + ["as asked"]
    lines = ["| task set | tasks (ext + goal) | " + " | ".join(f"{h}: all / ext / goal" for h in heads) + " |",
             "|---|---:|" + "---:|" * len(heads)]
    for r in rows:
        n = r["tasks"]
        cells = []
        for h in heads:
            sr = r["success"][h]
            cells.append(" / ".join(f"{100 * sr[k]:.1f}" if k in sr else "-" for k in ("all", *KINDS)))
        lines.append(f"| {r['group']} | {sum(n.values())} ({n['extension']} + {n['goal']}) | " + " | ".join(cells)
                     + " |")
    return "\n".join(lines)


def main() -> int:
    from agents.policy import STATIC

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    b = sub.add_parser("build", help="plan, log, draw and write the query scenes")
    b.add_argument("--only", nargs="*", help="build only these sets (names of the scenes written)")
    b.add_argument("--cache", type=Path, default=CACHE, help="where each source scene's log is kept")
    b.add_argument("--no-cache", action="store_true", help="plan everything again, keep nothing")
    b.set_defaults(handler=build)
    e = sub.add_parser("evaluate", help="success of a checkpoint on the sets, by kind, at three tolerances")
    e.add_argument("--checkpoint", type=Path, default=STATIC, help="SB3 .zip (default: the static-stage policy)")
    e.set_defaults(handler=evaluate_sets)
    args = parser.parse_args()
    return args.handler(args)


if __name__ == "__main__":
    sys.exit(main())
