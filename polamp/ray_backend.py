"""Ray for work that outgrows one machine: the planning sweeps' queries and the seeds of a
multi-seed training run as Ray tasks, on a local Ray instance or a cluster.

Only *where* a piece of work runs lives here. What it does is the same function the local
backend calls (``polamp.sweeps.plan_query``, ``agents.train.train``), and what is done with its
result (rows appended to the results file, run folders resumed) stays with the caller, so that
both backends write and resume alike.

Ray is optional (``pip install "polamp[ray]"``); nothing here imports it before it is asked for.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import Any

BACKENDS = ("local", "ray")
INSTALL = 'pip install "polamp[ray]"'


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


def train_task(run_dir: str, settings: Any) -> tuple[int, dict]:
    """A Ray task's body: one seed's run of ``agents.train.train``, resumable from its folder;
    its seed and final state."""
    from agents.train import train

    return settings.seed, train(run_dir, settings)


__all__ = ["BACKENDS", "INSTALL", "RayMissing", "require_ray", "connect", "completed", "train_task"]
