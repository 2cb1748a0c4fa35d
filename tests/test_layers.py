"""The import graph of our packages: imports point down the layers only (scenarios < polamp_env <
agents < planners < polamp < benchmarks), no two modules import each other (through however many
others, an import inside a function included), no module imports another package's private
(underscore) name, and no package edits ``sys.path``.

Every module is parsed, not imported: ``import x`` and ``from x import y`` anywhere in it (at the
top, in a function, under ``if TYPE_CHECKING``), and ``importlib.import_module("x")`` with a literal
name. ``from pkg import name`` is an edge to ``pkg.name`` when that is a module, else to ``pkg``
(its ``__init__``, which runs to give the name).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ("scenarios", "polamp_env", "agents", "planners", "polamp", "benchmarks")
PACKAGES = LAYERS[:-1]  # benchmarks/ is scripts that import each other as top-level modules


def modules(root: Path, packages: tuple[str, ...] = PACKAGES) -> dict[str, Path]:
    """Every module of ``packages`` under ``root``, by dotted name."""
    found = {}
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return found


def imports(name: str, path: Path) -> list[tuple[str, str, int]]:
    """(module imported, name taken from it or "", line) for each import in the module ``name``."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(alias.name, "", node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from the package, up level - 1
                anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            found += [(base, alias.name, node.lineno) for alias in node.names]
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
              and node.func.attr == "import_module" and node.args and isinstance(node.args[0], ast.Constant)
              and isinstance(node.args[0].value, str)):
            found.append((node.args[0].value, "", node.lineno))
    return sorted(found, key=lambda f: f[2])


def private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def layer(module: str, scripts: set[str]) -> int | None:
    """The layer of an imported module (benchmarks: a script's name), None for a third party's."""
    top = module.split(".")[0]
    if top in PACKAGES:
        return LAYERS.index(top)
    return LAYERS.index("benchmarks") if top in scripts else None


def graph(root: Path, packages: tuple[str, ...] = PACKAGES) -> tuple[dict[str, set[str]], list[str]]:
    """The module graph of ``packages`` (edges to our modules only), and what breaks the rules
    other than a cycle: an upward import, a private name of another package, ``sys.path``."""
    ours = modules(root, packages)
    scripts = {p.stem for p in (root / "benchmarks").glob("*.py")}
    edges: dict[str, set[str]] = {m: set() for m in ours}
    problems = []
    for name, path in ours.items():
        where = path.relative_to(root)
        if "sys.path" in path.read_text():
            problems.append(f"{where}: sys.path (a package finds its modules by being installed)")
        mine = LAYERS.index(name.split(".")[0])
        for module, taken, line in imports(name, path):
            target = f"{module}.{taken}" if f"{module}.{taken}" in ours else module
            below = layer(target, scripts)
            if below is not None and below > mine:
                problems.append(f"{where}:{line}: imports {target} from a higher layer "
                                f"({LAYERS[below]} over {LAYERS[mine]})")
            if below is not None and target.split(".")[0] != name.split(".")[0]:
                hidden = [part for part in target.split(".")[1:] + ([taken] if target == module and taken else [])
                          if private(part)]
                if hidden:
                    problems.append(f"{where}:{line}: imports {module}{'.' + taken if taken else ''}, private to "
                                    f"{target.split('.')[0]}")
            if target in ours and target != name:
                edges[name].add(target)
    return edges, list(dict.fromkeys(problems))  # one line per import statement, however many names it takes


def cycles(edges: dict[str, set[str]]) -> list[tuple[list[str], list[str]]]:
    """Each strongly connected group of modules (Tarjan): its modules, and one cycle through the
    first of them as a path back to it."""
    index, low, stack, on, groups = {}, {}, [], set(), []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while not group or group[-1] != v:
                group.append(stack.pop())
                on.discard(group[-1])
            if len(group) > 1:
                groups.append(set(group))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return sorted((sorted(group), _path_back(min(group), edges, group)) for group in groups)


def _path_back(start: str, edges: dict[str, set[str]], group: set[str]) -> list[str]:
    """The shortest path from ``start`` back to itself inside ``group`` (breadth first)."""
    came = {start: None}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(edges[v] & group):
                if w == start:
                    path = [v]
                    while came[path[-1]] is not None:
                        path.append(came[path[-1]])
                    return [start, *reversed(path[:-1]), start]
                if w not in came:
                    came[w] = v
                    nxt.append(w)
        frontier = nxt
    raise AssertionError(f"no cycle through {start}")


def test_imports_point_down_and_take_no_private_name_and_no_package_edits_sys_path():
    _, problems = graph(ROOT)
    assert not problems, "\n".join(problems)


def test_no_module_imports_itself_through_others():
    found = cycles(graph(ROOT)[0])
    assert not found, "import cycles:\n" + "\n".join(f"{len(group)} modules ({', '.join(group)}), e.g. "
                                                      f"{' -> '.join(path)}" for group, path in found)


@pytest.fixture
def tree(tmp_path: Path) -> Path:
    """A made-up tree of the five packages with one of each fault (and a script)."""
    files = {
        "scenarios/__init__.py": "",
        "scenarios/maps.py": "def load():\n    from polamp_env import config  # lazy, and upward\n",
        "polamp_env/__init__.py": "from polamp_env.config import DEFAULTS\n",
        "polamp_env/config.py": "import numpy\nDEFAULTS = {}\n_SECRET = 1\n",
        "polamp_env/_kernels.py": "",
        "agents/__init__.py": "",
        "agents/train.py": "from polamp_env.config import _SECRET, DEFAULTS\nfrom polamp_env import _kernels\n",
        "planners/__init__.py": "from .api import plan\n",
        "planners/api.py": "def plan():\n    from planners.rrt import RRT\n",
        "planners/rrt.py": "from . import api\nfrom planners.api import plan\nRRT = 1\n",
        "polamp/__init__.py": "",
        "polamp/cli.py": "import sys\nsys.path.insert(0, 'benchmarks')\nimport report\n"
                         "import importlib\nimportlib.import_module('polamp.sweeps')\n",
        "polamp/sweeps.py": "def f():\n    from polamp import cli\n",
        "benchmarks/report.py": "",
    }
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    return tmp_path


def test_the_checks_find_each_fault(tree):
    edges, problems = graph(tree)
    assert problems == [
        "scenarios/maps.py:2: imports polamp_env.config from a higher layer (polamp_env over scenarios)",
        "agents/train.py:1: imports polamp_env.config._SECRET, private to polamp_env",
        "agents/train.py:2: imports polamp_env._kernels, private to polamp_env",
        "polamp/cli.py: sys.path (a package finds its modules by being installed)",
        "polamp/cli.py:3: imports report from a higher layer (benchmarks over polamp)",
    ]
    assert edges["planners"] == {"planners.api"} and edges["planners.rrt"] == {"planners.api"}
    assert edges["polamp_env"] == {"polamp_env.config"} and "numpy" not in edges["polamp_env.config"]
    assert cycles(edges) == [
        (["planners.api", "planners.rrt"], ["planners.api", "planners.rrt", "planners.api"]),  # a lazy import counts
        (["polamp.cli", "polamp.sweeps"], ["polamp.cli", "polamp.sweeps", "polamp.cli"]),  # so does import_module
    ]
