"""The paper's table of its DDPG agents (RL-RRT's learned steer), re-measured: four SB3 DDPG
policies, static / dynamic stage x with / without the goal's orientation, each on its stage's
validation sets, beside the paper's success rates (99 / 32 / 28 / 22 %).

    python benchmarks/ddpg_table.py                 # evaluate the agents whose runs exist, then the table
    python benchmarks/ddpg_table.py --report-only   # the table from benchmarks/results/ddpg_table.json
    python benchmarks/ddpg_table.py --runs DIR      # the run folders under DIR (default: runs/)

Each agent is a run of ``polamp train --algo ddpg`` (``AGENTS``: its folder and command); its
best checkpoint of its stage (``best-static.zip`` / ``best-dynamic.zip``, the best validation
success at 0.3 m seen in training), shipped as weights only to ``agents/checkpoints/ddpg/<run>.zip``
(``polamp ship``, with its record: a run folder does not outlive its machine, and the dynamic
agents start from their static twin's shipped file), or else the run folder's own best, is
evaluated on the 240 validation tasks of its stage (12
fragments x 20; the dynamic ones with the one adversarial NPC) at the paper's training
tolerance: 0.3 m and pi/18, or 0.3 m and any heading for the "w/o theta" agents (which also
trained so). The results go to ``benchmarks/results/ddpg_table.json``, one entry per agent,
and the table to BENCHMARKS.md (section ``ddpg_table``); ``benchmarks/reproduce.py`` puts the
same table in its report. An agent not trained yet has a row with the paper's number only.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from report import BENCHMARKS_MD, ROOT, shown, write_section
from scenarios.tolerance import TRAIN_TOLERANCE

RESULTS = Path(__file__).resolve().parent / "results" / "ddpg_table.json"
SHIPPED = ROOT / "agents" / "checkpoints" / "ddpg"  # the agents' shipped best checkpoints, <run>.zip
SECTION = "ddpg_table"
TOLERANCE = 0.3  # m: the paper's training tolerance, at which its agents' SR is given
# steps per stage: with DDPGSettings' defaults (128 envs, 16 gradient steps of 256 per vec
# step) training ran at about 530 steps/s on one core here beside a PPO campaign (580 with its
# validations; docs/training/ddpg.md), so a 5M-step stage takes about 2.6 h
BUDGET = 5_000_000


@dataclass(frozen=True)
class Agent:
    """One row of the paper's table: the setup, the paper's SR and the run that trains it."""

    key: str
    label: str        # the paper's name
    dynamic: bool     # the stage with one moving car
    orientation: bool  # success asks for the goal's heading too
    paper_sr: float   # %
    run: str          # the run folder, under --runs

    @property
    def stage(self) -> str:
        return "dynamic" if self.dynamic else "static"

    @property
    def checkpoint(self) -> str:
        return f"best-{self.stage}.zip"

    @property
    def shipped_name(self) -> str:
        """Its shipped best's file name, under ``SHIPPED``."""
        return f"{self.run}.zip"

    @property
    def shipped(self) -> str:
        """Where ``polamp ship`` puts its best checkpoint, relative to the repository."""
        return f"{shown(SHIPPED)}/{self.shipped_name}"

    def command(self) -> str:
        """The training command: the static agents through the curriculum's empty and static
        stages, the dynamic ones from their static twin's shipped best checkpoint (as POLAMP's
        dynamic stage starts from its static one)."""
        flags = ["polamp train --algo ddpg", f"--run runs/{self.run}"]
        if self.dynamic:
            twin = next(a for a in AGENTS if not a.dynamic and a.orientation == self.orientation)
            flags += ["--stages dynamic", f"--init-from {twin.shipped}"]
        else:
            flags += ["--stages empty,static"]
        flags += [f"--stage-budget {BUDGET}"] + ([] if self.orientation else ["--no-orientation"])
        return " ".join(flags)

    def ship_command(self) -> str:
        """Ship the run's best checkpoint where the table (and a dynamic twin) looks for it."""
        return (f"polamp ship --run runs/{self.run} --stage {self.stage} --out {SHIPPED.name}/{self.shipped_name} "
                f"--command \"{self.command()}\"")


AGENTS = (
    Agent("static-notheta", "pi^st_w/o-theta", False, False, 99.0, "ddpg-static-notheta"),
    Agent("static-theta", "pi^st_w-theta", False, True, 32.0, "ddpg-static"),
    Agent("dynamic-notheta", "pi^dyn_w/o-theta", True, False, 28.0, "ddpg-dynamic-notheta"),
    Agent("dynamic-theta", "pi^dyn_w-theta", True, True, 22.0, "ddpg-dynamic"),
)


def evaluate_agent(agent: Agent, checkpoint: Path) -> dict:
    """The agent's checkpoint on its stage's validation sets, as a results entry."""
    from agents.evaluate import evaluate, sb3_policy
    from agents.policy import algo_of, load_policy, trained_env_config
    from agents.stages import stage

    model = load_policy(checkpoint)
    if algo_of(model) != "ddpg":
        raise SystemExit(f"ddpg_table: {checkpoint} is not a DDPG checkpoint")
    heading = TRAIN_TOLERANCE.heading if agent.orientation else math.pi
    extra = trained_env_config(model) or {}
    result = evaluate(sb3_policy(model), stage(agent.stage).validation,
                      {**extra, "max_steps": 300, "goal_tolerance": {"distance": TOLERANCE, "heading": heading}})
    return {"checkpoint": shown(checkpoint), "tasks": result.tasks, "success_rate": result.success_rate,
            "collision_rate": result.collision_rate, "timeout_rate": result.timeout_rate,
            "trained_steps": trained_steps(agent, checkpoint), "evaluated": time.strftime("%Y-%m-%d")}


def trained_steps(agent: Agent, checkpoint: Path) -> int | None:
    """The steps behind ``checkpoint``: a shipped file's record (its lineage's, a continued run's
    included), or its run's ``state.json``; None if neither says."""
    record = checkpoint.with_suffix(".json")
    if record.exists():
        return json.loads(record.read_text()).get("lineage_timesteps")
    state = checkpoint.parent / "state.json"
    if not state.exists():
        return None
    return json.loads(state.read_text()).get("best", {}).get(agent.stage, {}).get("timesteps")


def checkpoint_of(agent: Agent, runs: Path, shipped: Path) -> Path | None:
    """The file the table evaluates: the agent's shipped best (committed, so anyone can evaluate
    it again), or else the best of its run folder under ``runs``; None when neither exists."""
    for path in (shipped / agent.shipped_name, runs / agent.run / agent.checkpoint):
        if path.exists():
            return path
    return None


def read(path: Path) -> dict:
    """The results file's entries by agent key ({} when there is none yet)."""
    return json.loads(Path(path).read_text()) if Path(path).exists() else {}


def _pct(rate: float | None) -> str:
    return "-" if rate is None else f"{100 * rate:.1f}"


def table(results: dict) -> str:
    """The paper's table with our SR beside its own, from the results entries by agent key."""
    lines = ["| Agent | Dynamic | Orientation | SR, % (ours) | SR, % (paper) | collisions, % | tasks | "
             "trained steps | checkpoint |",
             "|---|---|---|---:|---:|---:|---:|---:|---|"]
    for a in AGENTS:
        r = results.get(a.key)
        ours = ([_pct(r["success_rate"]), f"{a.paper_sr:g}", _pct(r["collision_rate"]), str(r["tasks"]),
                 "-" if r.get("trained_steps") is None else f"{r['trained_steps']:,}", f"`{r['checkpoint']}`"]
                if r else ["-", f"{a.paper_sr:g}", "-", "-", "-", "not trained yet"])
        lines.append(f"| {a.label} | {'yes' if a.dynamic else 'no'} | {'yes' if a.orientation else 'no'} | "
                     + " | ".join(ours) + " |")
    return "\n".join(lines)


def missing(results: dict) -> list[Agent]:
    return [a for a in AGENTS if a.key not in results]


def section(results: dict, path: Path) -> str:
    """The BENCHMARKS.md section: the table, how it was measured, and the commands still to run."""
    todo = missing(results)
    commands = "" if not todo else ("\nNot trained yet; the training commands (each resumable on its machine), "
                                    "each followed by shipping its best checkpoint (the dynamic agents start "
                                    "from their static twin's):\n\n```bash\n"
                                    + "\n".join(f"{a.command()}\n{a.ship_command()}" for a in todo)
                                    + "\npython benchmarks/ddpg_table.py\n```\n")
    return (f"## The paper's DDPG agents (`python benchmarks/ddpg_table.py`)\n\n"
            f"SB3 DDPG trained on POLAMP's curriculum, task sets and tolerance schedule (`polamp train --algo ddpg`), "
            f"each agent's best checkpoint on the 240 validation tasks of its stage at {TOLERANCE:g} m (and pi/18, "
            f"or any heading without the orientation). From `{shown(path)}`.\n\n{table(results)}\n{commands}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=Path, default=ROOT / "runs", help="the folder holding the agents' run folders")
    p.add_argument("--shipped", type=Path, default=SHIPPED,
                   help="the folder of the agents' shipped best checkpoints, <run>.zip (evaluated first)")
    p.add_argument("--results", type=Path, default=RESULTS)
    p.add_argument("--out", type=Path, default=BENCHMARKS_MD, help="the markdown file for the section")
    p.add_argument("--report-only", action="store_true", help="only write the table from the results file")
    args = p.parse_args(argv)
    results = read(args.results)
    if not args.report_only:
        for agent in AGENTS:
            checkpoint = checkpoint_of(agent, args.runs, args.shipped)
            if checkpoint is None:
                print(f"{agent.label}: neither {shown(args.shipped / agent.shipped_name)} nor "
                      f"{shown(args.runs / agent.run / agent.checkpoint)} yet (train it: {agent.command()})")
                continue
            results[agent.key] = evaluate_agent(agent, checkpoint)
            print(f"{agent.label}: {shown(checkpoint)}, {100 * results[agent.key]['success_rate']:.1f} % "
                  f"(paper {agent.paper_sr:g} %)")
        args.results.parent.mkdir(parents=True, exist_ok=True)
        args.results.write_text(json.dumps(results, indent=2) + "\n")
    write_section(args.out, SECTION, section(results, args.results))
    print(table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
