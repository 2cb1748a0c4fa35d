"""numba's disk cache is named by a hash of the sources, so an edit to a kernel in one file
cannot leave a cached caller in another file running the old code."""

from __future__ import annotations

import json
import subprocess
import sys

from polamp_env.kernel_cache import kernel_cache_dir, sources_hash

LIST_CACHES = """
import json, importlib
mods = ["planners", "planners.steer", "planners.baselines.astar_cmp", "planners.cost_to_go", "planners.controllers",
        "planners.problem", "planners.baselines.ompl_support", "polamp_env.batched", "polamp_env.core"]
paths = {}
for name in mods:
    mod = importlib.import_module(name)
    for attr, obj in vars(mod).items():
        if hasattr(obj, "stats") and hasattr(obj, "py_func") and obj.__module__ == name:
            paths[f"{name}.{attr}"] = obj.stats.cache_path
print(json.dumps(paths))
"""


def test_the_hash_follows_every_source_file(tmp_path):
    for package in ("polamp_env", "planners"):
        (tmp_path / package).mkdir()
        (tmp_path / package / "core.py").write_text("x = 1\n")
    before = sources_hash(tmp_path)
    assert sources_hash(tmp_path) == before  # deterministic
    (tmp_path / "planners" / "core.py").write_text("x = 2\n")
    edited = sources_hash(tmp_path)
    assert edited != before
    (tmp_path / "polamp_env" / "new.py").write_text("")
    assert sources_hash(tmp_path) not in (before, edited)
    assert kernel_cache_dir(tmp_path).name == f"kernels-{sources_hash(tmp_path)}"


def test_every_kernel_caches_under_the_hashed_folder():
    """In a fresh interpreter, whatever is imported first: every cached kernel of ours lives in
    kernel_cache_dir() (a module that compiled a kernel before polamp_env set the folder fails)."""
    out = subprocess.run([sys.executable, "-c", LIST_CACHES], capture_output=True, text=True, check=True).stdout
    paths = json.loads(out.strip().splitlines()[-1])
    assert len(paths) >= 20, paths
    folder = str(kernel_cache_dir())
    outside = {name: path for name, path in paths.items() if not path.startswith(folder)}
    assert not outside, outside
