"""The reference pages follow the code: every env config key with its default, every planner and
every field of its settings with its default, every key of the scene file format.

A new config key, planner or setting without a row in its page fails here, and so does a row
whose key is gone or whose default no longer matches.
"""

from __future__ import annotations

import ast
import math
import re
from dataclasses import MISSING, fields
from pathlib import Path

import pytest

from polamp_env.config import default_config

DOCS = Path(__file__).resolve().parents[1] / "docs"
README = DOCS.parent / "README.md"
ENV_PAGE, PLANNER_PAGE, SCENE_PAGE = DOCS / "env-config.md", DOCS / "planner-settings.md", DOCS / "scene-format.md"
CODE = re.compile(r"`([^`]*)`")


def tables(text: str) -> list[tuple[list[str], list[list[str]]]]:
    """The markdown tables of ``text``: (header cells, body rows of cells)."""
    found, block = [], []
    for line in text.splitlines() + [""]:
        if line.startswith("|"):
            block.append([c.strip() for c in line.strip().strip("|").split("|")])
        elif block:
            if len(block) >= 2 and set("".join(block[1])) <= set("-: "):
                found.append((block[0], block[2:]))
            block = []
    return found


def rows(text: str, first: str) -> dict[str, list[str]]:
    """Rows of the tables whose first header cell is ``first``, by the name in their first cell's
    backticks; each name once."""
    out: dict[str, list[str]] = {}
    for header, body in tables(text):
        if header[0] != first:
            continue
        for cells in body:
            name = CODE.fullmatch(cells[0])
            assert name, f"a {first} row without a `name` first: {cells}"
            assert name.group(1) not in out, f"{name.group(1)} has two rows"
            out[name.group(1)] = cells
    return out


def sections(text: str) -> dict[str, str]:
    """The text under each '## ' heading, keyed by the heading's first `name`."""
    out = {}
    for part in re.split(r"^## ", text, flags=re.M)[1:]:
        name = CODE.search(part.splitlines()[0])
        if name:
            out[name.group(1)] = part
    return out


def value(text: str):
    """A default as the docs write it: a Python literal, where ``pi`` may appear (``pi / 12``)."""
    def ev(node):
        if isinstance(node, ast.Constant):
            return node.value
        if isinstance(node, (ast.List, ast.Tuple)):
            return [ev(e) for e in node.elts]
        if isinstance(node, ast.Name) and node.id == "pi":
            return math.pi
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            return -ev(node.operand)
        if isinstance(node, ast.BinOp):
            ops = {ast.Div: lambda a, b: a / b, ast.Mult: lambda a, b: a * b, ast.Add: lambda a, b: a + b,
                   ast.Sub: lambda a, b: a - b}
            return ops[type(node.op)](ev(node.left), ev(node.right))
        raise ValueError(f"not a default the docs may write: {ast.dump(node)}")
    return ev(ast.parse(text, mode="eval").body)


def same(documented, actual) -> bool:
    """Equal, with numbers to 1e-12 (``pi / 12`` for its float), lists and tuples alike, and True
    not taken for 1."""
    if isinstance(actual, bool) or isinstance(documented, bool):
        return documented is actual
    if isinstance(actual, (int, float)) and isinstance(documented, (int, float)):
        return math.isclose(documented, actual, rel_tol=1e-12, abs_tol=1e-15) and \
            isinstance(documented, int) == isinstance(actual, int)
    if isinstance(actual, (list, tuple)) and isinstance(documented, list):
        return len(documented) == len(actual) and all(same(d, a) for d, a in zip(documented, actual))
    return documented == actual


def default_cell(cells: list[str]) -> str:
    code = CODE.fullmatch(cells[1])
    assert code, f"{cells[0]}: the default cell must be one `literal`, got {cells[1]!r}"
    return code.group(1)


def flatten(config: dict, prefix: str = "") -> dict:
    out = {}
    for key, v in config.items():
        if isinstance(v, dict):
            out.update(flatten(v, f"{prefix}{key}."))
        else:
            out[prefix + key] = v
    return out


# ---------------------------------------------------------------------------- env config
def test_env_config_page_has_every_key_with_its_default():
    from polamp_env.envs.parking import PolampParkingEnv

    config = flatten(PolampParkingEnv.default_config())
    assert config == flatten(default_config())  # highway-env's keys that survive are ours too
    documented = rows(ENV_PAGE.read_text(), "key")
    missing = sorted(set(config) - set(documented))
    assert not missing, f"config keys without a row in {ENV_PAGE.name}: {missing}"
    stale = sorted(set(documented) - set(config))
    assert not stale, f"rows in {ENV_PAGE.name} for keys the config no longer has: {stale}"
    wrong = {k: (default_cell(documented[k]), config[k]) for k in config
             if not same(value(default_cell(documented[k])), config[k])}
    assert not wrong, f"defaults in {ENV_PAGE.name} that differ from the code (documented, actual): {wrong}"


def test_env_config_page_names_every_reward_term():
    from polamp_env.core import REWARD_TERMS

    terms = rows(ENV_PAGE.read_text(), "term")
    assert list(terms) == list(REWARD_TERMS)  # in the order of reward_weights


# ---------------------------------------------------------------------------- planners
def _field_default(f):
    return f.default_factory() if f.default is MISSING and f.default_factory is not MISSING else f.default


def test_planner_page_has_every_planner():
    from planners.registry import PLANNERS

    documented = rows(PLANNER_PAGE.read_text(), "name")
    missing = sorted(set(PLANNERS) - set(documented))
    assert not missing, f"planners in planners.registry.PLANNERS without a row in {PLANNER_PAGE.name}: {missing}"
    stale = sorted(set(documented) - set(PLANNERS))
    assert not stale, f"rows in {PLANNER_PAGE.name} for planners PLANNERS no longer has: {stale}"
    for name, spec in PLANNERS.items():
        cells = " ".join(documented[name])
        assert f"`{spec.settings.__name__}`" in cells, f"{name}: its row must name its settings type"
        for key, v in spec.implied.items():
            assert f"`{key} = {v!r}`" in cells, f"{name}: its row must give the implied setting `{key} = {v!r}`"


def _settings_types():
    from planners.registry import PLANNERS

    return sorted({spec.settings for spec in PLANNERS.values()}, key=lambda t: t.__name__)


@pytest.mark.parametrize("settings_type", _settings_types(), ids=lambda t: t.__name__)
def test_planner_page_has_every_setting_with_its_default(settings_type):
    """Each field in the section of its settings type, or of a base type it inherits from (a
    field whose default a subclass changes must be in the subclass's section)."""
    by_section = {name: rows(text, "field") for name, text in sections(PLANNER_PAGE.read_text()).items()}
    mro = [t.__name__ for t in settings_type.__mro__]
    assert settings_type.__name__ in by_section, f"{PLANNER_PAGE.name} has no '## `{settings_type.__name__}`' section"
    problems = []
    for f in fields(settings_type):
        where = next((name for name in mro if f.name in by_section.get(name, {})), None)
        if where is None:
            problems.append(f"{f.name}: no row in the section of {' or '.join(n for n in mro if n != 'object')}")
            continue
        cell = default_cell(by_section[where][f.name])
        if not same(value(cell), _field_default(f)):
            problems.append(f"{f.name}: documented `{cell}` (in {where}), the code says {_field_default(f)!r}")
    own = set(by_section[settings_type.__name__])
    stale = sorted(own - {f.name for f in fields(settings_type)})
    problems += [f"{name}: a row for a field {settings_type.__name__} does not have" for name in stale]
    assert not problems, f"{PLANNER_PAGE.name}, {settings_type.__name__}:\n" + "\n".join(problems)


# ---------------------------------------------------------------------------- scene files
def test_scene_format_page_has_every_key():
    from scenarios import io

    text = SCENE_PAGE.read_text()
    documented = set(rows(text, "key"))  # the tables of the top level, a task and an NPC
    for keys in (io.SCENE_KEYS, io.TASK_KEYS, io.NPC_KEYS):
        missing = sorted(set(keys) - documented)
        assert not missing, f"scene file keys read by scenarios/io.py without a row in {SCENE_PAGE.name}: {missing}"
    stale = sorted(documented - set(io.SCENE_KEYS + io.TASK_KEYS + io.NPC_KEYS))
    assert not stale, f"rows in {SCENE_PAGE.name} for keys scenarios/io.py does not read: {stale}"
    assert f'"{io.FORMAT}"' in text and f'"version": {io.VERSION}' in text


def test_readme_links_the_reference_pages():
    readme = README.read_text()
    for page in (ENV_PAGE, PLANNER_PAGE, SCENE_PAGE):
        assert f"(docs/{page.name})" in readme, f"README.md does not link docs/{page.name}"
