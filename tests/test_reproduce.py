"""benchmarks/reproduce.py: its one-minute ``--smoke`` run plans tiny sweeps into a scratch folder and
writes the paper's static table, dynamic figure and its table there, leaving the repository's
results and BENCHMARKS.md alone; bad input is refused with a message, before anything is planned."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS = ROOT / "benchmarks"


def untouched() -> bool:
    """Nothing of the smoke run in the repository: no results file, figure or BENCHMARKS.md section of its
    sweeps or its report (the committed files may change meanwhile: other sweeps append to them)."""
    smoke = "rrt+astar-cmp"
    stray = [*(BENCHMARKS / "results").glob(f"*{smoke}*"), *(ROOT / "docs" / "planning").glob(f"*{smoke}*")]
    text = (ROOT / "BENCHMARKS.md").read_text()
    return not stray and f"{smoke}:begin" not in text and "reproduce.py --smoke" not in text


def test_smoke_writes_the_three_artefacts_and_nothing_of_the_repository(tmp_path):
    assert untouched()
    done = subprocess.run([sys.executable, str(BENCHMARKS / "reproduce.py"), "--smoke", "--out", str(tmp_path)],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert untouched()
    assert sorted(p.name for p in (tmp_path / "results").glob("*.jsonl")) == [
        "dynamic_maps-rrt+astar-cmp.jsonl", "static_maps-rrt+astar-cmp.jsonl"]
    for png in ("paper_static.png", "paper_dynamic.png"):
        assert (tmp_path / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and (tmp_path / png).stat().st_size > 10_000
    text = (tmp_path / "BENCHMARKS.md").read_text()
    assert "<!-- reproduction:begin -->" in text and "python benchmarks/reproduce.py --smoke" in text
    for m in ("map1", "map2", "map3"):  # the paper's layout: POLAMP-RRT is 100 in every relative column
        assert f"| {m} | POLAMP-RRT | " in text and f"| {m} | A*-CMP | " in text
        assert f"| {m} | RL-RRT | - / " in text  # the paper's numbers only: not built here
    assert "| 100 / 100 | 100 / 100 | 100 / 100 | 1 | 5 |" in text
    assert "| map | planner | metric | 0 cars | 20 cars |" in text
    for m in ("map2", "map3"):
        for metric in ("SR, % (queries)", "TTR, s", "samples"):
            assert f"| {m} | POLAMP-RRT | {metric} |" in text and f"| {m} | A*-CMP | {metric} |" in text
    # the DDPG table: the paper's SR beside ours, none in the scratch results
    assert "| pi^st_w/o-theta | no | no | - | 99 | " in text and "| pi^dyn_w-theta | yes | yes | - | 22 | " in text

    # --report-only regenerates the same section from the scratch results without planning
    again = subprocess.run([sys.executable, str(BENCHMARKS / "reproduce.py"), "--smoke", "--report-only", "--out",
                            str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert again.returncode == 0, again.stderr[-2000:]
    assert (tmp_path / "BENCHMARKS.md").read_text() == text


def test_bad_input_is_refused_with_a_message(reproduce, tmp_path, capsys):
    for argv, message in ((["--report-only", "--results", str(tmp_path / "nowhere")], "no such folder"),
                          (["--sweeps", "static_maps,bogus"], "--sweeps: unknown bogus"),
                          (["--smoke", "--sweeps", "static_maps"], "choose from static_maps-rrt+astar-cmp"),
                          (["--report-only", "--bogus"], "unrecognized arguments: --bogus")):
        with pytest.raises(SystemExit) as exc:
            reproduce.main(argv)
        assert exc.value.code == 2 and message in capsys.readouterr().err
    (tmp_path / "file").write_text("")
    with pytest.raises(SystemExit):
        reproduce.main(["--report-only", "--out", str(tmp_path / "file")])
    assert "not a folder" in capsys.readouterr().err


def test_a_results_file_made_otherwise_is_refused_before_planning(reproduce, tmp_path, capsys):
    import json

    from polamp.sweeps import checkpoint_id, planner_sha, scene_sha

    row = {"planner": "rrt", "scene": "map1", "task": 0, "seed": 0, "success": False, "time_to_reach_s": None,
           "samples": 0, "rollouts": 0, "runtime_s": 1.0, "message": "", "checkpoint": checkpoint_id(None),
           "time_limit": 60.0, "settings": {}, "reverse": False, "scene_sha": scene_sha("map1"),
           "planner_sha": planner_sha("rrt", {})}
    (tmp_path / "static_maps-rrt+astar-cmp.jsonl").write_text(json.dumps(row) + "\n")  # the smoke's runs at 5 s
    with pytest.raises(SystemExit) as exc:
        reproduce.main(["--smoke", "--out", str(tmp_path), "--results", str(tmp_path)])
    assert exc.value.code == 2 and "time_limit 60.0 (this sweep: 5.0)" in capsys.readouterr().err


def test_a_sweep_with_planner_settings_passes_them_and_refuses_rows_without(reproduce, tmp_path):
    import json

    from polamp import sweeps

    (lots,) = [s for s in reproduce.SWEEPS if s.settings and s.maps == ("lot-stalls",)]
    settings = '{"node_speed": 0.5, "goal_bias": 0.1, "metric": "reeds_shepp", "max_samples": 3000}'
    assert lots.flags()[-5:] == ["--stop-checkpoint", "agents/checkpoints/polamp_ppo_lots.zip", "--settings", settings,
                                 "--reverse"]
    assert f"--settings '{settings}'" in lots.command()  # as a shell takes it
    stop = sweeps.checkpoint_id(reproduce.ROOT / lots.stop_checkpoint)
    row = {"planner": "rrt", "scene": "lot-stalls", "task": 0, "seed": 0, "success": False, "time_to_reach_s": None,
           "samples": 0, "rollouts": 0, "runtime_s": 1.0, "message": "", "time_limit": 60.0, "reverse": True,
           "checkpoint": sweeps.checkpoint_id(reproduce.ROOT / lots.checkpoint), "settings": {},
           "stop_checkpoint": stop, "scene_sha": sweeps.scene_sha("lot-stalls"),
           "planner_sha": sweeps.planner_sha("rrt", json.loads(settings))}
    path = tmp_path / "rows.jsonl"
    path.write_text(json.dumps(row) + "\n")
    expected = ("rows with settings {} (this sweep: {'node_speed': 0.5, 'goal_bias': 0.1, 'metric': 'reeds_shepp', "
                "'max_samples': 3000})")
    assert any(expected in p for p in reproduce.check(lots, path))
    path.write_text(json.dumps({**row, "settings": json.loads(settings)}) + "\n")
    assert reproduce.check(lots, path) == []
    # rows made without the stop policy are another sweep's
    path.write_text(json.dumps({**row, "settings": json.loads(settings), "stop_checkpoint": None}) + "\n")
    assert any(f"rows with stop_checkpoint None (this sweep: {stop})" in p for p in reproduce.check(lots, path))


def test_the_sweeps_name_the_committed_results_files(reproduce):
    """Each committed results file is one of the sweeps', and those sweeps would resume it."""
    names = {s.name: s for s in reproduce.SWEEPS}
    for path in sorted((BENCHMARKS / "results").glob("*_maps*.jsonl")):
        assert path.stem in names, f"{path.name}: no sweep of reproduce.py writes it"
        assert reproduce.check(names[path.stem], path) == [], path.name


def test_polamp_reproduce_runs_the_script():
    done = subprocess.run([sys.executable, "-m", "polamp.cli", "reproduce", "--report-only", "--results", "/nowhere"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "--results /nowhere: no such folder" in done.stderr


def test_the_papers_tables_take_the_papers_rows_only_and_one_series_per_setting(reproduce, tmp_path):
    """A classical baseline's rows made under two default policies are one series (its motion owes
    nothing to the policy); a sweep on lot-stalls with reverse gear stays out of the paper's tables."""
    import json

    from polamp import sweeps

    paper = reproduce.paper

    def row(planner, scene, task, checkpoint, reverse=False):
        return {"planner": planner, "scene": scene, "task": task, "seed": 0, "success": True, "time_to_reach_s": 30.0,
                "samples": 100, "rollouts": 100, "runtime_s": 1.0, "checkpoint": checkpoint, "time_limit": 60.0,
                "settings": {}, "reverse": reverse, "scene_sha": sweeps.scene_sha(scene),
                "planner_sha": sweeps.planner_sha(planner, {})}

    dwa = [row("rrt-dwa", "map1", 0, "aaaa"), row("rrt-dwa", "map1", 1, "bbbb")]
    lot = [row("rrt", "lot-stalls", 0, "cccc", reverse=True)]
    for name, rows in (("static_maps-rrt-dwa", dwa), ("static_maps-on-lot-stalls-reverse", lot)):
        (tmp_path / f"{name}.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    results = paper.load(tmp_path)
    assert [p.name for p in results.files["static_maps"]] == ["static_maps-rrt-dwa.jsonl"]
    assert list(results.static) == ["RRT-DWA"] and len(results.static["RRT-DWA"]) == 2


def test_rl_rrt_sweeps_steer_with_the_shipped_dynamic_agent_with_the_goal_heading(reproduce):
    """The paper's RL-RRT steered with pi^dyn_w-theta; both its sweeps name that agent's shipped file."""
    rl = [s for s in reproduce.SWEEPS if s.planners == ("rl-rrt",)]
    assert sorted(s.kind for s in rl) == ["dynamic_maps", "static_maps"]
    assert {s.checkpoint for s in rl} == {"agents/checkpoints/ddpg/ddpg-dynamic.zip"}
    assert all(s.repeats for s in rl) and all(s.time_limit == 60 for s in rl)


def test_a_sweep_whose_policy_is_not_shipped_waits_and_is_listed_as_not_run(reproduce, tmp_path, monkeypatch, capsys):
    waiting = reproduce.Sweep("static_maps", ("rl-rrt",), repeats=1, tasks=1, checkpoint="agents/checkpoints/none.zip")
    assert reproduce.unshipped(waiting) == ["agents/checkpoints/none.zip"]
    assert reproduce.unshipped(reproduce.SMOKE[0]) == []
    monkeypatch.setattr(reproduce, "SWEEPS", (waiting,))
    # named on its own it is refused; with all sweeps it waits and the rest run (here: none)
    with pytest.raises(SystemExit) as exc:
        reproduce.main(["--sweeps", waiting.name, "--results", str(tmp_path), "--out", str(tmp_path)])
    assert exc.value.code == 2 and "static_maps-rl-rrt needs agents/checkpoints/none.zip" in capsys.readouterr().err
    assert reproduce.main(["--results", str(tmp_path), "--out", str(tmp_path)]) == 0
    assert "static_maps-rl-rrt waits: agents/checkpoints/none.zip is not shipped yet" in capsys.readouterr().out
    assert not list(tmp_path.glob("*.jsonl"))
    text = (tmp_path / "BENCHMARKS.md").read_text()
    assert "Not run yet (no results file): `python benchmarks/static_maps.py --planners rl-rrt" in text
    assert "(its policy is not shipped yet: agents/checkpoints/none.zip)" in text
