"""The Ray backend (polamp/ray_backend.py): a sweep's queries as Ray tasks on a local 2-CPU cluster
give the local backend's rows and resume as it does after a kill; multi-seed training gives one
resumable run folder per seed; without Ray, --backend ray says how to install it."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from polamp import sweeps

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS = ROOT / "benchmarks"
# fast, deterministic queries: A*-CMP's search and RRT's seeded tree end well before the limit (Map1's
# task 5, which the default policy solves in 0.1 s at every seed of static_maps.py)
QUERIES = [{"planner": "astar-cmp", "scene": "map1", "task": t, "seed": 0} for t in (0, 1)] + \
          [{"planner": "rrt", "scene": "map1", "task": 5, "seed": s} for s in (0, 1)]


@pytest.fixture(scope="module")
def cluster():
    """A local Ray instance of 2 CPUs, held by this process; its address, for a second driver to join."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        yield ray.get_runtime_context().gcs_address
    finally:
        ray.shutdown()


def lines(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_ray_rows_equal_the_local_rows(cluster, tmp_path):
    # a limit no query meets (each takes well under a second), so that a loaded machine, or a cold
    # kernel compile counted in the first query, cannot make the two backends' rows differ
    local = sweeps.run_sweep(QUERIES, tmp_path / "local.jsonl", None, 60.0)
    on_ray = sweeps.run_sweep(QUERIES, tmp_path / "ray.jsonl", None, 60.0, backend="ray")
    assert [r["success"] for r in local] == [True] * 4
    for a, b in zip(local, on_ray, strict=True):  # in the queries' order, whatever order they finished in
        assert {k: v for k, v in a.items() if k != "runtime_s"} == {k: v for k, v in b.items() if k != "runtime_s"}
    assert sorted(map(json.dumps, lines(tmp_path / "ray.jsonl"))) == sorted(map(json.dumps, on_ray))


def test_a_killed_ray_sweep_resumes_with_every_query_once(cluster, tmp_path):
    """static_maps.py --backend ray in a driver of its own, joined to the cluster, killed once rows
    exist; a torn half row appended as a kill mid-write leaves it; the rerun plans the rest."""
    results = tmp_path / "r.jsonl"
    cmd = [sys.executable, str(BENCHMARKS / "static_maps.py"), "--planners", "astar-cmp", "--tasks", "5",
           "--time-limit", "3", "--results", str(results), "--out", str(tmp_path / "B.md"),
           "--backend", "ray", "--ray-address", cluster]
    log = (tmp_path / "driver.log").open("w")  # a file, not a pipe: a full pipe would stall the driver
    driver = subprocess.Popen(cmd, cwd=tmp_path, stdout=log, stderr=subprocess.STDOUT)
    deadline = time.time() + 120
    while not (results.exists() and results.read_text().count("\n") >= 1) and driver.poll() is None:
        assert time.time() < deadline, "no row within 2 minutes"
        time.sleep(0.02)
    os.kill(driver.pid, signal.SIGKILL)
    driver.wait()
    log.close()
    assert driver.returncode == -signal.SIGKILL, (tmp_path / "driver.log").read_text()[-2000:]
    before = lines(results)
    queries = [{"planner": "astar-cmp", "scene": m, "task": t, "seed": 0} for m in ("map1", "map2", "map3")
               for t in range(5)]
    assert 1 <= len(before) < len(queries)  # killed mid-way
    with results.open("a") as out:
        out.write(json.dumps({**queries[-1], "success": True})[:30])
    rows = sweeps.run_sweep(queries, results, None, 3.0, backend="ray")
    written = lines(results)
    key = [tuple(r[k] for k in sweeps.QUERY_KEYS) for r in written]
    assert sorted(key) == sorted(tuple(q[k] for k in sweeps.QUERY_KEYS) for q in queries)  # each once
    assert written[:len(before)] == before and len(rows) == len(queries)
    assert sweeps.run_sweep(queries, results, None, 3.0, backend="ray") == rows  # nothing left to plan
    assert lines(results) == written


def test_multi_seed_training_gives_one_resumable_folder_per_seed(cluster, tmp_path):
    """Two seeds as Ray tasks, then the same call with a larger budget on the local backend: each
    seed's folder continues from where it stopped."""
    from agents.settings import train_settings
    from polamp.seeds import train_seeds

    settings = train_settings(n_envs=8, n_steps=64, batch_size=512, eval_every=512, stage_budget=512,
                             stages=("empty",), n_empty_tasks=200)
    first = train_seeds(tmp_path / "x", [0, 1], settings, backend="ray", log=lambda *a: None)
    assert sorted(p.name for p in (tmp_path / "x").iterdir()) == ["seed-0", "seed-1"]
    for seed, state in first.items():
        saved = json.loads((tmp_path / "x" / f"seed-{seed}" / "state.json").read_text())
        assert saved["settings"]["seed"] == seed and saved["timesteps"] == state["timesteps"] == 512
        assert (tmp_path / "x" / f"seed-{seed}" / "latest.zip").is_file()
    more = train_settings(**{**vars(settings), "stage_budget": 1024})
    again = train_seeds(tmp_path / "x", [0, 1], more, backend="local", log=lambda *a: None)
    for seed, state in again.items():
        assert state["timesteps"] == 1024 and state["history"][0] == first[seed]["history"][0]
    with pytest.raises(ValueError, match="distinct"):
        train_seeds(tmp_path / "x", [0, 0], settings)


def test_without_ray_the_backend_says_how_to_install_it(tmp_path, monkeypatch, capsys):
    from polamp import cli
    from polamp.ray_backend import RayMissing, require_ray

    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now fails, as without the extra
    with pytest.raises(RayMissing, match=r'pip install "polamp\[ray\]"'):
        require_ray()
    args = sweeps.sweep_parser("doc", tmp_path / "r.jsonl", tmp_path / "B.md", 1, 1).parse_args(["--backend", "ray"])
    with pytest.raises(SystemExit, match=r'needs Ray, which is not installed: pip install "polamp\[ray\]"'):
        sweeps.sweep(QUERIES, args)
    assert not (tmp_path / "r.jsonl").exists()
    assert cli.main(["train", "--seeds", "0,1", "--backend", "ray", "--run", str(tmp_path / "x")]) == 2
    assert 'pip install "polamp[ray]"' in capsys.readouterr().err and not (tmp_path / "x").exists()
    assert cli.main(["train", "--backend", "ray", "--run", str(tmp_path / "x")]) == 2  # no --seeds
    assert "go with --seeds" in capsys.readouterr().err
