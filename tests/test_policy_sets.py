"""benchmarks/policy_sets.py: its refusals, and that a set of another gear is not driven."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.fixture(scope="module")
def policy_sets():
    sys.path.insert(0, str(BENCHMARKS))
    try:
        import policy_sets
    finally:
        sys.path.remove(str(BENCHMARKS))
    return policy_sets


@pytest.mark.parametrize("flags, message", [
    (["--sets", "static,parking"], "--sets: unknown parking"),
    (["--policies", "nowhere.zip"], "--policies: no checkpoint at nowhere.zip"),
])
def test_bad_input_names_the_problem(policy_sets, flags, message, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["policy_sets.py", *flags, "--results", str(tmp_path / "r.json"),
                                      "--out", str(tmp_path / "B.md")])
    with pytest.raises(SystemExit) as caught:
        policy_sets.main()
    assert caught.value.code == 2 and message in capsys.readouterr().err
    assert not (tmp_path / "r.json").exists()


def test_a_forward_policy_is_not_driven_on_the_reverse_set(policy_sets, monkeypatch):
    from types import SimpleNamespace

    from agents.policy import REVERSE, STATIC

    monkeypatch.setattr(policy_sets, "evaluate", lambda *a, **k: pytest.fail("a set of the other gear was driven"))
    assert policy_sets.evaluate_set(STATIC, "reverse") is None
    assert policy_sets.task_set("reverse")[1]["reverse"] is True
    assert len(policy_sets.task_set("map windows")[0]) == 12
    # a reverse policy drives a forward set in its own car (as its static stage trained)
    driven = []
    monkeypatch.setattr(policy_sets, "evaluate", lambda policy, scenes, config, name: driven.append(config) or
                        SimpleNamespace(tasks=240, success_rate=0.5, collision_rate=0.1, timeout_rate=0.4,
                                                        reversed_rate=0.0))
    assert policy_sets.evaluate_set(REVERSE, "static")["success"] == 0.5
    assert driven[0]["reverse"] is True and driven[0]["goal_tolerance"]["distance"] == 0.3
