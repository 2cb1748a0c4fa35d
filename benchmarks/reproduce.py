"""The paper's experiments in one command: its sweeps run or resumed, then its tables and figures.

It runs or resumes every sweep the paper's results need, then regenerates its static table (in the
paper's layout), its dynamic figure and that figure's table from the results files alone.

    python benchmarks/reproduce.py                  # every sweep (days on 2 cores), then the report
    python benchmarks/reproduce.py --report-only    # the report from the results written so far
    python benchmarks/reproduce.py --smoke --out /tmp/smoke   # a one-minute version, nothing of the repo touched
    polamp reproduce ...                            # the same, from an editable install

The sweeps are ``static_maps.py`` and ``dynamic_maps.py``, each run with the flags its committed
results file in benchmarks/results/ was made with (``SWEEPS``), so a rerun resumes those files; a file
whose rows were made otherwise (another checkpoint, time limit, settings or more seeds) is refused
before anything is planned. RL-RRT's sweeps steer with a DDPG agent that ``polamp train --algo ddpg``
trains (``RL_RRT_POLICY``): until it is shipped they wait, and the report lists them as not run.

The report is a BENCHMARKS.md section (``reproduction``) and two PNGs under
docs/planning/ (``paper_static.png``, ``paper_dynamic.png``); ``--out DIR`` puts all three in DIR
instead. Its formulas are benchmarks/paper.py's, which notebooks/reproduction.ipynb uses too.

``--smoke`` sweeps 1 task per map with POLAMP-RRT and A*-CMP (1 seed, 5 s each; 0 and 20 cars) into
DIR/results and writes the report into DIR (default: a new temporary folder).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import shlex
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import ddpg_table
import dynamic_maps
import paper
import static_maps
from planners import PLANNERS
from polamp.sweeps import (
    DEFAULT_TIME_LIMIT,
    ResultsError,
    checkpoint_id,
    own_settings,
    planner_sha,
    read_rows,
    scene_sha,
)
from report import BENCHMARKS_MD, ROOT, shown, write_section

BENCHMARKS = Path(__file__).resolve().parent
RESULTS = BENCHMARKS / "results"
FIGURES = ROOT / "docs" / "planning"
SECTION = "reproduction"
ALL_COUNTS = "0,10,20,30,40,50,60,70"
NEEDS_OMPL = ("sst", "rrtx-dubins")


@dataclass(frozen=True)
class Sweep:
    """One run of a sweep script: its planners and the flags that change its results (None: the
    script's default). Its results file is named as the script names it."""

    kind: str  # "static_maps" or "dynamic_maps"
    planners: tuple[str, ...]
    repeats: int | None = None
    wait_repeats: int | None = None
    tasks: int | None = None
    counts: str | None = None
    time_limit: float = DEFAULT_TIME_LIMIT
    maps: tuple[str, ...] | None = None  # other scenes than the script's maps (lot-stalls)
    reverse: bool = False
    checkpoint: str | None = None  # the policy, if not the planners' default
    stop_checkpoint: str | None = None  # the stop policy (--stop-checkpoint), if any
    settings: str | None = None  # the planners' settings as JSON (--settings), if not their defaults

    @property
    def planner_settings(self) -> dict:
        return json.loads(self.settings) if self.settings else {}

    @property
    def module(self):
        return static_maps if self.kind == "static_maps" else dynamic_maps

    @property
    def name(self) -> str:
        """The results file's stem and the script's BENCHMARKS.md section."""
        other = {"maps": self.maps} if self.maps else {}
        return static_maps.results_name(self.planners, self.module.PLANNERS, self.module.DEFAULT, self.kind,
                                        reverse=self.reverse, **other)

    def flags(self) -> list[str]:
        out = [] if tuple(self.planners) == self.module.DEFAULT else ["--planners", ",".join(self.planners)]
        for flag, value in (("--repeats", self.repeats), ("--wait-repeats", self.wait_repeats),
                            ("--tasks", self.tasks), ("--counts", self.counts)):
            if value is not None:
                out += [flag, str(value)]
        out += [] if self.time_limit == DEFAULT_TIME_LIMIT else ["--time-limit", f"{self.time_limit:g}"]
        out += ["--maps", ",".join(self.maps)] if self.maps else []
        out += ["--checkpoint", self.checkpoint] if self.checkpoint else []
        out += ["--stop-checkpoint", self.stop_checkpoint] if self.stop_checkpoint else []
        out += ["--settings", self.settings] if self.settings else []
        return out + (["--reverse"] if self.reverse else [])

    def command(self) -> str:
        return " ".join([f"python benchmarks/{self.kind}.py", *map(shlex.quote, self.flags())])

    def seeds(self, planner: str) -> int | None:
        """Seeds per task the script gives ``planner`` (None: the script's default, not checked)."""
        if self.kind == "static_maps":
            return self.repeats if planner in static_maps.SEEDED else 1
        if planner == "rrt+wait":
            return self.wait_repeats
        return self.repeats if planner in ("rrt", *dynamic_maps.BASELINES) else 1


# how the reverse sweeps plan: the policy, its stop policy and the planners' settings
REVERSE_PLANNING = dict(checkpoint="agents/checkpoints/polamp_ppo_reverse.zip",
                        stop_checkpoint="agents/checkpoints/polamp_ppo_lots.zip",
                        settings='{"node_speed": 0.5, "goal_bias": 0.1, "metric": "reeds_shepp", "max_samples": 3000}')


# RL-RRT steers with the paper's pi^dyn_w-theta: the DDPG agent trained among moving cars with the goal's heading
# ("due to the poor performance of pi^dyn_w-theta the RL-RRT algorithm did not show good results"). Its sweeps
# wait until that agent is shipped (docs/training/ddpg.md trains it)
RL_RRT_POLICY = next(a for a in ddpg_table.AGENTS if a.dynamic and a.orientation).shipped

# the paper's sweeps, each with the flags its results file in benchmarks/results/ was (or is being) made with;
# the baselines not yet run get their script's defaults (60 s, 5 seeds static, 10 among moving cars)
SWEEPS = (
    Sweep("static_maps", ("rrt", "astar"), repeats=5),
    Sweep("static_maps", ("astar-cmp",), time_limit=20),
    Sweep("static_maps", ("rrt-es",), repeats=5),
    Sweep("static_maps", ("rrt-dwa",), repeats=5),
    Sweep("static_maps", ("sst",), repeats=5),
    # not in the paper's static table (it runs RRTX among moving cars only); one seed, as each query
    # replans for up to its 60 s
    Sweep("static_maps", ("rrtx-dubins",), repeats=1),
    Sweep("dynamic_maps", ("rrt", "astar", "rrt+wait", "astar+wait"), repeats=10, wait_repeats=3, counts=ALL_COUNTS),
    Sweep("dynamic_maps", ("astar-cmp",), counts=ALL_COUNTS, time_limit=20),
    Sweep("dynamic_maps", ("rrt-dwa",), repeats=10, counts=ALL_COUNTS),
    Sweep("dynamic_maps", ("rrtx-dubins",), repeats=10, counts=ALL_COUNTS),
    # the paper's N_max of 1,500 for RL-RRT, as for POLAMP-RRT (RRTSettings' default)
    Sweep("static_maps", ("rl-rrt",), repeats=5, checkpoint=RL_RRT_POLICY),
    Sweep("dynamic_maps", ("rl-rrt",), repeats=10, counts=ALL_COUNTS, checkpoint=RL_RRT_POLICY),
    # not the paper's: the parking lot with stalls and Map1-3 with reverse gear, the reverse policy driving and
    # the parking policy stopping each extension (docs/training/reverse.md measures why these settings)
    Sweep("static_maps", ("rrt", "astar"), repeats=5, maps=("lot-stalls",), reverse=True, **REVERSE_PLANNING),
    Sweep("static_maps", ("rrt", "astar"), repeats=5, reverse=True, **REVERSE_PLANNING),
)
SMOKE = (
    Sweep("static_maps", ("rrt", "astar-cmp"), repeats=1, tasks=1, time_limit=5),
    Sweep("dynamic_maps", ("rrt", "astar-cmp"), repeats=1, tasks=1, counts="0,20", time_limit=5),
)


def unshipped(sweep: Sweep) -> list[str]:
    """The policy files ``sweep`` plans with that are not there yet (an agent still training)."""
    return [f for f in (sweep.checkpoint, sweep.stop_checkpoint) if f is not None and not (ROOT / f).exists()]


def check(sweep: Sweep, path: Path) -> list[str]:
    """Why ``sweep`` would not resume the results file at ``path`` (nothing if it would, or if
    there is no file yet): rows of another checkpoint, time limit, settings, planner, more seeds
    or another version of a scene."""
    rows = read_rows(path)
    problems = []
    shipped = checkpoint_id(None if sweep.checkpoint is None else ROOT / sweep.checkpoint)
    stop = None if sweep.stop_checkpoint is None else checkpoint_id(ROOT / sweep.stop_checkpoint)
    for key, want in (("checkpoint", shipped), ("stop_checkpoint", stop), ("time_limit", float(sweep.time_limit)),
                      ("settings", sweep.planner_settings),
                      ("reverse", sweep.reverse)):
        # a classical baseline's rows hold the checkpoint default of their day, which changes nothing
        other = sorted({str(r.get(key)) for r in rows
                        if r.get(key) != want and (key != "checkpoint" or PLANNERS[r["planner"]].steers_with_policy)})
        if other:
            problems.append(f"rows with {key} {', '.join(other)} (this sweep: {want})")
    stale = sorted({r["scene"] for r in rows if r["scene_sha"] != scene_sha(r["scene"])})
    if stale:
        problems.append(f"rows made on another version of {', '.join(stale[:3])}{' ...' if len(stale) > 3 else ''} "
                        "than the shipped scene files (delete the file to redo it)")
    shas = {p: planner_sha(p, own_settings(p, sweep.planner_settings)) for p in sweep.planners}
    changed = sorted({r["planner"] for r in rows if r["planner"] in shas
                      and r["planner_sha"] != shas[r["planner"]]})
    if changed:
        problems.append(f"rows of {', '.join(changed)} made with other defaults of the planner than the code's now")
    strangers = sorted({r["planner"] for r in rows} - set(sweep.planners))
    if strangers:
        problems.append(f"rows of planners {', '.join(strangers)} (this sweep: {', '.join(sweep.planners)})")
    for planner in sweep.planners:
        seeds, mine = sweep.seeds(planner), [r["seed"] for r in rows if r["planner"] == planner]
        if seeds is not None and mine and max(mine) >= seeds:
            problems.append(f"{planner} rows of seed {max(mine)} (this sweep: seeds 0-{seeds - 1})")
    return problems


def run_sweeps(sweeps: tuple[Sweep, ...], results: Path, markdown: Path | None, figures: Path | None,
               backend: list[str] | None = None) -> None:
    """Each sweep's script in a process of its own, on its results file in ``results``; its own
    BENCHMARKS.md section and figure go to ``markdown`` / ``figures`` (None: the script's defaults).
    ``backend``: the scripts' --backend / --ray-address flags (they change where, not what, is planned)."""
    for sweep in sweeps:
        path = results / f"{sweep.name}.jsonl"
        cmd = [sys.executable, str(BENCHMARKS / f"{sweep.kind}.py"), *sweep.flags(), "--results", str(path),
               *(backend or [])]
        if markdown is not None:
            cmd += ["--out", str(markdown)]
        if figures is not None and sweep.kind == "dynamic_maps":
            cmd += ["--figure", str(figures / f"{sweep.name}.png")]
        print(f"\n$ {sweep.command()}  (results: {shown(path)})", flush=True)
        done = subprocess.run(cmd, cwd=ROOT)
        if done.returncode:
            raise SystemExit(f"reproduce: `{sweep.command()}` failed (exit status {done.returncode})")


def section(results: paper.Results, sweeps: tuple[Sweep, ...], figures: tuple[Path, Path], command: str) -> str:
    """The BENCHMARKS.md section: the static table in the paper's layout, the dynamic figure's table,
    which results files they come from and which sweeps have none yet."""
    missing = [s for s in sweeps if not (results.folder / f"{s.name}.jsonl").exists()]
    files = "\n".join(f"- `{line}`" for line in paper.describe_files(results)) or "- (none)"
    todo = "" if not missing else "\n\nNot run yet (no results file): " + "; ".join(
        f"`{s.command()}`" + (f" (its policy is not shipped yet: {', '.join(unshipped(s))})" if unshipped(s) else "")
        for s in missing) + "."
    return (
        f"## The paper's results, reproduced (`{command}`)\n\n"
        f"From the results files in `{shown(results.folder)}` alone, on {time.strftime('%Y-%m-%d')} "
        f"(`benchmarks/reproduce.py --report-only` regenerates this section; the formulas are "
        f"`benchmarks/paper.py`'s). "
        f"RL-RRT (`rl-rrt`: POLAMP-RRT's search with a DDPG steer) steers with the paper's pi^dyn_w-theta, "
        f"`{RL_RRT_POLICY}`; without its sweeps its rows of the static table show the paper's numbers only.\n\n"
        f"### The static maps (the paper's table, in its layout)\n\n"
        f"Each cell is ours / the paper's. SR is in % of the queries (absolute, as in the paper, whose POLAMP-RRT "
        f"solved 100 %); TTR, samples (both averaged over the successes) and time (the mean runtime of all queries) "
        f"are in % of POLAMP-RRT's on the same map, so its row is 100. The files' time limits differ (last column): "
        f"a lower limit caps a planner's time. Figure: `{shown(figures[0])}` (bars ours, black ticks the paper's).\n\n"
        f"{paper.paper_static_table(results)}\n\n"
        f"### Among moving cars (the paper's figure: SR, TTR, samples against 0-70 cars on Map2 and Map3)\n\n"
        f"The paper gives this figure no numbers; its text says POLAMP-RRT, POLAMP-A* and A*-CMP keep SR above "
        f"{paper.PAPER_SR_LINE:g} % up to {paper.PAPER_SR_UP_TO} moving cars (the dotted line). TTR and samples "
        f"average the successes. Figure: `{shown(figures[1])}`.\n\n"
        f"{paper.dynamic_table(results)}\n\n"
        f"### The paper's DDPG agents (RL-RRT's learned steer in four setups)\n\n"
        f"SB3 DDPG on POLAMP's curriculum (`polamp train --algo ddpg`), each agent's best checkpoint on its stage's "
        f"240 validation tasks at {ddpg_table.TOLERANCE:g} m, from `{shown(results.folder / ddpg_table.RESULTS.name)}` "
        f"(`python benchmarks/ddpg_table.py` evaluates the trained ones; its section lists the training commands).\n\n"
        f"{ddpg_table.table(ddpg_table.read(results.folder / ddpg_table.RESULTS.name))}\n\n"
        f"Results files:\n\n{files}{todo}\n")


def report(results: Path, markdown: Path, figures: Path, sweeps: tuple[Sweep, ...], command: str) -> list[Path]:
    """Write the section and both PNGs from the results files in ``results``; the paths written."""
    rows = paper.load(results)
    pngs = (figures / "paper_static.png", figures / "paper_dynamic.png")
    paper.static_figure(rows, pngs[0])
    paper.dynamic_figure(rows, pngs[1])
    markdown.parent.mkdir(parents=True, exist_ok=True)
    write_section(markdown, SECTION, section(rows, sweeps, pngs, command))
    return [markdown, *pngs]


def parser() -> argparse.ArgumentParser:
    names = ", ".join(s.name for s in SWEEPS)
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--smoke", action="store_true", help="a one-minute version: tiny sweeps into OUT/results")
    p.add_argument("--report-only", action="store_true", help="only regenerate the report from the results files")
    p.add_argument("--results", type=Path, default=None,
                   help="the results folder (default: benchmarks/results; with --smoke: OUT/results)")
    p.add_argument("--out", type=Path, default=None,
                   help="write BENCHMARKS.md and the PNGs into this folder (default: the repository's "
                        "BENCHMARKS.md and docs/planning/; with --smoke: a new temporary folder)")
    p.add_argument("--sweeps", default=None, help=f"comma-separated, of {names} (default: all)")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="passed to every sweep: local (default) or ray (each query a Ray task)")
    p.add_argument("--ray-address", default=None,
                   help="with --backend ray: the cluster to join (auto or host:port; default: a local Ray instance)")
    return p


def main(argv: list[str] | None = None) -> int:
    p = parser()
    args = p.parse_args(argv)
    sweeps = SMOKE if args.smoke else SWEEPS
    if args.sweeps is not None:
        known = {s.name: s for s in sweeps}
        names = [n for n in args.sweeps.split(",") if n]
        unknown = [n for n in names if n not in known]
        if unknown or not names:
            p.error(f"--sweeps: unknown {', '.join(unknown) or '(none given)'}; choose from {', '.join(known)}")
        sweeps = tuple(s for s in sweeps if s.name in names)
        waiting = [f"{s.name} needs {', '.join(unshipped(s))}" for s in sweeps if unshipped(s)]
        if waiting and not args.report_only:
            p.error(f"--sweeps: {'; '.join(waiting)}, not shipped yet (docs/training/ddpg.md trains the DDPG agents)")
    if args.out is not None and args.out.exists() and not args.out.is_dir():
        p.error(f"--out {args.out} exists and is not a folder")
    out = args.out
    if args.smoke and out is None:
        out = Path(tempfile.mkdtemp(prefix="polamp-reproduce-smoke-"))
    results = args.results
    if results is None:
        results = out / "results" if args.smoke else RESULTS
        if args.smoke and not args.report_only:
            results.mkdir(parents=True, exist_ok=True)
    if not results.is_dir():
        p.error(f"--results {results}: no such folder")
    markdown, figures = (BENCHMARKS_MD, FIGURES) if out is None else (out / "BENCHMARKS.md", out)
    command = "python benchmarks/reproduce.py" + (" --smoke" if args.smoke else "")
    if not args.report_only:
        # all sweeps: the ones whose policy is still training wait (the report lists them as not run)
        for s in sweeps:
            if unshipped(s):
                print(f"reproduce: {s.name} waits: {', '.join(unshipped(s))} is not shipped yet "
                      "(docs/training/ddpg.md trains it)", flush=True)
        planned = tuple(s for s in sweeps if not unshipped(s))
        needs = sorted({q for s in planned for q in s.planners if q in NEEDS_OMPL})
        if needs and importlib.util.find_spec("ompl") is None:
            p.error(f"{', '.join(needs)} need OMPL: pip install \"polamp[ompl]\" (or leave their sweeps out with "
                    "--sweeps)")
        if args.backend == "ray" and importlib.util.find_spec("ray") is None:
            p.error('--backend ray needs Ray, which is not installed: pip install "polamp[ray]"')
        try:
            problems = {s: check(s, results / f"{s.name}.jsonl") for s in planned}
        except ResultsError as exc:
            p.error(str(exc))
        bad = [f"{results / s.name}.jsonl holds {'; '.join(why)}" for s, why in problems.items() if why]
        if bad:
            p.error("these results files were made otherwise than their sweep here, so it would not resume them: "
                    + " | ".join(bad))
        # the smoke's own sweep sections and figures stay in its scratch folder
        backend = ["--backend", args.backend, *(["--ray-address", args.ray_address] if args.ray_address else [])]
        run_sweeps(planned, results, *((results / "sweeps.md", results) if args.smoke else
                                      (None, None) if out is None else (markdown, figures)), backend=backend)
    try:
        written = report(results, markdown, figures, sweeps, command)
    except (ResultsError, FileNotFoundError) as exc:
        raise SystemExit(f"reproduce: {exc}") from None
    print("wrote " + ", ".join(shown(path) for path in written))
    return 0


if __name__ == "__main__":
    sys.exit(main())
