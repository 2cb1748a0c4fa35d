"""What every benchmark shares to report: BENCHMARKS.md's sections, the machine line, paths.

Each benchmark owns one section of BENCHMARKS.md between ``<!-- name:begin -->`` and
``<!-- name:end -->`` markers and rewrites only that one, so benchmarks run at different
times (or on different machines) leave each other's tables alone.
"""

from __future__ import annotations

import platform
import time
from pathlib import Path

from planners import PLANNERS
from polamp.sweeps import checkpoint_id, checkpoint_path

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS_MD = ROOT / "BENCHMARKS.md"


def write_section(path: Path, name: str, text: str) -> None:
    """Replace (or append) the named section of BENCHMARKS.md, leaving the others alone."""
    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    old = path.read_text() if path.exists() else \
        "# Benchmarks\n\nMeasured on this project's 2-core machine; compare ratios, not absolute numbers.\n"
    block = f"{begin}\n{text}{end}"
    if begin in old and end in old:
        new = old[:old.index(begin)] + block + old[old.index(end) + len(end):]
    else:
        new = old.rstrip() + "\n\n" + block + "\n"
    path.write_text(new)


def machine_line() -> str:
    """Processor, Python and date, for a table's caption: the numbers depend on all three."""
    return (f"{platform.processor() or platform.machine()}, Python {platform.python_version()}, "
            f"{time.strftime('%Y-%m-%d')}")


def shown(path: Path) -> str:
    """``path`` as a caption names it: relative to the repository when inside it (so the
    caption reads the same on every checkout), else as given."""
    try:
        return str(Path(path).resolve().relative_to(ROOT))
    except ValueError:
        return str(path)


def policy_note(rows: list[dict], checkpoint: str | Path | None, stop_checkpoint: str | Path | None = None) -> str:
    """A caption's sentence naming the policy that the table's POLAMP rows steered with (its
    file and sha256) and their stop policy if they had one, or nothing when no planner of
    ``rows`` steers with one."""
    if not any(PLANNERS[r["planner"]].steers_with_policy for r in rows):
        return ""
    stops = "" if stop_checkpoint is None else (f"; stop policy `{shown(checkpoint_path(stop_checkpoint))}` "
                                                 f"(sha256 {checkpoint_id(stop_checkpoint)})")
    return f" Policy: `{shown(checkpoint_path(checkpoint))}` (sha256 {checkpoint_id(checkpoint)}){stops}."
