"""The planning sweep's results file (polamp/sweeps.py): what a row's resume key holds,
how rows of other settings and torn lines are met, and that the committed files still read."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from agents.policy import STATIC
from polamp import sweeps

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
QUERY = {"planner": "rrt", "scene": "map1", "task": 0, "seed": 0}


def made_row(**fields) -> dict:
    """A row as the sweep writes it, made with STATIC, 60 s, no settings, forward, on the shipped
    scene and the code's planner defaults (``fields`` over that)."""
    row = {**QUERY, "planner_name": "POLAMP-RRT", "success": True, "time_to_reach_s": 34.3, "samples": 237,
           "rollouts": 640, "runtime_s": 0.83, "trajectory_steps": 343, "message": "reached",
           **sweeps.made_with(STATIC, 60.0), **fields}
    row.setdefault("scene_sha", sweeps.scene_sha(row["scene"]))
    row.setdefault("planner_sha", sweeps.planner_sha(row["planner"], sweeps.own_settings(row["planner"],
                                                                                        row["settings"])))
    return row


def fake_result():
    """A failed plan, made up: for tests of the results file, not of planning."""
    from planners.result import PlanResult

    return PlanResult(planner="POLAMP-X", success=False, trajectory=np.zeros((0, 8)), time_to_reach=None,
                      samples=0, rollouts=0, runtime=0.0, message="fake")


def write_rows(path: Path, rows: list[dict], tail: str = "") -> Path:
    path.write_text("".join(json.dumps(r) + "\n" for r in rows) + tail)
    return path


def test_rows_resume_as_their_checkpoints_and_are_another_checkpoints_for_another(tmp_path):
    results = write_rows(tmp_path / "r.jsonl", [made_row()])
    for checkpoint in (STATIC, str(STATIC.with_suffix(""))):  # the file, named or not
        (row,) = sweeps.run_sweep([QUERY], results, checkpoint, 60.0, run=False)
        assert row["checkpoint"] == sweeps.checkpoint_id(STATIC) and row["settings"] == {}
    assert sweeps.checkpoint_id(None) != sweeps.checkpoint_id(STATIC)
    with pytest.raises(sweeps.ResultsError, match="made with other settings"):
        sweeps.run_sweep([QUERY], results, None, 60.0, run=False)


@pytest.mark.parametrize("field", sweeps.MADE_KEYS)
def test_a_row_that_does_not_say_what_made_it_is_refused(tmp_path, field):
    """No field of what made a row is guessed: a row without one is no sweep row."""
    row = {k: v for k, v in made_row().items() if k != field}
    results = write_rows(tmp_path / "r.jsonl", [made_row(seed=1), row])
    with pytest.raises(sweeps.ResultsError, match=rf"^{re.escape(str(results))}, line 2: not a sweep row .* "
                                                  rf"it lacks {field}\)$"):
        sweeps.read_rows(results)


def test_a_classical_baselines_rows_outlive_a_change_of_the_default_policy(tmp_path):
    """A*-CMP steers with no policy: its rows (made when the default was the static-stage
    policy) resume under today's default; a POLAMP planner's do not."""
    cmp_query = {**QUERY, "planner": "astar-cmp"}
    results = write_rows(tmp_path / "r.jsonl", [made_row(**cmp_query)])
    assert len(sweeps.run_sweep([cmp_query], results, None, 60.0, run=False)) == 1


def test_the_committed_results_still_report():
    path = BENCHMARKS / "results" / "static_maps.jsonl"
    rows = sweeps.read_rows(path)
    queries = [{k: r[k] for k in sweeps.QUERY_KEYS} for r in rows]
    assert len(sweeps.run_sweep(queries, path, None, 60.0, run=False)) == len(rows) > 0


def test_rows_of_another_version_of_a_scene_are_refused(tmp_path):
    """Rows made on the dynamic maps' former NPC scripts (they ended at 60 s; the shipped ones
    drive to 150 s) are neither tabulated as the shipped scenes' nor taken as done for them; a row
    naming the shipped version is. Every car count of a map reads the same file."""
    import scenarios

    query = {"planner": "rrt", "scene": "map2-dyn-20", "task": 0, "seed": 0}
    older = write_rows(tmp_path / "old.jsonl", [made_row(**query, scene_sha="2ee4290aecf11927")])
    with pytest.raises(sweeps.ResultsError, match="made on another version of map2-dyn-20 .*delete"):
        sweeps.run_sweep([query], older, STATIC, 60.0, run=False)
    shipped = sweeps.scene_sha("map2-dyn-20")
    assert shipped == sweeps.hashlib.sha256(scenarios.source("map2-dyn").read_bytes()).hexdigest()[:16]
    assert sweeps.scene_sha("map2-dyn-70") == shipped
    current = write_rows(tmp_path / "new.jsonl", [made_row(**query, scene_sha=shipped)])
    assert len(sweeps.run_sweep([query], current, STATIC, 60.0, run=False)) == 1


@pytest.mark.parametrize("run", [False, True], ids=["report-only", "run"])
@pytest.mark.parametrize("change", ["time limit", "checkpoint", "settings", "gear"])
def test_rows_of_other_settings_are_refused(tmp_path, change, run):
    """Neither tabulated under another command's header nor taken as done for it."""
    from agents.policy import SHIPPED

    results = write_rows(tmp_path / "r.jsonl", [made_row()])  # made with STATIC, 60 s, no settings, forward
    checkpoint, time_limit, settings, reverse = STATIC, 60.0, {}, False  # each case changes one of these
    if change == "time limit":
        time_limit = 30.0
    elif change == "checkpoint":
        checkpoint = SHIPPED  # the empty-stage policy, not the static one the old rows were made with
    elif change == "settings":
        settings = {"n_neighbors": 3}
    else:
        reverse = True  # the old row drove forward only
    with pytest.raises(sweeps.ResultsError) as caught:
        sweeps.run_sweep([QUERY], results, checkpoint, time_limit, run=run, settings=settings, reverse=reverse)
    message = str(caught.value)
    assert message.startswith(f"{results} holds 1 row made with other settings (checkpoint sha256 ")
    assert "--results " in message and "r-" in message
    assert results.read_text().count("\n") == 1  # untouched


def test_the_resume_key_holds_what_made_the_row(tmp_path, monkeypatch):
    """A planned row carries its checkpoint, time limit and settings; a rerun of the same
    command plans nothing; the same query with another setting is refused."""
    results = tmp_path / "r.jsonl"
    (row,) = sweeps.run_sweep([QUERY], results, None, 60.0, settings={"n_neighbors": 4})
    assert row["checkpoint"] == sweeps.checkpoint_id(None) and len(row["checkpoint"]) == 16
    assert row["time_limit"] == 60.0 and row["settings"] == {"n_neighbors": 4} and row["planner_name"] == "POLAMP-RRT"

    def no_planning(*args, **kwargs):
        raise AssertionError("a done query was planned again")

    monkeypatch.setattr(sweeps, "plan", no_planning)
    assert sweeps.run_sweep([QUERY], results, None, 60.0, settings={"n_neighbors": 4}) == [row]
    with pytest.raises(sweeps.ResultsError, match="made with other settings"):
        sweeps.run_sweep([QUERY], results, None, 60.0, settings={"n_neighbors": 5})
    with pytest.raises(sweeps.PlanningError,
                       match=r"no planner of this sweep \(astar, rrt\) has the setting 'neighbours'"):
        sweeps.run_sweep([QUERY, {**QUERY, "planner": "astar"}], results, None, 60.0, settings={"neighbours": 4})


def test_rows_made_before_a_default_changed_are_refused(tmp_path, monkeypatch):
    """A row records its planner's settings in full: when a default changes in the code, the rows
    of before are another setting's (refused, not silently mixed with the new ones)."""
    from planners import rrt

    monkeypatch.setattr(sweeps, "plan", lambda problem, planner, policy, **settings: fake_result())
    results = tmp_path / "r.jsonl"
    (row,) = sweeps.run_sweep([QUERY], results, None, 60.0)
    assert row["planner_sha"] == sweeps.planner_sha("rrt", {}) != sweeps.planner_sha("rrt", {"goal_bias": 0.3})
    monkeypatch.setattr(rrt.RRTSettings, "__init__", _with_default(rrt.RRTSettings.__init__, goal_bias=0.3))
    with pytest.raises(sweeps.ResultsError, match="a default in the code changed"):
        sweeps.run_sweep([QUERY], results, None, 60.0)


def test_every_committed_row_was_made_with_the_codes_planner_defaults():
    """Else reproduce.py calls its file stale: a default changed in the code (or a settings field
    added) changes every row's planner_sha. A setting given at its default is no other setting."""
    assert sweeps.planner_sha("rrt", {"node_speed": None}) == sweeps.planner_sha("rrt", {})
    assert sweeps.planner_sha("rrt", {"node_speed": 0.5}) != sweeps.planner_sha("rrt", {})
    checked = 0
    for path in sorted((BENCHMARKS / "results").rglob("*.jsonl")):
        for row in sweeps.read_rows(path):
            own = sweeps.own_settings(row["planner"], row["settings"])  # a sweep of rrt and astar: rrt's only
            assert row["planner_sha"] == sweeps.planner_sha(row["planner"], own), path.name
            assert row["scene_sha"] == sweeps.scene_sha(row["scene"]), path.name
            checked += 1
    assert checked > 10_000


def _with_default(init, **defaults):
    """``init`` with other defaults for the fields named (as a changed default in the code)."""
    def changed(self, *args, **kwargs):
        init(self, *args, **{**defaults, **kwargs})
    return changed


def test_a_setting_goes_to_the_planners_that_have_it(tmp_path, monkeypatch):
    """n_neighbors is RRT's: the A* queries of the same sweep plan without it."""
    calls = []
    monkeypatch.setattr(sweeps, "plan", lambda problem, planner, policy, stop_policy=None, **settings:
                        calls.append((planner, settings)) or fake_result())
    monkeypatch.setattr(sweeps, "_WARM", set())
    queries = [QUERY, {**QUERY, "planner": "astar"}, {**QUERY, "seed": 1}]
    rows = sweeps.run_sweep(queries, tmp_path / "r.jsonl", None, 60.0, settings={"n_neighbors": 3})
    warm = sweeps.WARM_UP_S  # each planner's first plan in a process is thrown away: numba compiles then
    assert calls == [("rrt", {"seed": 0, "time_limit": warm, "n_neighbors": 3}),
                     ("rrt", {"seed": 0, "time_limit": 60.0, "n_neighbors": 3}),
                     ("astar", {"seed": 0, "time_limit": warm}), ("astar", {"seed": 0, "time_limit": 60.0}),
                     ("rrt", {"seed": 1, "time_limit": 60.0, "n_neighbors": 3})]
    assert [r["settings"] for r in rows] == [{"n_neighbors": 3}] * 3  # what the sweep was given


def test_a_torn_last_line_is_dropped_with_a_warning(tmp_path, capsys):
    other = {**QUERY, "seed": 1}
    results = write_rows(tmp_path / "r.jsonl", [made_row()], tail=json.dumps(made_row(seed=1))[:40])
    assert [r["seed"] for r in sweeps.run_sweep([QUERY, other], results, STATIC, 60.0, run=False)] == [0]
    assert f"warning: {results}, line 2: dropped a torn last line" in capsys.readouterr().err
    assert results.read_text().count("\n") == 1  # reading alone leaves the file as it is


def test_a_resumed_sweep_cuts_the_torn_line_before_appending(tmp_path, monkeypatch):
    monkeypatch.setattr(sweeps, "plan", lambda *args, **kwargs: fake_result())
    other = {**QUERY, "seed": 1}
    results = write_rows(tmp_path / "r.jsonl", [made_row()], tail=json.dumps(made_row(seed=1))[:40])
    rows = sweeps.run_sweep([QUERY, other], results, STATIC, 60.0)
    assert [r["seed"] for r in rows] == [0, 1] and rows[1]["message"] == "fake"
    assert [json.loads(line)["seed"] for line in results.read_text().splitlines()] == [0, 1]


def test_a_complete_last_row_without_its_newline_is_kept(tmp_path, monkeypatch):
    """... and the next row goes on a line of its own."""
    monkeypatch.setattr(sweeps, "plan", lambda *args, **kwargs: fake_result())
    results = tmp_path / "r.jsonl"
    results.write_text(json.dumps(made_row()))  # no newline
    assert len(sweeps.run_sweep([QUERY, {**QUERY, "seed": 1}], results, STATIC, 60.0)) == 2
    assert [json.loads(line)["seed"] for line in results.read_text().splitlines()] == [0, 1]


def test_a_torn_line_inside_the_file_is_an_error_naming_file_and_line(tmp_path):
    torn = '{"planner": "rr\n'
    results = write_rows(tmp_path / "r.jsonl", [made_row()], tail=torn + json.dumps(made_row(seed=1)) + "\n")
    with pytest.raises(sweeps.ResultsError,
                       match=rf"^{re.escape(str(results))}, line 2: not a JSON row, and not the last"):
        sweeps.run_sweep([QUERY], results, STATIC, 60.0, run=False)


def run_tune(*flags: str):
    import subprocess
    import sys

    return subprocess.run([sys.executable, str(BENCHMARKS / "tune_map1.py"), *flags], capture_output=True, text=True,
                          timeout=300)


def test_the_tuning_benchmark_names_an_unknown_variant():
    out = run_tune("--variants", "former,wider_goal", "--report-only")
    assert out.returncode != 0 and "unknown wider_goal" in out.stderr


def test_the_tuning_benchmark_tabulates_each_variants_own_file(tmp_path):
    """--report-only reads each variant's file, whose rows must be made with that variant's
    settings, and plans nothing."""
    from agents.policy import DYNAMIC

    def rows(settings):
        made = {**sweeps.made_with(DYNAMIC, 60.0, settings), "scene_sha": sweeps.scene_sha("map1")}
        return [made_row(task=0, **made), made_row(task=1, **{**made, "success": False})]

    flags = ("--report-only", "--tasks", "2", "--repeats", "1", "--results", str(tmp_path), "--out",
             str(tmp_path / "B.md"))
    tag = sweeps.checkpoint_id(DYNAMIC)[:8]
    # a variant states the tuned settings in full (the former defaults' cone, its own goal bias)
    write_rows(tmp_path / f"bias0-{tag}.jsonl", rows({"goal_cone": [math.pi / 4, math.pi / 2], "goal_bias": 0.0}))
    out = run_tune("--variants", "bias0", *flags)
    assert out.returncode == 0, out.stderr
    assert re.search(r"\| bias0 \| POLAMP-RRT \| `\{\"goal_cone\": \[0.785\d+, 1.570\d+\], \"goal_bias\": 0.0\}` "
                     r"\| 2 of 2 \| 50.0 % \|", out.stdout)
    assert f"tune_map1-{tag}:begin" in (tmp_path / "B.md").read_text()  # one section per policy
    write_rows(tmp_path / f"bias0.2-{tag}.jsonl", rows({}))  # rows of other settings under this variant
    out = run_tune("--variants", "bias0.2", *flags)
    assert out.returncode != 0 and "other settings" in out.stderr


def test_a_table_names_the_policy_its_polamp_rows_steered_with(report):
    import hashlib

    from agents.policy import DYNAMIC, STATIC

    sha = hashlib.sha256(DYNAMIC.read_bytes()).hexdigest()[:16]
    assert report.policy_note([{"planner": "rrt-dwa"}, {"planner": "rrt"}], None) == (
        f" Policy: `agents/checkpoints/{DYNAMIC.name}` (sha256 {sha}).")
    assert hashlib.sha256(STATIC.read_bytes()).hexdigest()[:16] in report.policy_note([{"planner": "astar"}], STATIC)
    assert report.policy_note([{"planner": "rrt-dwa"}, {"planner": "astar-cmp"}], None) == ""  # no policy steers
    static = hashlib.sha256(STATIC.read_bytes()).hexdigest()[:16]
    assert report.policy_note([{"planner": "rrt"}], None, STATIC) == (
        f" Policy: `agents/checkpoints/{DYNAMIC.name}` (sha256 {sha}); stop policy "
        f"`agents/checkpoints/{STATIC.name}` (sha256 {static}).")


def test_the_reverse_table_counts_gear_changes_and_splits_by_forward_feasibility(tmp_path):
    """lot-stalls task 0 has a forward path, task 1 none (benchmarks/results/lot_stalls.json): with
    --reverse the table gives the SR on each kind and the gear changes of the successes."""
    import subprocess
    import sys

    made = {**sweeps.made_with(None, 20.0, reverse=True), "scene_sha": sweeps.scene_sha("lot-stalls")}
    query = {"planner": "astar-cmp", "scene": "lot-stalls", "seed": 0}
    write_rows(tmp_path / "r.jsonl", [made_row(**query, task=0, gear_changes=1, **made),
                                      made_row(**query, task=1, gear_changes=3, **made),
                                      made_row(**query, task=2, success=False, gear_changes=0, **made)])
    out = subprocess.run([sys.executable, str(BENCHMARKS / "static_maps.py"), "--planners", "astar-cmp", "--maps",
                          "lot-stalls", "--reverse", "--tasks", "3", "--time-limit", "20", "--report-only",
                          "--results", str(tmp_path / "r.jsonl"), "--out", str(tmp_path / "B.md")],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "| lot-stalls | A*-CMP | 3 | 66.7 % | 50.0 % of 2 | 100.0 % of 1 | 2.00, 3 | - % of 0 |" in out.stdout
    section = (tmp_path / "B.md").read_text()
    assert "static_maps-astar-cmp-on-lot-stalls-reverse:begin" in section
    assert "`python benchmarks/static_maps.py --planners astar-cmp --maps lot-stalls --time-limit 20 --reverse`" \
        in section


def test_a_stop_policy_goes_to_the_stopping_planners_and_into_the_resume_key(tmp_path, monkeypatch):
    """--stop-checkpoint: the rrt and astar queries are planned with it (A*-CMP's without), each
    row records its sha, and a rerun without it (or with another) is refused, not mixed."""
    from agents.policy import SHIPPED

    calls = []
    monkeypatch.setattr(sweeps, "plan", lambda problem, planner, policy, stop_policy=None, **settings:
                        calls.append((planner, stop_policy)) or fake_result())
    monkeypatch.setattr(sweeps, "_WARM", set())
    results, stops = tmp_path / "r.jsonl", {"node_speed": 0.5}
    queries = [QUERY, {**QUERY, "planner": "astar-cmp"}]
    rows = sweeps.run_sweep(queries, results, STATIC, 60.0, settings=stops, stop_checkpoint=SHIPPED)
    assert [planner for planner, _ in calls] == ["rrt", "rrt", "astar-cmp", "astar-cmp"]  # each warmed up first
    assert calls[0][1] is calls[1][1] is not None and calls[2][1] is calls[3][1] is None  # A*-CMP takes none
    assert np.array_equal(calls[0][1].weights[0], sweeps.policy_net(SHIPPED).weights[0])  # the stop policy's
    assert not np.array_equal(calls[0][1].weights[0], sweeps.policy_net(STATIC).weights[0])
    assert all(r["stop_checkpoint"] == sweeps.checkpoint_id(SHIPPED) for r in rows)
    assert sweeps.run_sweep(queries, results, STATIC, 60.0, settings=stops, stop_checkpoint=SHIPPED) == rows
    for other in (None, STATIC):
        with pytest.raises(sweeps.ResultsError, match="made with other settings") as caught:
            sweeps.run_sweep(queries, results, STATIC, 60.0, settings=stops, stop_checkpoint=other)
        assert f"stop policy sha256 {sweeps.checkpoint_id(SHIPPED)}" in str(caught.value)
    with pytest.raises(sweeps.PlanningError, match="set node_speed"):
        sweeps.run_sweep([QUERY], tmp_path / "n.jsonl", STATIC, 60.0, stop_checkpoint=SHIPPED)
    with pytest.raises(sweeps.PlanningError, match="takes a stop policy"):
        sweeps.run_sweep([queries[1]], tmp_path / "c.jsonl", STATIC, 60.0, stop_checkpoint=SHIPPED)
