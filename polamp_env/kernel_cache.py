"""Where numba keeps this project's compiled kernels: a folder named by a hash of the sources.

numba checks a cached function against the timestamp of its own file only. The steer's loop
(planners/steer.py) inlines the simulation core (polamp_env/core.py) and the controllers, so an
edit to a kernel in one file would leave every cached caller in another running the old machine
code, silently. Naming the cache folder by a hash of every source file of the two packages that
hold kernels makes any edit start a fresh cache (one cold compile, about a minute).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("polamp_env", "planners")  # every package of ours with numba kernels


def sources_hash(root: Path = ROOT, packages: tuple[str, ...] = PACKAGES) -> str:
    """A short hash of the names and contents of every ``.py`` file under ``packages``."""
    digest = hashlib.sha256()
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            digest.update(str(path.relative_to(root)).encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def kernel_cache_dir(root: Path = ROOT, packages: tuple[str, ...] = PACKAGES) -> Path:
    """The cache folder for the sources as they are now: under NUMBA_CACHE_DIR when the user set
    one, else under the user's cache folder (XDG_CACHE_HOME, else ~/.cache)."""
    user_cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    base = os.environ.get("NUMBA_CACHE_DIR") or user_cache / "polamp"
    return Path(base) / f"kernels-{sources_hash(root, packages)}"


def use_kernel_cache() -> Path:
    """Point numba's cache at ``kernel_cache_dir()``; call before any kernel is defined."""
    path = kernel_cache_dir()
    numba.config.CACHE_DIR = str(path)
    return path
