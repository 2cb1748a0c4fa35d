"""Every notebook runs top to bottom, with no error, and shows what it is for; and each is stored
executed, so that it reads without running.

A notebook's budget sits in its cell tagged ``parameters``; like papermill, the tests add a cell
after it that sets a smaller one, so that all of them run in a few minutes on one core. They run
through ``notebooks/execute.py``, the script that stores them executed.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import nbformat

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
_spec = importlib.util.spec_from_file_location("execute_notebooks", NOTEBOOKS / "execute.py")
execute_notebooks = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(execute_notebooks)


def run_notebook(name: str, folder: Path, **parameters) -> list:
    """Execute ``notebooks/<name>`` in ``folder`` with ``parameters`` injected after its parameters
    cell; returns every code cell's outputs (it raises on a cell's error)."""
    nb = execute_notebooks.execute(name, folder, **parameters)
    return [o for cell in nb.cells if cell.cell_type == "code" for o in cell.get("outputs", [])]


def text_of(outputs: list) -> str:
    return "".join(o.get("text", "") for o in outputs)


def data_of(outputs: list, mime: str) -> list[str]:
    return [str(o["data"][mime]) for o in outputs if mime in o.get("data", {})]


def test_notebooks_are_stored_executed():
    names = sorted(p.name for p in NOTEBOOKS.glob("*.ipynb"))
    assert names == sorted(execute_notebooks.NAMES)  # python notebooks/execute.py stores every one
    for name in names:
        path = NOTEBOOKS / name
        assert path.stat().st_size <= execute_notebooks.MAX_BYTES, f"{name} is over 1 MB"
        nb = nbformat.read(path, as_version=4)
        nbformat.validate(nb)
        code = [c for c in nb.cells if c.cell_type == "code"]
        counts = [c.execution_count for c in code]
        assert counts == list(range(1, len(code) + 1)), \
            f"{name}: not stored as one run top to bottom (execution counts {counts}): python notebooks/execute.py"
        outputs = [o for c in code for o in c.outputs]
        assert not [o for o in outputs if o.output_type == "error"], f"{name} is stored with an error"
        assert data_of(outputs, "image/png"), f"{name} is stored without a figure"


def test_quickstart_notebook_runs(tmp_path):
    outputs = run_notebook("quickstart.ipynb", tmp_path, SCREEN=(320, 192))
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


def test_stored_outputs_keep_a_progress_bar_last_state():
    from nbformat.v4 import new_output

    texts = [("stderr", "bar 1%\r"), ("stderr", "bar 100%\r\n"), ("stdout", "done\n"), ("stderr", "a\rb\n"),
             ("stdout", "\n"), ("stderr", "bar 9%\r      \r")]
    outputs = [new_output("stream", name=name, text=text) for name, text in texts]
    assert [(o.name, o.text) for o in execute_notebooks.coalesced(outputs)] == \
        [("stderr", "bar 100%\n"), ("stdout", "done\n"), ("stderr", "b\n")]
