"""The quickstart notebook runs top to bottom and shows a verified plan and its video."""

from __future__ import annotations

from pathlib import Path

import nbformat
from nbclient import NotebookClient

NOTEBOOK = Path(__file__).resolve().parents[1] / "notebooks" / "quickstart.ipynb"


def test_quickstart_notebook_runs(tmp_path):
    nb = nbformat.read(NOTEBOOK, as_version=4)
    NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [o for cell in nb.cells if cell.cell_type == "code" for o in cell.get("outputs", [])]
    assert not [o for o in outputs if o.output_type == "error"]
    text = "".join(o.get("text", "") for o in outputs)
    assert "verified: True" in text
    assert any("image/png" in o.get("data", {}) for o in outputs)
    assert any("video/mp4" in str(o.get("data", {})) or "<video" in str(o.get("data", {})) for o in outputs)
    assert (tmp_path / "quickstart_plan.mp4").stat().st_size > 10_000
