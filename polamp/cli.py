"""``polamp``: one console command with sub-commands.

    polamp video [--out episode.mp4] [--seed 0] [--scene NAME] [--steps 300]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _video(args: argparse.Namespace) -> int:
    import gymnasium as gym

    import polamp_env  # noqa: F401
    from polamp_env.video import record_episode

    config = {"max_steps": args.steps}
    if args.scene:
        config["scene"] = args.scene
    env = gym.make("polamp-parking-v0", render_mode="rgb_array", config=config)
    summary = record_episode(env, args.out, policy=None, seed=args.seed, progress=True)
    env.close()
    print(json.dumps(summary, indent=2))
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="polamp", description="POLAMP: learned steering for kinodynamic planning")
    sub = parser.add_subparsers(dest="command", required=True)
    video = sub.add_parser("video", help="drive one random-action episode of polamp-parking-v0 and save it as a video")
    video.add_argument("--out", type=Path, default=Path("episode.mp4"), help=".mp4 or .gif (default: episode.mp4)")
    video.add_argument("--seed", type=int, default=0)
    video.add_argument("--scene", default=None, help="a shipped scene name (default: the empty 40 x 40 m task sampler)")
    video.add_argument("--steps", type=int, default=300, help="episode step limit")
    video.set_defaults(run=_video)
    args = parser.parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
