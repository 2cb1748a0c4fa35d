"""Run the notebooks and store them with their outputs, so that a reader on a code host sees the
figures and tables without running anything.

    python notebooks/execute.py                     # all four
    python notebooks/execute.py planning.ipynb      # some

Each notebook runs top to bottom in a fresh temporary folder (its runs, figures and videos stay
out of the repository), with ``STORED``'s parameters set in a cell after its cell tagged
``parameters`` (papermill's convention: that cell stays in the stored notebook, saying what it ran
with). A notebook that raises, or that would be stored over ``MAX_BYTES``, is not written.
The tests run them with the same function (tests/test_notebook.py).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import nbformat
from nbclient import NotebookClient

NOTEBOOKS = Path(__file__).resolve().parent
NAMES = ("quickstart.ipynb", "planning.ipynb", "training.ipynb", "reproduction.ipynb")
MAX_BYTES = 1_000_000
INJECTED = "injected-parameters"
NO_WIDGETS = "TqdmWarning: IProgress not found"
# an embedded video alone would take a notebook over MAX_BYTES: the stored ones show a frame of each instead
STORED = {"quickstart.ipynb": {"SCREEN": (640, 384), "EMBED_VIDEO": False},
          "planning.ipynb": {"SCREEN": (640, 384), "EMBED_VIDEO": False}, "training.ipynb": {"EMBED_VIDEO": False}}


class NotebookError(RuntimeError):
    """A notebook cell raised."""


def execute(name: str, folder: Path, **parameters) -> nbformat.NotebookNode:
    """``notebooks/<name>`` executed in ``folder``, with ``parameters`` set after its parameters
    cell (in place of the cell a former run set); raises NotebookError naming a cell's error."""
    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    nb.cells = [c for c in nb.cells if INJECTED not in c.metadata.get("tags", [])]
    if parameters:
        tagged = [i for i, c in enumerate(nb.cells) if "parameters" in c.metadata.get("tags", [])]
        if len(tagged) != 1:
            raise NotebookError(f"{name} needs exactly one cell tagged 'parameters'")
        for key in parameters:
            if f"{key} =" not in nb.cells[tagged[0]].source:
                raise NotebookError(f"{name}'s parameters cell has no {key}")
        injected = nbformat.v4.new_code_cell("\n".join(f"{k} = {v!r}" for k, v in parameters.items()))
        injected.metadata["tags"] = [INJECTED]
        nb.cells.insert(tagged[0] + 1, injected)
    NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(folder)}}).execute()
    for cell in nb.cells:
        for output in cell.get("outputs", []) if cell.cell_type == "code" else []:
            if output.output_type == "error":
                raise NotebookError(f"{name}: {output.get('ename')}: {output.get('evalue')}")
    return nb


def stored(nb: nbformat.NotebookNode) -> str:
    """The notebook as it is committed: without nbclient's per-cell timings, which change every run,
    and without tqdm's warning that the executing kernel lacks ipywidgets, which says nothing of the notebook."""
    for cell in nb.cells:
        cell.metadata.pop("execution", None)
        if cell.cell_type == "code":
            kept = [o for o in cell.outputs if not (o.output_type == "stream" and NO_WIDGETS in o.text)]
            cell.outputs = coalesced(kept)
    return nbformat.writes(nb) + "\n"


def coalesced(outputs: list) -> list:
    """Consecutive stream outputs of one name as one, each line as a terminal leaves it after its
    carriage returns (a progress bar's last state), as Jupyter shows them and a code host does not;
    a stream left blank (a bar that cleared itself) is dropped."""
    merged: list = []
    for output in outputs:
        if output.output_type == "stream" and merged and merged[-1].output_type == "stream" \
                and merged[-1].name == output.name:
            merged[-1].text += output.text
        else:
            merged.append(output)
    for output in merged:
        if output.output_type == "stream":
            output.text = "\n".join(line.rstrip("\r").rsplit("\r", 1)[-1] for line in output.text.split("\n"))
    return [o for o in merged if o.output_type != "stream" or o.text.strip()]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", default=list(NAMES), help="notebook file names (default: all)")
    args = parser.parse_args(argv)
    failed = []
    for name in args.names:
        try:
            with tempfile.TemporaryDirectory() as folder:
                text = stored(execute(name, Path(folder), **STORED.get(name, {})))
        except NotebookError as exc:
            print(exc, file=sys.stderr)
            failed.append(name)
            continue
        size = len(text.encode())
        if size > MAX_BYTES:
            print(f"{name}: {size:,} bytes with its outputs, over {MAX_BYTES:,}: not written", file=sys.stderr)
            failed.append(name)
            continue
        (NOTEBOOKS / name).write_text(text)
        print(f"{name}: stored with its outputs, {size:,} bytes")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
