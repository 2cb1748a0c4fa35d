"""Every notebook runs top to bottom, with no error, and shows what it is for.

A notebook's budget sits in its cell tagged ``parameters``; like papermill, the tests add a cell
after it that sets a smaller one, so that all of them run in a few minutes on one core.
"""

from __future__ import annotations

from pathlib import Path

import nbformat
from nbclient import NotebookClient

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"


def run_notebook(name: str, folder: Path, **parameters) -> list:
    """Execute ``notebooks/<name>`` in ``folder`` with ``parameters`` injected after its
    parameters cell; returns every code cell's outputs, after checking none is an error."""
    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    if parameters:
        tagged = [i for i, c in enumerate(nb.cells) if "parameters" in c.metadata.get("tags", [])]
        assert len(tagged) == 1, f"{name} needs exactly one cell tagged 'parameters'"
        names = nb.cells[tagged[0]].source
        for key in parameters:
            assert f"{key} =" in names, f"{name}'s parameters cell has no {key}"
        injected = nbformat.v4.new_code_cell("\n".join(f"{k} = {v!r}" for k, v in parameters.items()))
        injected.metadata["tags"] = ["injected-parameters"]
        nb.cells.insert(tagged[0] + 1, injected)
    NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(folder)}}).execute()
    outputs = [o for cell in nb.cells if cell.cell_type == "code" for o in cell.get("outputs", [])]
    errors = [o for o in outputs if o.output_type == "error"]
    assert not errors, f"{name}: {errors[0].get('ename')}: {errors[0].get('evalue')}"
    return outputs


def text_of(outputs: list) -> str:
    return "".join(o.get("text", "") for o in outputs)


def data_of(outputs: list, mime: str) -> list[str]:
    return [str(o["data"][mime]) for o in outputs if mime in o.get("data", {})]


def test_notebooks_are_committed_without_outputs():
    for path in sorted(NOTEBOOKS.glob("*.ipynb")):
        nb = nbformat.read(path, as_version=4)
        nbformat.validate(nb)
        dirty = [i for i, c in enumerate(nb.cells) if c.cell_type == "code" and (c.outputs or c.execution_count)]
        assert not dirty, f"{path.name}: clear the outputs of cells {dirty} before committing"


def test_quickstart_notebook_runs(tmp_path):
    outputs = run_notebook("quickstart.ipynb", tmp_path)
    assert "verified: True" in text_of(outputs)
    assert data_of(outputs, "image/png")
    assert any("video/mp4" in str(o.get("data", {})) or "<video" in str(o.get("data", {})) for o in outputs)
    assert (tmp_path / "quickstart_plan.mp4").stat().st_size > 10_000


def test_training_notebook_runs(tmp_path):
    outputs = run_notebook("training.ipynb", tmp_path, N_ENVS=8, BUDGET=1024, EVAL_EVERY=512, N_TASKS=50,
                           EVAL_TASKS=8)
    run = tmp_path / "runs" / "notebook-empty"
    assert (run / "latest.zip").exists() and (run / "curves.png").stat().st_size > 10_000
    assert data_of(outputs, "image/png")  # the learning curve
    assert "image/gif" in str([o.get("data", {}).keys() for o in outputs])  # the episode
    table = "".join(data_of(outputs, "text/markdown"))
    for row in ("| this run, latest | 1 m / 20 deg | 8 |", "| this run, best | 0.3 m / 10 deg | 8 |",
                "| shipped (10.7M steps) | 0.3 m / 10 deg | 8 |"):
        assert row in table


def test_planning_notebook_runs(tmp_path):
    outputs = run_notebook("planning.ipynb", tmp_path, SCREEN=(320, 192))
    text = text_of(outputs)
    assert "POLAMP-RRT: verified: True" in text and "POLAMP-A*: verified: True" in text
    table = "".join(data_of(outputs, "text/markdown"))
    assert "| POLAMP-RRT | True |" in table and "| POLAMP-A* | True |" in table
    assert data_of(outputs, "image/png")
    assert sum(html.count("<video") for html in data_of(outputs, "text/html")) == 2
    for name in ("rrt", "astar"):
        assert (tmp_path / "outputs" / f"planning_{name}.mp4").stat().st_size > 10_000


def test_reproduction_notebook_runs(tmp_path):
    outputs = run_notebook("reproduction.ipynb", tmp_path)
    tables = "".join(data_of(outputs, "text/markdown"))
    for m in ("map1", "map2", "map3"):
        assert f"| {m} | POLAMP-RRT | 100 |" in tables  # 20 tasks x 5 seeds, from the committed results
    assert "| map2 | POLAMP-A* |" in tables and "cars |" in tables
    assert data_of(outputs, "image/png")  # the dynamic figure
