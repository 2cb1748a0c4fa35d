"""Offscreen frames are real pictures with or without a video driver; videos come back readable."""

import os
import subprocess
import sys

import imageio.v2 as imageio
import numpy as np
import pytest

from polamp_env.video import record_episode, save_video
from tests.conftest import make_env

SCENE = dict(map_size=[40, 40], obstacles=[[30, 30, 0.5, 6, 3]], start=[8, 8, 0.4, 0, 0], goal=[25, 14, 0, 0, 0],
             npcs=[{"state": [30, 8, 2.5, 1.0, 0], "controls": [[0.2, 0.1]]}])


def frame_colors(frame: np.ndarray) -> set:
    return {tuple(c) for c in frame.reshape(-1, 3)[::7]}


def test_rgb_array_frame_shows_the_scene():
    import gymnasium as gym
    env = gym.make("polamp-parking-v0", render_mode="rgb_array", config=SCENE)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (640, 640, 3) and frame.dtype == np.uint8
    colors = frame_colors(frame)
    from polamp_env import render
    for color in (render.BOX, render.ROBOT, render.NPC, render.BEAM, render.GROUND):
        assert color in colors, color
    env.step(np.array([1.0, 0.0]))
    assert not np.array_equal(env.render(), frame)  # the picture follows the state


@pytest.mark.parametrize("driver", [None, "dummy"])
def test_headless_frames_are_not_blank_with_any_driver(driver):
    env = {k: v for k, v in os.environ.items() if k != "SDL_VIDEODRIVER"}
    if driver:
        env["SDL_VIDEODRIVER"] = driver
    code = ("import gymnasium as gym, polamp_env, numpy as np; "
            "e = gym.make('polamp-parking-v0', render_mode='rgb_array'); "
            "e.reset(seed=0); f = e.render(); print(f.shape, len(np.unique(f.reshape(-1, 3), axis=0)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    shape, n_colors = out.stdout.strip().rsplit(" ", 1)
    assert shape == "(640, 640, 3)" and int(n_colors) > 5


def test_human_mode_draws_to_a_window():
    import gymnasium as gym
    env = gym.make("polamp-parking-v0", render_mode="human")  # SDL_VIDEODRIVER=dummy in conftest
    env.reset(seed=0)
    assert env.render() is None
    env.step(np.zeros(2))
    env.close()


@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_video_export_round_trips(tmp_path, suffix):
    import gymnasium as gym
    env = gym.make("polamp-parking-v0", render_mode="rgb_array", config=dict(SCENE, max_steps=12))
    summary = record_episode(env, tmp_path / f"episode{suffix}", seed=0)
    frames = [f for f in imageio.get_reader(str(tmp_path / f"episode{suffix}"))]  # list() trips on len() == inf
    assert len(frames) == summary["steps"] + 1 == 13
    assert frames[0].shape[:2] == (640, 640)
    assert frames[-1][..., :3].std() > 10


def test_video_errors_name_the_problem(tmp_path):
    with pytest.raises(ValueError, match="no frames"):
        save_video([], tmp_path / "x.mp4")
    with pytest.raises(ValueError, match="unknown video format '.avi'"):
        save_video([np.zeros((16, 16, 3), np.uint8)], tmp_path / "x.avi")
    with pytest.raises(ValueError, match="rgb_array"):
        record_episode(make_env(), tmp_path / "x.mp4")
