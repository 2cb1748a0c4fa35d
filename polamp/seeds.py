"""Multi-seed training: one ordinary run folder per seed, trained here one after another or as
Ray tasks side by side (``polamp.ray_backend``)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from agents.settings import PPOSettings, Settings
from agents.train import train


def train_seeds(run_dir: str | Path, seeds: list[int], settings: Settings | None = None, backend: str = "local",
                ray_address: str | None = None, log=print) -> dict[int, dict]:
    """Train (or continue) one run per seed, in ``run_dir/seed-<k>`` with ``settings`` but that seed:
    each an ordinary run folder, so rerunning the same call continues every seed from its own.
    ``backend`` "local" trains them one after another here; "ray" as Ray tasks of one CPU each,
    side by side (on a local Ray instance, or the cluster at ``ray_address``, whose nodes must all
    see ``run_dir``). Returns each seed's final state."""
    settings = PPOSettings() if settings is None else settings
    seeds = [int(s) for s in seeds]
    if not seeds or len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds must be distinct and at least one, got {seeds}")
    runs = {s: (Path(run_dir).resolve() / f"seed-{s}", dataclasses.replace(settings, seed=s)) for s in seeds}
    for folder, _ in runs.values():
        if folder.exists() and not folder.is_dir():
            raise ValueError(f"{folder} exists and is not a folder")
    if backend == "local":
        return {s: train(folder, mine, log) for s, (folder, mine) in runs.items()}
    if backend != "ray":
        raise ValueError(f"unknown backend {backend!r}: use local or ray")
    from polamp.ray_backend import completed, connect, train_task

    ray = connect(ray_address)
    task = ray.remote(num_cpus=1)(train_task)
    states = {}
    for seed, state in completed([task.remote(str(folder), mine) for folder, mine in runs.values()]):
        states[seed] = state
        log(f"seed {seed}: {state['timesteps']:,} steps, in {runs[seed][0]}")
    return {s: states[s] for s in seeds}
