"""The planning sweep both map benchmarks run: every (planner, scene, task, seed) query once,
appended to a JSON-lines file as it finishes, so a rerun of the same command skips what is
done and an interrupted sweep continues where it stopped."""

from __future__ import annotations

import json
import platform
import statistics
import sys
import time
from pathlib import Path

from tqdm.auto import tqdm

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.env_speed import write_section  # noqa: E402
from planners.problem import Problem  # noqa: E402
from planners.search import env_config_for, policy_net  # noqa: E402
from polamp.cli import plan_query  # noqa: E402


def run_sweep(queries: list[dict], results: Path, checkpoint: str | None, time_limit: float,
              run: bool = True, shard: tuple[int, int] = (0, 1)) -> list[dict]:
    """Each query: planner, scene, task, seed (plus any label keys). Returns the rows done
    (all of them unless ``run`` is False, which only reads what earlier runs wrote)."""
    results.parent.mkdir(parents=True, exist_ok=True)
    done = {}
    if results.exists():
        for line in results.read_text().splitlines():
            if line.strip():
                row = json.loads(line)
                done[_key(row)] = row
    # shard (k, n): this process plans every n-th query from the k-th, so n processes can share
    # one results file (each appends whole lines)
    todo = [q for i, q in enumerate(queries) if _key(q) not in done and i % shard[1] == shard[0]] if run else []
    policy = policy_net(checkpoint) if todo else None
    problems: dict[tuple[str, int], Problem] = {}
    with results.open("a") as out:
        for q in tqdm(todo, desc=f"plans ({len(done)} done before)", unit="plan"):
            key = (q["scene"], q["task"])
            if key not in problems:
                problems.clear()  # one scene's tables at a time
                problems[key] = Problem.from_scene(q["scene"], q["task"], config=env_config_for(policy))
            result = plan_query(problems[key], policy, q["planner"], seed=q["seed"], time_limit=time_limit)
            metrics = result.metrics()
            row = {**q, "planner_name": metrics.pop("planner"), **metrics, "time_limit": time_limit}
            out.write(json.dumps(row) + "\n")
            out.flush()
            done[_key(row)] = row
    return [done[_key(q)] for q in queries if _key(q) in done]


def sweep_parser(doc: str, results: str, repeats: int, tasks: int):
    """The options every planning sweep takes (its own ones are added by the caller)."""
    import argparse

    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=repeats, help="RRT seeds per task (A* runs once)")
    parser.add_argument("--tasks", type=int, default=tasks)
    parser.add_argument("--checkpoint", default=None, help="SB3 .zip (default: the shipped static-stage policy)")
    parser.add_argument("--time-limit", type=float, default=60.0)
    parser.add_argument("--results", type=Path, default=ROOT / "benchmarks" / "results" / results)
    parser.add_argument("--out", type=Path, default=ROOT / "BENCHMARKS.md")
    parser.add_argument("--shard", default="0/1", help="K/N: plan only every N-th query from the K-th (run N at once)")
    parser.add_argument("--report-only", action="store_true",
                        help="tabulate the results written so far without planning more (a partial sweep)")
    return parser


def sweep(queries: list[dict], args) -> tuple[list[dict], str]:
    """Run (or only read) the sweep the parsed ``args`` describe; the rows and a 'partial' remark."""
    shard = tuple(int(x) for x in args.shard.split("/"))
    rows = run_sweep(queries, args.results, args.checkpoint, args.time_limit, run=not args.report_only, shard=shard)
    partial = f" **Partial: {len(rows)} of {len(queries)} queries done.**" if len(rows) < len(queries) else ""
    return rows, partial


def _key(row: dict) -> tuple:
    return row["planner"], row["scene"], row["task"], row["seed"]


def summarise(rows: list[dict]) -> dict:
    ok = [r for r in rows if r["success"]]
    runtimes = [r["runtime_s"] for r in rows]
    return {
        "queries": len(rows),
        "sr": 100.0 * len(ok) / len(rows) if rows else None,
        "ttr": statistics.mean(r["time_to_reach_s"] for r in ok) if ok else None,
        "samples": statistics.mean(r["samples"] for r in ok) if ok else None,
        "runtime": statistics.mean(runtimes) if rows else None,
        "median_runtime": statistics.median(runtimes) if rows else None,
    }


def fmt(value, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def machine_line() -> str:
    return f"{platform.processor() or platform.machine()}, Python {platform.python_version()}, {time.strftime('%Y-%m-%d')}"


__all__ = ["run_sweep", "sweep", "sweep_parser", "summarise", "fmt", "machine_line", "write_section", "ROOT"]
