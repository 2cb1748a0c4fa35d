"""The planning sweeps' engine, which benchmarks/static_maps.py and dynamic_maps.py run: every
(planner, scene, task, seed) query once, appended to a JSON-lines file as it finishes, so a rerun
of the same command skips what is done and an interrupted sweep continues where it stopped.

Each row also records what made it (``MADE_KEYS``): the checkpoint (its file's sha256), the time
limit, the planner settings given with ``--settings``, the gear, the scene's version (``scene_sha``,
its shipped file's sha256) and the planner's settings in full (``planner_sha``: its defaults in the
code with the given settings over them); they are part of the resume key. One results file holds
the rows of one such setting: a rerun with another checkpoint or time limit, on another version of
a scene or after a default changed in the code is refused, rather than printing the old rows under
the new command's header (it names the file and suggests a --results path of its own).
"""

from __future__ import annotations

import argparse
import functools
import hashlib
import json
import os
import statistics
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import asdict, fields
from pathlib import Path

from tqdm.auto import tqdm

import scenarios
from planners import (
    PLANNERS,
    PlanningError,
    Query,
    plan,
    policy_net,
    prepare,
    settings_for,
)
from polamp.ray_backend import BACKENDS, RayMissing, completed, connect, require_ray

DEFAULT_TIME_LIMIT = 60.0
QUERY_KEYS = ("planner", "scene", "task", "seed")
# what made a row, in every row (a row planned with a stop policy also names it: "stop_checkpoint")
MADE_KEYS = ("checkpoint", "time_limit", "settings", "reverse", "scene_sha", "planner_sha")
# a planner's settings that are the query's or the sweep's, not the planner's (in the key already)
RUN_FIELDS = ("seed", "time_limit", "progress")


class ResultsError(ValueError):
    """A results file a sweep cannot resume: a line inside it is not a row, or its rows were
    made with other settings than this run's."""


def checkpoint_id(checkpoint: str | Path | None) -> str:
    """The first 16 hex digits of the checkpoint file's sha256 (None: the planners' default,
    ``agents.policy.PLANNERS_DEFAULT``). By content, not name: a retrained file under the old
    name is another checkpoint."""
    return hashlib.sha256(checkpoint_path(checkpoint).read_bytes()).hexdigest()[:16]


def checkpoint_path(checkpoint: str | Path | None) -> Path:
    """The checkpoint's file (None: the planners' default policy), with SB3's ``.zip`` added
    if the name lacks it, as SB3 adds it."""
    from agents.policy import PLANNERS_DEFAULT

    path = Path(PLANNERS_DEFAULT if checkpoint is None else checkpoint)
    if not path.exists() and path.with_suffix(".zip").exists():  # SB3 adds .zip, so may the user not
        path = path.with_suffix(".zip")
    if not path.is_file():
        raise ResultsError(f"no checkpoint at {path}")
    return path


@functools.cache
def scene_sha(scene: str) -> str:
    """The first 16 hex digits of the sha256 of the shipped file a scene name reads: a row made on
    another version of the scene (regenerated NPC scripts, say) is another row."""
    try:
        return hashlib.sha256(scenarios.source(scene).read_bytes()).hexdigest()[:16]
    except KeyError as exc:
        raise ResultsError(exc.args[0]) from None


def made_with(checkpoint: str | Path | None, time_limit: float, settings: dict | None = None,
              reverse: bool = False, stop_checkpoint: str | Path | None = None) -> dict:
    """The fields of a row that say what made it: they change the results, so they are in the key
    (``reverse``: the car may drive backwards, the env's ``reverse: True``; ``stop_checkpoint``:
    the stop policy's sha, only in rows planned with one)."""
    made = {"checkpoint": checkpoint_id(checkpoint), "time_limit": float(time_limit),
            "settings": dict(sorted((settings or {}).items())), "reverse": bool(reverse)}
    return made if stop_checkpoint is None else {**made, "stop_checkpoint": checkpoint_id(stop_checkpoint)}


def planner_sha(planner: str, settings: dict) -> str:
    """The first 16 hex digits of the sha256 of ``planner``'s settings in full as a sweep makes
    them (its defaults in the code, ``settings`` over them), less the query's seed and the
    sweep's time limit: a row made before a default changed is another setting's row."""
    full = {k: v for k, v in asdict(settings_for(planner, **settings)).items() if k not in RUN_FIELDS}
    return hashlib.sha256(json.dumps(full, sort_keys=True, default=str).encode()).hexdigest()[:16]


def made_by(row: dict) -> tuple:
    """What made ``row`` besides its query: the checkpoint (only for a planner that steers with
    a policy: a classical baseline's rows hold whichever default the sweep had, and stay valid
    when it changes), the time limit and the settings."""
    checkpoint = row["checkpoint"] if PLANNERS[row["planner"]].steers_with_policy else None
    stop = row.get("stop_checkpoint") if PLANNERS[row["planner"]].stops else None
    return checkpoint, row["time_limit"], json.dumps(row["settings"], sort_keys=True), row["reverse"], stop


def _key(row: dict) -> tuple:
    return tuple(row[k] for k in QUERY_KEYS) + (row["scene_sha"], row["planner_sha"]) + made_by(row)


def _describe(row: dict) -> str:
    settings = f", planner settings {json.dumps(row['settings'])}" if row["settings"] else ""
    gear = ", reverse gear" if row["reverse"] else ""
    stop = f", stop policy sha256 {row['stop_checkpoint']}" if row.get("stop_checkpoint") else ""
    return f"checkpoint sha256 {row['checkpoint']}{stop}, time limit {row['time_limit']:g} s{settings}{gear}"


def read_rows(path: Path) -> list[dict]:
    """The rows of a results file (a torn last line left out)."""
    return _load(path)[0]


def _load(path: Path) -> tuple[list[dict], int | None]:
    """The rows, and the byte offset of a torn last line (None if there is none). A sweep
    stopped mid-write leaves a torn last line: it is dropped with a warning (its query is
    planned again). A torn line elsewhere means the file was edited or mixed up: an error."""
    if not path.exists():
        return [], None
    lines = path.read_bytes().splitlines(keepends=True)
    last = max((i for i, line in enumerate(lines) if line.strip()), default=-1)
    rows, offset = [], 0
    for i, line in enumerate(lines):
        if line.strip():
            try:
                row = json.loads(line)
            except ValueError:
                if i < last:
                    raise ResultsError(f"{path}, line {i + 1}: not a JSON row, and not the last line (only a torn "
                                       "last line, from a sweep stopped mid-write, is dropped): mend or delete "
                                       "this line") from None
                print(f"warning: {path}, line {i + 1}: dropped a torn last line (a sweep stopped mid-write); "
                      "its query is planned again", file=sys.stderr)
                return rows, offset
            missing = [k for k in (*QUERY_KEYS, *MADE_KEYS) if not isinstance(row, dict) or k not in row]
            if missing:
                raise ResultsError(f"{path}, line {i + 1}: not a sweep row (a JSON object with "
                                   f"{', '.join(QUERY_KEYS + MADE_KEYS)}; it lacks {', '.join(missing)})")
            rows.append(row)
        offset += len(line)
    return rows, None


def run_sweep(queries: list[dict], results: Path, checkpoint: str | Path | None, time_limit: float,
              run: bool = True, shard: tuple[int, int] = (0, 1), settings: dict | None = None,
              backend: str = "local", ray_address: str | None = None, reverse: bool = False,
              stop_checkpoint: str | Path | None = None) -> list[dict]:
    """Each query: planner, scene, task, seed (plus any label keys). Returns the rows done
    (all of them unless ``run`` is False, which only reads what earlier runs wrote); refuses
    (ResultsError) a results file that holds rows made with another checkpoint, time limit,
    planner ``settings``, gear (``reverse``: the car may drive backwards) or stop policy
    (``stop_checkpoint``, handed to the planners that take one: ``PlannerSpec.stops``). ``backend`` "ray"
    plans each query as a Ray task (on a local instance, or the cluster at ``ray_address``); only
    that differs: the rows are written, keyed and resumed here alike, in the order they finish."""
    settings = dict(settings or {})
    if {"seed", "time_limit"} & set(settings):
        raise PlanningError("the sweep sets seed and time_limit itself; leave them out of the planner settings")
    given = _settings_per_planner(sorted({q["planner"] for q in queries}), settings, time_limit)
    made = made_with(checkpoint, time_limit, settings, reverse, stop_checkpoint)
    full = {p: planner_sha(p, given[p]) for p in given}
    queries = [{**q, "scene_sha": scene_sha(q["scene"]), "planner_sha": full[q["planner"]]} for q in queries]
    rows, torn = _load(results)
    stale = [r for r in rows if r["scene_sha"] != scene_sha(r["scene"])]
    if stale:
        raise ResultsError(
            f"{results} holds {len(stale)} row{'s' if len(stale) > 1 else ''} made on another version of "
            f"{', '.join(sorted({r['scene'] for r in stale})[:3])} (scene file sha256 {stale[0]['scene_sha']}, "
            f"shipped now: {scene_sha(stale[0]['scene'])}). One results file holds one version's rows: give this "
            f"run its own file (--results), or delete {results} to redo it.")
    # rows given other settings first: their planner_sha differs too, but not because a default changed
    others = [r for r in rows if made_by(r) != made_by({**made, "planner": r["planner"]})]
    if others:
        own = results.with_name(f"{results.stem}-{made['checkpoint'][:8]}-t{time_limit:g}{results.suffix}")
        raise ResultsError(
            f"{results} holds {len(others)} row{'s' if len(others) > 1 else ''} made with other settings "
            f"({_describe(others[0])}) than this run's ({_describe(made)}). One results file holds one setting's "
            f"rows, so that no table mixes them: give this run its own file (e.g. --results {own}), or delete "
            f"{results} to redo it.")
    changed = [r for r in rows if r["planner"] in full and r["planner_sha"] != full[r["planner"]]]
    if changed:
        raise ResultsError(
            f"{results} holds {len(changed)} row{'s' if len(changed) > 1 else ''} of "
            f"{', '.join(sorted({r['planner'] for r in changed}))} made with other settings of the planner in full "
            f"(planner_sha {changed[0]['planner_sha']}, now {full[changed[0]['planner']]}): a default in the code "
            f"changed since they were made. One results file holds one setting's rows: give this run its own file "
            f"(--results), or delete {results} to redo it.")
    done = {_key(r): r for r in rows}
    keys = [_key({**q, **made}) for q in queries]
    # shard (k, n): this process plans every n-th query from the k-th, so n processes can share
    # one results file (each appends whole lines)
    todo = [q for i, (q, k) in enumerate(zip(queries, keys)) if run and k not in done and i % shard[1] == shard[0]]
    if todo:
        # a checkpoint that is no polamp policy, or of another algorithm than a planner's, is refused before planning
        # and so is reverse gear for a planner that drives forward only, or a policy of the other gear
        policy = _policy(checkpoint, made["checkpoint"])
        stop = None if stop_checkpoint is None else _policy(stop_checkpoint, made["stop_checkpoint"])
        if stop is not None and not any(PLANNERS[p].stops for p in given):
            raise PlanningError(f"no planner of this sweep ({', '.join(given)}) takes a stop policy; "
                                f"{', '.join(p for p, spec in PLANNERS.items() if spec.stops)} do")
        for planner in sorted({q["planner"] for q in todo}):
            spec = PLANNERS[planner]
            prepare(planner, policy=policy if spec.takes_policy else None, stop_policy=stop if spec.stops else None,
                    reverse=reverse, time_limit=time_limit, **given[planner])
        _mend(results, torn)
        with results.open("a") as out:
            bar = tqdm(total=len(todo), desc=f"plans ({len(done)} done before)", unit="plan")
            for row in _execute(todo, checkpoint, time_limit, given, made, backend, ray_address, stop_checkpoint):
                # the one place rows are written, whichever backend planned them: whole lines, flushed
                out.write(json.dumps(row) + "\n")
                out.flush()
                done[_key(row)] = row
                bar.update()
            bar.close()
    return [done[k] for k in keys if k in done]


def plan_query(query: dict, checkpoint: str | Path | bytes | None, time_limit: float, settings: dict,
               made: dict, stop_checkpoint: str | Path | bytes | None = None) -> dict:
    """Plan one query and return its row: what both backends run, the local one in this process
    and the Ray one in a task (so their rows differ in nothing but runtime). ``settings`` are
    the query's planner's own; ``made`` is ``made_with``'s; a checkpoint may come as the file's
    bytes (the Ray backend ships it so, so that a cluster's nodes need not hold the file); so may
    the stop policy's, which only the planners that stop are handed."""
    spec = PLANNERS[query["planner"]]
    policy = _policy(checkpoint, made["checkpoint"]) if spec.takes_policy else None  # the classical steers refuse one
    stop = _policy(stop_checkpoint, made["stop_checkpoint"]) if "stop_checkpoint" in made and spec.stops else None
    where = (query["scene"], query["task"], query["planner"], made["checkpoint"], made.get("stop_checkpoint"),
             made["reverse"])
    if where not in _QUERY:
        _QUERY.clear()  # one scene's tables at a time
        _QUERY[where] = prepare(query["planner"], query["scene"], query["task"], policy, stop, made["reverse"],
                                **settings)
    prepared = _QUERY[where]
    config_key = json.dumps(prepared.problem.config, sort_keys=True)
    run = dict(stop_policy=prepared.stop_policy, seed=query["seed"], **settings)
    if (query["planner"], config_key) not in _WARM:
        # numba compiles a kernel at its first call (a minute and more on a cold cache): a first plan, thrown
        # away, does that here, or the first query of a process would spend its time limit compiling
        plan(prepared.problem, query["planner"], prepared.policy, time_limit=WARM_UP_S, **run)
        _WARM.add((query["planner"], config_key))
    result = plan(prepared.problem, query["planner"], prepared.policy, time_limit=time_limit, **run)
    metrics = result.metrics()
    return {**query, "planner_name": metrics.pop("planner"), **metrics, **made}


# per process (the driver's, or a Ray worker's, kept across its tasks): the policies of a sweep's
# checkpoints (its policy and stop policy, by sha256: a retrained file under the old name is loaded
# anew) and the prepared query of one scene's task
_POLICY: dict[str, object] = {}
_QUERY: dict[tuple, Query] = {}
_WARM: set[tuple[str, str]] = set()  # (planner, env config) pairs planned once in this process
WARM_UP_S = 2.0  # s: the time limit of the thrown-away first plan
POLICIES_KEPT = 2  # a sweep's policy and its stop policy


def _policy(checkpoint: str | Path | bytes | None, sha: str):
    if sha not in _POLICY:
        if isinstance(checkpoint, bytes):
            path = Path(tempfile.gettempdir()) / f"polamp-checkpoint-{sha}.zip"
            if not path.exists():
                part = path.with_suffix(f".{os.getpid()}.part")
                part.write_bytes(checkpoint)
                part.replace(path)
            checkpoint = path
        if len(_POLICY) >= POLICIES_KEPT:
            _POLICY.clear()
        _POLICY[sha] = policy_net(checkpoint)
    return _POLICY[sha]


def _execute(todo: list[dict], checkpoint: str | Path | None, time_limit: float, given: dict[str, dict],
             made: dict, backend: str, ray_address: str | None,
             stop_checkpoint: str | Path | None = None) -> Iterator[dict]:
    """The rows of ``todo``'s queries as they are planned: one after another here ("local"),
    or as Ray tasks, yielded as each finishes ("ray")."""
    if backend == "local":
        for q in todo:
            yield plan_query(q, checkpoint, time_limit, given[q["planner"]], made, stop_checkpoint)
        return
    if backend != "ray":
        raise PlanningError(f"unknown backend {backend!r}: use {' or '.join(BACKENDS)}")
    ray = connect(ray_address)
    task = ray.remote(num_cpus=1)(plan_query)
    shipped, stop = (None if c is None else ray.put(checkpoint_path(c).read_bytes())
                     for c in (checkpoint, stop_checkpoint))
    yield from completed([task.remote(q, shipped, time_limit, given[q["planner"]], made, stop) for q in todo])


def setting_names(planner: str) -> set[str]:
    """The names of ``planner``'s settings fields (none for an unknown planner)."""
    return {f.name for f in fields(PLANNERS[planner].settings)} if planner in PLANNERS else set()


def own_settings(planner: str, settings: dict) -> dict:
    """The part of a sweep's ``settings`` that ``planner`` has: what it was given, and what its
    rows' planner_sha is of (a row records the sweep's settings in full)."""
    return {k: v for k, v in settings.items() if k in setting_names(planner)}


def _settings_per_planner(planners: list[str], settings: dict, time_limit: float) -> dict[str, dict]:
    """Each planner gets the settings it has (a sweep of RRT and A* may set n_neighbors, which
    only RRT takes), checked now rather than mid-sweep; a setting no planner has is an error."""
    names = {p: setting_names(p) for p in planners}
    unknown = sorted(set(settings) - set().union(*names.values()))
    if unknown:
        raise PlanningError(f"no planner of this sweep ({', '.join(planners)}) has the setting"
                            f"{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))}")
    given = {p: own_settings(p, settings) for p in planners}
    for p in planners:
        settings_for(p, time_limit=time_limit, **given[p])  # also refuses an unknown planner
    return given


def _mend(results: Path, torn: int | None) -> None:
    """Before appending: cut a torn last line and end the last row with a newline, so that
    the next row starts on a line of its own."""
    results.parent.mkdir(parents=True, exist_ok=True)
    if not results.exists():
        return
    if torn is not None:
        with results.open("r+b") as f:
            f.truncate(torn)
    data = results.read_bytes()
    if data and not data.endswith(b"\n"):
        with results.open("ab") as f:
            f.write(b"\n")


def sweep_parser(doc: str, results: Path, out: Path, repeats: int, tasks: int) -> argparse.ArgumentParser:
    """The options every planning sweep takes (its own ones are added by the caller); ``results``
    and ``out`` are the defaults of ``--results`` and ``--out`` (the markdown file it reports to)."""
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=repeats, help="RRT seeds per task (A* runs once)")
    parser.add_argument("--tasks", type=int, default=tasks)
    parser.add_argument("--checkpoint", default=None, help="SB3 .zip (default: the shipped moving-car policy)")
    parser.add_argument("--stop-checkpoint", default=None,
                        help="rrt and astar, with node_speed in --settings: a stop policy (SB3 .zip) that steers every "
                             "extension again, to a stop (planners.plan's stop_policy; default: none)")
    parser.add_argument("--time-limit", type=float, default=DEFAULT_TIME_LIMIT)
    parser.add_argument("--settings", type=json.loads, default={},
                        help='planner settings as JSON, e.g. {"n_neighbors": 3} (see planners.plan)')
    parser.add_argument("--results", type=Path, default=results)
    parser.add_argument("--out", type=Path, default=out)
    parser.add_argument("--shard", default="0/1", help="K/N: plan only every N-th query from the K-th (run N at once)")
    parser.add_argument("--reverse", action="store_true",
                        help="the car may drive backwards (the env's reverse: True): rrt and astar need a "
                             "reverse-trained --checkpoint; astar-cmp drives backwards; the rest refuse it")
    parser.add_argument("--report-only", action="store_true",
                        help="tabulate the results written so far without planning more (a partial sweep)")
    parser.add_argument("--backend", choices=BACKENDS, default="local",
                        help="local: plan the queries one after another in this process (default); ray: each "
                             "query as a Ray task, rows written here as they finish (pip install \"polamp[ray]\")")
    parser.add_argument("--ray-address", default=None,
                        help="with --backend ray: the cluster to join (auto, or the head's host:port; default: "
                             "start a local Ray instance)")
    return parser


def sweep(queries: list[dict], args: argparse.Namespace) -> tuple[list[dict], str]:
    """Run (or only read) the sweep the parsed ``args`` describe; the rows and a 'partial' remark.
    A results file or setting it cannot use ends the program with the reason."""
    shard = tuple(int(x) for x in args.shard.split("/"))
    if not isinstance(args.settings, dict):
        raise SystemExit(f'--settings must be a JSON object, e.g. {{"n_neighbors": 3}}, got {args.settings!r}')
    backend = getattr(args, "backend", "local")
    try:
        if backend == "ray" and not args.report_only:
            require_ray()  # now, not after the results file was read
        rows = run_sweep(queries, args.results, args.checkpoint, args.time_limit, run=not args.report_only,
                         shard=shard, settings=args.settings, backend=backend,
                         ray_address=getattr(args, "ray_address", None), reverse=getattr(args, "reverse", False),
                         stop_checkpoint=getattr(args, "stop_checkpoint", None))
    except (ResultsError, PlanningError, RayMissing) as exc:
        raise SystemExit(f"{Path(sys.argv[0]).name}: {exc}") from None
    partial = f" **Partial: {len(rows)} of {len(queries)} queries done.**" if len(rows) < len(queries) else ""
    return rows, partial


def command_flags(args: argparse.Namespace) -> str:
    """The sweep options that change results, as a command line shows them (defaults left out)."""
    flags = f" --checkpoint {args.checkpoint}" if args.checkpoint else ""
    flags += f" --stop-checkpoint {args.stop_checkpoint}" if getattr(args, "stop_checkpoint", None) else ""
    flags += f" --time-limit {args.time_limit:g}" if args.time_limit != DEFAULT_TIME_LIMIT else ""
    flags += f" --settings '{json.dumps(args.settings)}'" if args.settings else ""
    return flags + (" --reverse" if getattr(args, "reverse", False) else "")


def summarise(rows: list[dict]) -> dict:
    ok = [r for r in rows if r["success"]]
    counted = [r["samples"] for r in ok if r["samples"] is not None]  # RRTX-Dubins reports none (as in the paper)
    runtimes = [r["runtime_s"] for r in rows]
    return {
        "queries": len(rows),
        "sr": 100.0 * len(ok) / len(rows) if rows else None,
        "ttr": statistics.mean(r["time_to_reach_s"] for r in ok) if ok else None,
        "samples": statistics.mean(counted) if counted else None,
        "runtime": statistics.mean(runtimes) if rows else None,
        "median_runtime": statistics.median(runtimes) if rows else None,
    }


def fmt(value, spec: str) -> str:
    return "-" if value is None else format(value, spec)


__all__ = ["run_sweep", "plan_query", "read_rows", "sweep", "sweep_parser", "command_flags", "summarise", "fmt",
           "checkpoint_id", "checkpoint_path", "made_with", "made_by", "planner_sha", "ResultsError"]
