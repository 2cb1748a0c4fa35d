"""Video export with no display: MP4 through imageio-ffmpeg, GIF for notebooks."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import gymnasium as gym
import imageio.v2 as imageio
import numpy as np
from tqdm.auto import tqdm


def save_video(frames: Sequence[np.ndarray], path: str | Path, fps: float = 10.0) -> Path:
    """Write (H, W, 3) uint8 frames to ``path``; the suffix (.mp4 or .gif) picks the format."""
    path = Path(path)
    if len(frames) == 0:
        raise ValueError(f"no frames to write to {path}")
    path.parent.mkdir(parents=True, exist_ok=True)
    suffix = path.suffix.lower()
    if suffix == ".mp4":
        with imageio.get_writer(path, fps=fps, codec="libx264", quality=7, macro_block_size=16,
                                ffmpeg_log_level="error") as writer:
            for frame in frames:
                writer.append_data(np.asarray(frame, dtype=np.uint8))
    elif suffix == ".gif":
        imageio.mimsave(path, [np.asarray(f, dtype=np.uint8) for f in frames], duration=1000.0 / fps, loop=0)
    else:
        raise ValueError(f"unknown video format {suffix!r} for {path}: use .mp4 or .gif")
    return path


def record_episode(env: gym.Env, path: str | Path, policy: Callable[[np.ndarray], np.ndarray] | None = None,
                   seed: int | None = None, max_steps: int | None = None, progress: bool = False) -> dict:
    """Drive one episode (random actions when ``policy`` is None), save it as a video.

    ``env`` must have ``render_mode="rgb_array"``. Returns the episode's summary.
    """
    if env.render_mode != "rgb_array":
        raise ValueError(f'record_episode needs an env made with render_mode="rgb_array", got {env.render_mode!r}')
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    frames = [env.render()]
    total, steps = 0.0, 0
    bar = tqdm(total=max_steps or env.unwrapped.config["max_steps"], desc="episode", unit="step", disable=not progress)
    while True:
        action = env.action_space.sample() if policy is None else policy(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        frames.append(env.render())
        total += reward
        steps += 1
        bar.update()
        if terminated or truncated or (max_steps is not None and steps >= max_steps):
            break
    bar.close()
    fps = env.metadata.get("render_fps", 10)
    save_video(frames, path, fps=fps)
    return {"path": str(path), "steps": steps, "return": total, "is_success": bool(info["is_success"]),
            "is_collision": bool(info["is_collision"])}
