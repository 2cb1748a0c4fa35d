"""``polamp``: one console command with sub-commands.

    polamp video [--out episode.mp4] [--seed 0] [--scene NAME] [--steps 300] [--checkpoint X.zip]
    polamp train [--run runs/polamp] [--stages empty,static,dynamic] [--algo ppo|ddpg] [--no-orientation] ...
    polamp train --seeds 0,1,2 [--backend local|ray] [--ray-address auto] --run runs/x   # runs/x/seed-<k>
    polamp evaluate [--checkpoint X.zip] [--tasks fragment0-val,...] [--json out.json]
    polamp plan [--map map2] [--npcs 20 | --static] [--scene NAME] [--task 0] [--reverse]
                [--planner rrt|astar|rrt+wait|astar+wait|astar-cmp|rrt-es|rrt-dwa|rl-rrt|sst|rrtx-dubins] [--out plan]
                [--no-video]
    polamp reproduce [--smoke] [--report-only] [--out DIR] [--results DIR] [--sweeps NAMES]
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
    policy, driver = None, "random actions (give --checkpoint X.zip to drive a policy)"
    if args.checkpoint is not None:
        from agents.evaluate import sb3_policy
        from agents.policy import CheckpointError, check_spaces, load_policy, trained_env_config
        from polamp_env.config import default_config, resolve, spaces

        try:
            model = load_policy(args.checkpoint)
            config.update(trained_env_config(model) or {})  # observe as the policy was trained to
            check_spaces(model, *spaces(resolve(default_config(), config)), args.checkpoint)
        except CheckpointError as exc:
            print(f"polamp video: {exc}", file=sys.stderr)
            return 2
        policy, driver = sb3_policy(model), f"the policy {args.checkpoint}"
    print(f"polamp video: driving {driver}")
    env = gym.make("polamp-parking-v0", render_mode="rgb_array", config=config)
    summary = record_episode(env, args.out, policy=policy, seed=args.seed, progress=True)
    env.close()
    print(json.dumps({"driver": driver, **summary}, indent=2))
    return 0


def _train(args: argparse.Namespace) -> int:
    import math

    from agents.settings import train_settings
    from agents.train import train

    try:  # the other algorithm's options do not apply to this one's settings
        settings = train_settings(
            args.algo, n_envs=args.envs, batch_size=args.batch_size, n_epochs=args.epochs,
            learning_rate=args.learning_rate, final_learning_rate=args.final_learning_rate,
            eval_every=args.eval_every, stage_budget=args.stage_budget, seed=args.seed,
            stages=tuple(args.stages.split(",")), curriculum=not args.no_curriculum, extra=json.loads(args.env_config),
            gamma=args.gamma, ent_coef=args.ent_coef, normalize_reward=args.normalize_reward,
            goal_bearing=math.radians(args.goal_bearing),
            init_from=None if args.init_from is None else str(args.init_from), critic_warmup=args.critic_warmup,
            start_tolerance=args.start_tolerance, orientation=not args.no_orientation,
            buffer_size=args.buffer_size, learning_starts=args.learning_starts, gradient_steps=args.gradient_steps,
            action_noise=args.action_noise, bc_demos=None if args.bc_demos is None else str(args.bc_demos),
            bc_steps=args.bc_steps)
    except ValueError as exc:
        print(f"polamp train: {exc}", file=sys.stderr)
        return 2
    if args.seeds is None:
        if args.backend != "local" or args.ray_address is not None:
            print("polamp train: --backend and --ray-address go with --seeds (one run folder per seed)",
                  file=sys.stderr)
            return 2
        state = train(args.run, settings)
        print(json.dumps(state["stages"], indent=2))
        return 0
    from polamp.ray_backend import RayMissing, require_ray
    from polamp.seeds import train_seeds

    try:
        seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
        if args.backend == "ray":
            require_ray()
        states = train_seeds(args.run, seeds, settings, backend=args.backend, ray_address=args.ray_address)
    except (ValueError, RayMissing) as exc:
        print(f"polamp train: {exc}", file=sys.stderr)
        return 2
    print(json.dumps({f"seed-{s}": state["stages"] for s, state in states.items()}, indent=2))
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    import math

    import polamp_env.config as env_config
    from agents.evaluate import evaluate, sb3_policy
    from agents.policy import check_spaces, load_policy, trained_env_config

    model = load_policy(args.checkpoint)
    # the env the checkpoint records it was trained in, or --env-config's for one that records none
    extra = json.loads(args.env_config) or trained_env_config(model) or {}
    config = env_config.resolve(env_config.default_config(), extra)
    check_spaces(model, *env_config.spaces(config), args.checkpoint or "the shipped policy")
    tolerance = {"distance": args.distance, "heading": math.radians(args.heading)}
    result = evaluate(sb3_policy(model), args.tasks, {**extra, "max_steps": args.steps, "goal_tolerance": tolerance})
    print(result.table())
    if args.json:
        Path(args.json).write_text(result.to_json() + "\n")
        print(f"wrote {args.json}")
    return 0


def _curves(args: argparse.Namespace) -> int:
    from agents.curves import plot_curves, plot_lineage

    runs = dict(item.split("=", 1) if "=" in item else (Path(item).name, item) for item in args.runs)
    if args.lineage and args.max_steps is not None:
        raise SystemExit("polamp curves: --lineage draws every segment in full; leave out --max-steps")
    print(plot_lineage(runs, args.out) if args.lineage else plot_curves(runs, args.out, args.max_steps))
    return 0


def _imitate(args: argparse.Namespace) -> int:
    from polamp.imitate import ImitationSettings, imitate

    env = json.loads(args.env_config)
    settings = ImitationSettings(stage=args.stage, tasks_per_set=args.tasks_per_set,
                                 tasks_per_stage=args.tasks_per_stage, epochs=args.epochs,
                                 expert_time_limit=args.expert_time_limit,
                                 learning_rate=args.learning_rate, env=tuple(sorted(env.items())),
                                 init_from=None if args.init_from is None else str(args.init_from), seed=args.seed)
    imitate(args.run, settings)
    return 0


def _ship(args: argparse.Namespace) -> int:
    from agents.policy import CHECKPOINTS, SHIPPED
    from agents.ship import ship

    out = SHIPPED if args.out is None else CHECKPOINTS / args.out
    try:
        record = ship(args.run, args.stage, command=args.command, out=out, latest=args.latest, replace=args.replace)
    except (FileNotFoundError, FileExistsError) as exc:
        print(f"polamp ship: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(record["validation_of_this_file"], indent=2))
    return 0


def _plan(args: argparse.Namespace) -> int:
    import time

    from planners import PlanningError, prepare

    if args.scene is not None and (args.map is not None or args.npcs is not None or args.static):
        print("polamp plan: --scene names the scene itself; leave out --map, --npcs and --static", file=sys.stderr)
        return 2
    if args.scene is not None:
        scene = args.scene
    else:
        base = args.map or "map2"
        scene = base if args.static else f"{base}-dyn-{20 if args.npcs is None else args.npcs}"
    given = {"max_samples": args.max_samples, "wait": args.wait, "node_speed": args.node_speed,
             "goal_bias": args.goal_bias, "metric": args.metric}
    settings = dict(seed=args.seed, time_limit=args.time_limit, progress=True,
                    **{k: v for k, v in given.items() if v is not None})
    try:  # everything that can be refused is, before the (long) search
        query = prepare(args.planner, scene, args.task, policy=args.checkpoint, stop_policy=args.stop_checkpoint,
                        reverse=args.reverse, **settings)
        _output_folder(args.out)
    except (PlanningError, KeyError) as exc:
        print(f"polamp plan: {exc.args[0] if isinstance(exc, KeyError) else exc}", file=sys.stderr)
        return 2
    problem = query.problem
    try:
        # a first plan, thrown away, compiles the kernels (or loads them from numba's cache), so that
        # runtime_s is the search's own
        started = time.perf_counter()
        query.run(time_limit=min(COMPILE_PLAN_S, args.time_limit), progress=False)
        compile_s = time.perf_counter() - started
        result = query.run()
    except PlanningError as exc:
        print(f"polamp plan: {exc}", file=sys.stderr)
        return 2
    metrics = {"scene": scene, "task": args.task, "npcs": len(problem.npcs), "reverse": args.reverse}
    for key, value in result.metrics().items():
        metrics[key] = round(value, 3) if isinstance(value, float) else value
        if key == "runtime_s":
            metrics["compile_s"] = round(compile_s, 3)
    print(json.dumps(metrics, indent=2))
    from planners.show import plot_plan, replay

    written = [plot_plan(problem, result, args.out / "plan.png")]
    result.to_json(problem, args.out / "plan.json")
    written.append(args.out / "plan.json")
    if result.success:
        video = None if args.no_video else args.out / "plan.mp4"
        summary = replay(problem, result, video, tolerance=query.settings.tolerance)
        written += [] if video is None else [video]
        print(f"replayed in polamp-parking-v0: success {summary['is_success']}, collision {summary['is_collision']}, "
              f"largest state difference {summary['largest_state_difference']:.2g}")
    print("wrote " + ", ".join(str(p) for p in written))
    return 0 if result.success else 1


COMPILE_PLAN_S = 0.5  # s of search in polamp plan's thrown-away first plan


def _output_folder(path: Path) -> None:
    """Make the output folder now: a path that cannot be one would otherwise be found only
    after the search, and the plan lost."""
    from planners import PlanningError

    if path.exists() and not path.is_dir():
        raise PlanningError(f"--out {path} exists and is not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # a parent is a file, no permission, ...
        raise PlanningError(f"--out {path}: cannot make the folder ({exc.strerror})") from exc


def _reproduce(args: argparse.Namespace, rest: list[str]) -> int:
    """Run benchmarks/reproduce.py with the arguments after ``reproduce``. The benchmark scripts
    are not a package (they import their siblings by name), so this needs a source checkout: an
    editable install (pip install -e .) finds it beside the ``polamp`` package."""
    import subprocess

    script = Path(__file__).resolve().parents[1] / "benchmarks" / "reproduce.py"
    if not script.is_file():
        print(f"polamp reproduce: no {script}: it runs the benchmark scripts of a source checkout, so install "
              "the package from a clone with pip install -e .", file=sys.stderr)
        return 2
    return subprocess.run([sys.executable, str(script), *rest]).returncode


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="polamp", description="POLAMP: learned steering for kinodynamic planning")
    sub = parser.add_subparsers(dest="command", required=True)
    video = sub.add_parser("video", help="drive one episode of polamp-parking-v0 (a policy, or random actions) "
                                         "and save it as a video")
    video.add_argument("--out", type=Path, default=Path("episode.mp4"), help=".mp4 or .gif (default: episode.mp4)")
    video.add_argument("--seed", type=int, default=0)
    video.add_argument("--scene", default=None, help="a shipped scene name (default: the empty 40 x 40 m task sampler)")
    video.add_argument("--steps", type=int, default=300, help="episode step limit")
    video.add_argument("--checkpoint", type=Path, default=None,
                       help="an SB3 checkpoint to drive, in the env it records (default: random actions)")
    video.set_defaults(handler=_video)

    train = sub.add_parser("train", help="curriculum-train the PPO (or DDPG) steering policy (rerun to resume)")
    train.add_argument("--algo", choices=("ppo", "ddpg"), default="ppo",
                       help="ppo (POLAMP's, default) or ddpg (the paper's RL-RRT baseline)")
    train.add_argument("--no-orientation", action="store_true",
                       help="success ignores the goal's heading (the paper's w/o-theta DDPG agents)")
    train.add_argument("--run", type=Path, default=Path("runs/polamp"), help="run folder (checkpoints, logs)")
    train.add_argument("--stages", default="empty,static,dynamic",
                       help="comma-separated, in order, of empty, static, dynamic, traffic, queries, dense (forward; "
                            "dense: queries with 5-30 cars in place of traffic's 0-10) or reverse-near, reverse, "
                            "reverse-corridor, lots, lot-arcs, lot-stops (reverse gear; static joins them with "
                            "--env-config '{\"reverse\": true}')")
    train.add_argument("--envs", type=int, default=128)
    train.add_argument("--batch-size", type=int, default=256, help="PPO minibatch")
    train.add_argument("--epochs", type=int, default=5, help="PPO epochs per rollout")
    train.add_argument("--gamma", type=float, default=0.99)
    train.add_argument("--learning-rate", type=float, default=3e-4)
    train.add_argument("--final-learning-rate", type=float, default=1e-4,
                       help="the rate at the schedule's last tolerance step, 0.3 m (default 1e-4)")
    train.add_argument("--ent-coef", type=float, default=0.0)
    train.add_argument("--normalize-reward", action="store_true", help="train on rewards scaled by VecNormalize")
    train.add_argument("--eval-every", type=int, default=500_000)
    train.add_argument("--stage-budget", type=int, default=30_000_000)
    train.add_argument("--seed", type=int, default=0)
    train.add_argument("--no-curriculum", action="store_true", help="train on the last stage only, from scratch")
    train.add_argument("--init-from", type=Path, default=None,
                       help="start a new run from this checkpoint (its observation may be a prefix of the run's)")
    train.add_argument("--critic-warmup", type=int, default=0,
                       help="steps at the start of a new run that train only the critic (after --init-from)")
    train.add_argument("--bc-demos", type=Path, default=None,
                       help="PPO: keep cloning these demonstrations (polamp imitate's demos.npz) during training")
    train.add_argument("--bc-steps", type=int, default=0,
                       help="PPO with --bc-demos: cloning steps (batches of --batch-size) before each rollout")
    train.add_argument("--start-tolerance", type=float, default=None,
                       help="start each stage's tolerance schedule at this distance, m (1, 0.6, 0.45 or 0.3; "
                            "default: 1)")
    train.add_argument("--goal-bearing", type=float, default=45.0,
                       help="empty stage: goals within this many degrees of the start heading (180: all around)")
    train.add_argument("--env-config", default="{}",
                       help='JSON env config for training, e.g. {"reward_weights": [...]}')
    train.add_argument("--buffer-size", type=int, default=300_000, help="DDPG: replay buffer, transitions")
    train.add_argument("--learning-starts", type=int, default=10_000, help="DDPG: random steps before learning")
    train.add_argument("--gradient-steps", type=int, default=16,
                       help="DDPG: gradient steps per vec-env step (of --envs transitions)")
    train.add_argument("--action-noise", type=float, default=0.1,
                       help="DDPG: std of the Gaussian exploration noise on the [-1, 1] actions")
    train.add_argument("--seeds", default=None,
                       help="comma-separated, e.g. 0,1,2: one run per seed in RUN/seed-<k> (each resumable as a "
                            "single run; --seed is then unused)")
    train.add_argument("--backend", choices=("local", "ray"), default="local",
                       help="with --seeds: local trains the seeds one after another (default), ray as Ray tasks "
                            "side by side (pip install \"polamp[ray]\")")
    train.add_argument("--ray-address", default=None,
                       help="with --backend ray: the cluster to join (auto or host:port; default: a local Ray "
                            "instance); every node must see --run")
    train.set_defaults(handler=_train)

    ev = sub.add_parser("evaluate", help="success, collision and time to goal of a checkpoint on a task set")
    ev.add_argument("--checkpoint", type=Path, default=None, help="SB3 .zip (default: the shipped policy)")
    ev.add_argument("--tasks", default=",".join(f"fragment{k}-val" for k in range(12)),
                    help="scene names, comma separated (default: the 12 static validation sets)")
    ev.add_argument("--distance", type=float, default=0.3, help="goal tolerance, m")
    ev.add_argument("--heading", type=float, default=10.0, help="goal tolerance, degrees")
    ev.add_argument("--steps", type=int, default=300, help="episode step limit")
    ev.add_argument("--json", type=Path, default=None, help="also write the result as JSON")
    ev.add_argument("--env-config", default="{}",
                    help='JSON env options to evaluate in, e.g. {"reverse": true} (default: the ones the '
                         'checkpoint records it was trained with)')
    ev.set_defaults(handler=_evaluate)

    curves = sub.add_parser("curves", help="plot the learning curves of training runs to a PNG")
    curves.add_argument("runs", nargs="+", help="run folders, optionally as label=folder")
    curves.add_argument("--out", type=Path, default=Path("curves.png"))
    curves.add_argument("--max-steps", type=float, default=None, help="cut every run at this many steps")
    curves.add_argument("--lineage", action="store_true",
                        help="the runs are one campaign's segments, in order: draw every validation set along it")
    curves.set_defaults(handler=_curves)

    imit = sub.add_parser("imitate", help="behaviour-clone the policy from A*-CMP's demonstrations (then fine-tune "
                                          "with polamp train --init-from RUN/bc.zip)")
    imit.add_argument("--run", type=Path, required=True, help="run folder (demonstrations, bc.zip, record.json)")
    imit.add_argument("--stage", default="dynamic",
                      help="the curriculum stage whose training tasks the expert solves, or several joined by commas")
    imit.add_argument("--tasks-per-set", type=int, default=150)
    imit.add_argument("--tasks-per-stage", type=int, default=None, help="at most this many expert tasks a stage")
    imit.add_argument("--expert-time-limit", type=float, default=5.0, help="seconds of search per expert task")
    imit.add_argument("--epochs", type=int, default=30)
    imit.add_argument("--learning-rate", type=float, default=3e-4)
    imit.add_argument("--init-from", type=Path, default=None, help="start from this checkpoint's weights")
    imit.add_argument("--seed", type=int, default=0)
    imit.add_argument("--env-config", default="{}", help="JSON env options of the training env")
    imit.set_defaults(handler=_imitate)

    ship = sub.add_parser("ship", help="copy a run's best checkpoint into the package, with its record")
    ship.add_argument("--run", type=Path, required=True)
    ship.add_argument("--stage", default="empty")
    ship.add_argument("--command", required=True, help="the command that made the run (for the record)")
    ship.add_argument("--out", default=None, help="file name under agents/checkpoints (default: polamp_ppo.zip)")
    ship.add_argument("--latest", action="store_true",
                      help="copy the run's latest.zip, not its best: a campaign's resume point for the next machine")
    ship.add_argument("--replace", action="store_true",
                      help="ship a best over a better shipped one of the same stage (refused otherwise)")
    ship.set_defaults(handler=_ship)
    plan = sub.add_parser("plan",
                          help="plan with POLAMP on a map with moving cars; write plan.png, plan.json, plan.mp4",
                          description="Plan one query and print its metrics: runtime_s is the search's, compile_s "
                                      "a first, thrown-away plan's (numba compiles the kernels then, or loads them "
                                      "from its cache)")
    plan.add_argument("--map", default=None, help="map1, map2 or map3 (default: map2)")
    plan.add_argument("--npcs", type=int, default=None,
                      help="moving cars: a shipped set of 0-70 in steps of 10, on map2 and map3 (default: 20)")
    plan.add_argument("--static", action="store_true", help="the map's static tasks, no moving cars (map1-3)")
    plan.add_argument("--scene", default=None,
                      help="any shipped scene by name instead of --map/--npcs, e.g. lot-stalls (scenarios.available())")
    plan.add_argument("--reverse", action="store_true",
                      help="allow reverse gear (the env's reverse: True): astar-cmp drives backwards; rrt and astar "
                           "need a reverse-trained --checkpoint, and a reverse-trained one needs --reverse")
    plan.add_argument("--task", type=int, default=0, help="task index in the scene")
    plan.add_argument("--planner", default="rrt",
                      help="rrt or astar (the paper's), rrt+wait or astar+wait (may stand 2 s among moving cars), "
                           "astar-cmp (the paper's A*-CMP baseline: no policy), rrt-es and rrt-dwa (its RRT-ES and "
                           "RRT-DWA baselines: RRT with a classical steer, no policy), rl-rrt (its RL-RRT: RRT with a "
                           "DDPG policy, --checkpoint required), sst and rrtx-dubins (its SST* "
                           "and RRTX-Dubins baselines on OMPL: pip install \"polamp[ompl]\"; no policy)")
    plan.add_argument("--wait", type=float, default=None,
                      help="among moving cars, let the planner stop and stand this many seconds before a steer "
                           "(default: 0 for rrt and astar, the paper's planners; 2 for the +wait forms)")
    plan.add_argument("--node-speed", type=float, default=None,
                      help="rrt and astar: reach every intermediate state at most this fast (m/s), so that each is a "
                           "place to change gear (with --reverse and a policy trained to stop, stage lot-stops; "
                           "default: any speed, the paper's)")
    plan.add_argument("--stop-checkpoint", type=Path, default=None,
                      help="rrt and astar, with --node-speed: a second policy, trained to stop (the shipped parking "
                           "policy, agents/checkpoints/polamp_ppo_lots.zip), that steers every extension again, to "
                           "a stop; the tree then holds moving nodes and stops (default: none)")
    plan.add_argument("--goal-bias", type=float, default=None,
                      help="rrt: the share of samples drawn in the goal's approach cone (default 0, the paper's)")
    plan.add_argument("--metric", default=None,
                      help="rrt: the nearest-node metric, turn (distance plus the turn to face the sample, the "
                           "default) or reeds_shepp (the Reeds-Shepp path length to the sample's pose; for --reverse)")
    plan.add_argument("--seed", type=int, default=0)
    plan.add_argument("--checkpoint", type=Path, default=None,
                      help="SB3 .zip (default: the shipped moving-car policy, polamp_ppo_dynamic.zip; rl-rrt "
                           "needs a DDPG one)")
    plan.add_argument("--time-limit", type=float, default=60.0, help="seconds of search")
    plan.add_argument("--max-samples", type=int, default=None,
                      help="N_max (default: the planner's own: 1500 for rrt, 3000 for rrt-es and sst, 100000 for "
                           "astar-cmp; rrtx-dubins has none)")
    plan.add_argument("--out", type=Path, default=Path("plan"), help="output folder")
    plan.add_argument("--no-video", action="store_true",
                      help="skip plan.mp4 (rendering it takes most of a warm run's time); the plan is still replayed")
    plan.set_defaults(handler=_plan)
    sub.add_parser("reproduce", add_help=False,
                   help="run or resume the paper's sweeps and write its tables and figures (benchmarks/reproduce.py; "
                        "its options, e.g. --smoke, --report-only, --out DIR: polamp reproduce --help)")
    args, rest = parser.parse_known_args(argv)
    if args.command == "reproduce":
        return _reproduce(args, rest)
    if rest:
        parser.error(f"unrecognized arguments: {' '.join(rest)}")
    return args.handler(args)


if __name__ == "__main__":
    sys.exit(main())
