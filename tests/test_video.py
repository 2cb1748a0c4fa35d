"""A first run without surprises: ``polamp_env.video`` after ``import polamp_env``, and ``polamp
video`` says what drives the car: a checkpoint's policy, or random actions."""

from __future__ import annotations

import json
import subprocess
import sys

from agents.policy import SHIPPED
from polamp.cli import main


def test_video_module_is_an_attribute_after_import_polamp_env():
    # a fresh interpreter: another test may have imported polamp_env.video already
    code = ("import sys, polamp_env; assert 'polamp_env.video' not in sys.modules; "
            "print(polamp_env.video.record_episode.__name__)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "record_episode"


def summary_of(printed: str) -> dict:
    return json.loads(printed[printed.index("{"):])


def test_video_without_checkpoint_says_it_drives_random_actions(tmp_path, capsys):
    assert main(["video", "--steps", "3", "--out", str(tmp_path / "r.gif")]) == 0
    printed = capsys.readouterr().out
    assert "driving random actions" in printed
    assert summary_of(printed)["driver"].startswith("random actions")
    assert (tmp_path / "r.gif").stat().st_size > 0


def test_video_with_checkpoint_drives_that_policy(tmp_path, capsys):
    # the empty-stage policy reaches this sampled goal well within 300 steps; random actions seldom do
    assert main(["video", "--checkpoint", str(SHIPPED), "--out", str(tmp_path / "p.mp4")]) == 0
    printed = capsys.readouterr().out
    assert f"driving the policy {SHIPPED}" in printed
    summary = summary_of(printed)
    assert summary["is_success"] and summary["steps"] < 300
    assert (tmp_path / "p.mp4").stat().st_size > 10_000


def test_video_refuses_a_missing_checkpoint(tmp_path, capsys):
    assert main(["video", "--checkpoint", str(tmp_path / "none.zip"), "--out", str(tmp_path / "x.mp4")]) == 2
    assert "no checkpoint at" in capsys.readouterr().err
    assert not (tmp_path / "x.mp4").exists()
