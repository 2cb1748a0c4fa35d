"""The campaign's lineage figure: segments chained where each began, against hand-built records."""

import json

import pytest

from agents.curves import lineage_points, plot_lineage


def _record(path, init_steps, history):
    path.write_text(json.dumps({"init_steps": init_steps, "history": history, "stages": []}))
    return path


def _validation(steps, one_npc, queries=None):
    return {"timesteps": steps, "success_paper_tolerance": one_npc, "success_queries": queries}


def test_a_segment_is_cut_where_the_next_one_began(tmp_path):
    # the first run went on to 3M steps, but the second started from its 2M checkpoint
    first = _record(tmp_path / "a.json", None, [_validation(1_000_000, 0.1), _validation(2_000_000, 0.2),
                                                _validation(3_000_000, 0.9, 0.5)])
    second = _record(tmp_path / "b.json", 2_000_000, [_validation(500_000, 0.3, 0.4), _validation(1_000_000, 0.4)])
    points, starts = lineage_points({"a": first, "b": second})
    assert starts == [0, 2_000_000]
    assert points["one-NPC sets"] == [(1_000_000, 0.1), (2_000_000, 0.2), (2_500_000, 0.3), (3_000_000, 0.4)]
    assert points["planner queries"] == [(2_500_000, 0.4)]  # the cut 3M validation's 0.5 is not drawn
    assert points["static sets"] == []
    out = plot_lineage({"a": first, "b": second}, tmp_path / "lineage.png")
    assert out.stat().st_size > 10_000


def test_segments_out_of_order_are_refused(tmp_path):
    late = _record(tmp_path / "late.json", 5_000_000, [_validation(500_000, 0.3)])
    early = _record(tmp_path / "early.json", 1_000_000, [_validation(500_000, 0.3)])
    with pytest.raises(ValueError, match="not in lineage order"):
        lineage_points({"late": late, "early": early})
