"""Ray for work that outgrows one machine: the planning sweeps' queries and the seeds of a
multi-seed training run as Ray tasks, on a local Ray instance or a cluster.

Only *where* a piece of work runs lives here. What it does is the same function the local
backend calls (``benchmarks/planning.py``'s ``plan_query``, ``agents.train.train``), and what
is done with its result (rows appended to the results file, run folders resumed) stays with
the caller, so that both backends write and resume alike.

Ray is optional (``pip install "polamp[ray]"``); nothing here imports it before it is asked for.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

BACKENDS = ("local", "ray")
INSTALL = 'pip install "polamp[ray]"'
ROOT = Path(__file__).resolve().parents[1]


class RayMissing(ImportError):
    """``--backend ray`` without Ray installed: the message says how to install it."""


def require_ray():
    """The ``ray`` module, or RayMissing naming the install command."""
    try:
        import ray
    except ImportError:
        raise RayMissing(f"--backend ray needs Ray, which is not installed: {INSTALL}") from None
    return ray


def connect(address: str | None = None):
    """Ray, initialised: ``address`` None starts a local instance (or joins the one RAY_ADDRESS
    names, as ``ray.init`` does), "auto" or "host:port" joins a running cluster (``ray start
    --head`` on one machine). An instance this process already holds (a test's) is kept."""
    ray = require_ray()
    if not ray.is_initialized():
        ray.init(address=address)
    return ray


def completed(refs: Iterable[Any]) -> Iterator[Any]:
    """The results of ``refs`` in the order they finish (``ray.wait``), so that the caller
    records each as soon as it is there; a task's exception is raised here."""
    ray = require_ray()
    pending = list(refs)
    while pending:
        ready, pending = ray.wait(pending, num_returns=1)
        yield ray.get(ready[0])


def plan_query_task(*args: Any, **kwargs: Any) -> dict:
    """A Ray task's body: the sweep's own ``plan_query``, from the ``benchmarks`` folder of the
    checkout this package is installed from (the scripts are not a package), on whatever node
    runs it; each node needs the repository installed with ``pip install -e ".[ray]"``."""
    folder = str(ROOT / "benchmarks")
    if folder not in sys.path:
        sys.path.insert(0, folder)
    import planning

    return planning.plan_query(*args, **kwargs)


def train_task(run_dir: str, settings: Any) -> tuple[int, dict]:
    """A Ray task's body: one seed's run of ``agents.train.train``, resumable from its folder;
    its seed and final state."""
    from agents.train import train

    return settings.seed, train(run_dir, settings)


__all__ = ["BACKENDS", "INSTALL", "RayMissing", "require_ray", "connect", "completed", "plan_query_task",
           "train_task"]
