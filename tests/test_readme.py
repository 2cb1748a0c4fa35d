"""The README teaches what is true: its Python blocks run as written, in order, in one namespace;
its commands are CI's; its links lead somewhere; it stays short enough to read."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
BENCHMARKS = ROOT / "BENCHMARKS.md"
MAX_LINES = 200


def blocks(text: str, language: str) -> list[str]:
    """The fenced code blocks of ``text`` in ``language``, in order."""
    return re.findall(rf"^```{language}\n(.*?)^```", text, flags=re.M | re.S)


def test_readme_is_at_most_200_lines():
    lines = len(README.read_text().splitlines())
    assert lines <= MAX_LINES, f"README.md has {lines} lines; move details to docs/ (at most {MAX_LINES})"


def test_readme_python_blocks_run(tmp_path, monkeypatch):
    code = blocks(README.read_text(), "python")
    assert len(code) >= 4  # the env, planning, training and the scenes
    monkeypatch.chdir(tmp_path)  # the blocks may write files (the episode's video)
    namespace: dict = {"__name__": "__readme__"}
    for i, source in enumerate(code):
        exec(compile(source, f"README.md python block {i + 1}", "exec"), namespace)


def test_readme_test_command_is_what_ci_runs():
    ci = (ROOT / ".ci" / "run").read_text().strip().splitlines()[-1]
    assert ci in blocks(README.read_text(), "bash")[1].splitlines()


def test_readme_links_lead_somewhere():
    text = README.read_text()
    benchmarks = BENCHMARKS.read_text()
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if target.startswith(("http://", "https://")):
            continue
        path, _, anchor = target.partition("#")
        assert (ROOT / path).exists(), f"README.md links {target}, which does not exist"
        if path == "BENCHMARKS.md" and anchor:
            # a hand-written anchor just above the generated section, which a rerun leaves in place
            assert f'<a name="{anchor}"></a>\n<!-- {anchor}:begin -->' in benchmarks, \
                f"BENCHMARKS.md has no anchor {anchor!r} above its section {anchor!r}"


def test_readme_names_every_shipped_policy():
    text = README.read_text()
    shipped = sorted(p.name for p in (ROOT / "agents" / "checkpoints").glob("polamp_ppo*.zip"))
    assert shipped and all(f"`{name}`" in text for name in shipped), shipped
    words = {1: "One", 2: "Two", 3: "Three", 4: "Four", 5: "Five", 6: "Six", 7: "Seven"}
    assert f"{words[len(shipped)]} PPO policies ship" in text
