"""A run folder's records: saving it, the steps behind a checkpoint (its lineage), and the stop
request that saves a run mid-interval."""

from __future__ import annotations

import hashlib
import json
import signal
import threading
from pathlib import Path

from stable_baselines3 import DDPG
from stable_baselines3.common.base_class import BaseAlgorithm

REPLAY = "replay.pkl"  # a DDPG run's replay buffer, beside latest.zip


def save(model: BaseAlgorithm, state: dict, run: Path) -> None:
    """Model (and a DDPG's replay buffer) first, then state: an interruption between them repeats
    at most one interval."""
    tmp = run / "latest.tmp.zip"
    model.save(tmp)
    tmp.replace(run / "latest.zip")
    if isinstance(model, DDPG):
        model.save_replay_buffer(run / "replay.tmp.pkl")
        (run / "replay.tmp.pkl").replace(run / REPLAY)
    (run / "state.json.tmp").write_text(json.dumps(state, indent=2, default=str))
    (run / "state.json.tmp").replace(run / "state.json")


def checkpoint_steps(path: str | Path) -> int | None:
    """The training steps behind the checkpoint at ``path``, so that a run continued from it
    (``--init-from``: a new run folder, as when a campaign moves to a new machine) counts its
    steps on: from the record beside a shipped file (``<name>.json``, its ``lineage_timesteps``,
    else its run's best step), or from the ``state.json`` of the run folder it lies in
    (``latest.zip``: the run's steps; ``best-<stage>.zip``: that best's). None where neither says."""
    path = Path(path)
    record = path.with_suffix(".json")
    if record.exists():
        data = json.loads(record.read_text())
        if "lineage_timesteps" in data:
            return int(data["lineage_timesteps"])
        if "best" in data and "timesteps" in data["best"]:
            return int(data["best"]["timesteps"])
    state_path = path.parent / "state.json"
    if state_path.exists():
        state = json.loads(state_path.read_text())
        before = run_init_steps(state) or 0
        if path.name == "latest.zip":
            return before + int(state["timesteps"])
        best = state.get("best", {}).get(path.stem.removeprefix("best-"))
        if path.name.startswith("best-") and best:
            return before + int(best["timesteps"])
    return None


def run_init_steps(state: dict) -> int | None:
    """The steps behind the checkpoint a run was initialised from (0 for a run from scratch), kept
    in its state as ``init_steps``; a run begun before that was recorded gets it from its
    ``init_from`` now. A run's own ``timesteps`` count from 0; its lineage's are the two added."""
    if "init_steps" not in state:
        init = state["settings"].get("init_from")
        state["init_steps"] = 0 if not init else checkpoint_steps(init)
    return state["init_steps"]


def file_sha256(path: str | Path) -> str:
    """The sha256 of a file: which checkpoint a run began from, even after a file of that name
    is replaced (a shipped policy retrained under its old name)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


class StopRequest:
    """While training: SIGTERM (a scheduler, ``kill``) or SIGINT (Ctrl-C, Jupyter's interrupt) asks the
    run to stop after its current step and save itself, so that no work since the last validation is
    lost; a second signal stops at once (KeyboardInterrupt). Handlers only where signals can be
    caught: the main thread."""

    SIGNALS = (signal.SIGTERM, signal.SIGINT)

    def __init__(self, log=print) -> None:
        self.requested, self.log, self.previous = False, log, {}

    def __enter__(self) -> StopRequest:
        if threading.current_thread() is threading.main_thread():
            self.previous = {sig: signal.signal(sig, self._handle) for sig in self.SIGNALS}
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)

    def _handle(self, signum, frame) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True
        self.log(f"{signal.Signals(signum).name}: saving the run after this step (send it again to stop at once)")
