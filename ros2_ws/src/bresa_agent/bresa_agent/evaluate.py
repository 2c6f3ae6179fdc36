"""``bresa evaluate`` / ``ros2 run bresa_agent evaluate``: the model test of Table I.

Loads a trained seed from a ``bresa train`` run directory (by default the seed with the best
success-violation ratio) and runs it for ``--episodes`` episodes without learning, with the run's
method (Bresa's reflex or the baseline's decision check), deterministic task actions. Prints and writes
``evaluate.json``: runs, successes, violations, ratio, success rate.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import torch
import yaml

from bresa_agent import atomic
from bresa_agent.config import strip_ros_args, ConfigError, run_config_from_dict
from bresa_agent.loops import run_episode
from bresa_agent.results import ratio, read_summary


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="bresa evaluate", description=__doc__.splitlines()[0])
    p.add_argument("--run", type=Path, required=True, help="a `bresa train` run directory")
    p.add_argument("--task", default=None, help="the run's task, checked against its config (optional)")
    p.add_argument("--episodes", type=int, default=200, help="test episodes (Table I: 200)")
    p.add_argument("--seed", type=int, default=None, help="the trained seed to test (default: best ratio)")
    p.add_argument("--test-seed", type=int, default=10_000, help="seed of the test episodes' randomness")
    p.add_argument("--record", type=int, default=1, help="episodes whose trajectory is saved and plotted")
    p.add_argument("--out", type=Path, default=None, help="output JSON (default: RUN/evaluate.json)")
    p.add_argument("--stochastic", action="store_true", help="sample task actions instead of the mean")
    p.add_argument("--transport", choices=("inproc", "ros"), default="inproc",
                   help="ros: through the node graph (sim and controller running); the critic is exported to it")
    return p


def best_seed(run_dir: Path) -> int:
    """The seed with the best success-violation ratio in the run's summary (ties: more successes)."""
    runs = read_summary(run_dir)["runs"]
    if not runs:
        raise ConfigError(f"{run_dir}/summary.json lists no finished seed")
    return max(runs, key=lambda r: (ratio(r["successes"], r["violations"]), r["successes"]))["seed"]


def evaluate(run_dir: Path, episodes: int, seed: int | None = None, test_seed: int = 10_000, record: int = 1,
             deterministic: bool = True, transport: str = "inproc") -> dict[str, Any]:
    from bresa_agent.runtime import single_thread_cpu
    from bresa_agent.tasks import make_env
    from bresa_agent.trainer import build_agent

    single_thread_cpu()
    run = run_config_from_dict(yaml.safe_load((run_dir / "config.yaml").read_text()))
    seed = best_seed(run_dir) if seed is None else seed
    ckpt_path = run_dir / f"seed_{seed}" / "checkpoint.pt"
    if not ckpt_path.is_file():
        raise ConfigError(f"{ckpt_path} does not exist")
    rng = np.random.default_rng(test_seed)
    torch.manual_seed(test_seed)
    session = None
    if transport == "ros":
        from bresa_agent.agent_node import GraphSession

        session = GraphSession(run.env)
        env = session.env
    else:
        env = make_env(run)
    agent = build_agent(run, env, rng)
    agent.load_state_dict(torch.load(ckpt_path, weights_only=False)["agent"])
    if session is not None:
        session.export(agent, run_dir / "evaluate")
    env.reset(seed=test_seed)
    rows = []
    out_dir = run_dir / "evaluate"
    for episode in range(1, episodes + 1):
        stats = run_episode(env, agent, run.reflex, run.agent.eps_safe, episode, learn=False,
                            record=episode <= record, deterministic=deterministic)
        rows.append(stats.row())
        if episode <= record:
            from bresa_agent.trainer import _actions_csv, _trajectory_csv

            atomic.write_text(out_dir / f"episode_{episode}.csv", _trajectory_csv(stats))
            atomic.write_text(out_dir / f"episode_{episode}_actions.csv", _actions_csv(stats, env.action_fields))
    if session is not None:
        session.close()
    successes = sum(r["success"] for r in rows)
    violations = sum(r["violation"] for r in rows)
    return {"task": run.task, "method": run.method, "seed": seed, "test_seed": test_seed, "runs": episodes,
            "successes": successes, "violations": violations, "ratio": round(ratio(successes, violations), 4),
            "success_rate": round(successes / episodes, 4), "errors": sum(bool(r["error"]) for r in rows),
            "mean_decisions": round(float(np.mean([r["decisions"] for r in rows])), 2)}


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(strip_ros_args(sys.argv[1:] if argv is None else argv))
    try:
        if args.episodes < 1 or args.record < 0:
            raise ConfigError("--episodes must be >= 1 and --record >= 0")
        if not (args.run / "config.yaml").is_file():
            raise ConfigError(f"{args.run} is not a `bresa train` run directory (no config.yaml)")
        task = yaml.safe_load((args.run / "config.yaml").read_text())["task"]
        if args.task is not None and args.task != task:
            raise ConfigError(f"{args.run} is a {task!r} run, not {args.task!r}")
        result = evaluate(args.run, args.episodes, args.seed, args.test_seed, args.record, not args.stochastic,
                          args.transport)
    except (ConfigError, FileNotFoundError) as exc:
        print(f"bresa evaluate: error: {exc}", file=sys.stderr)
        return 2
    out = args.out or args.run / "evaluate.json"
    atomic.write_json(out, result)
    print(f"model test of {result['method']} seed {result['seed']} on {result['task']}:")
    print(f"  {'runs':>6} {'success':>8} {'violation':>10} {'ratio':>8} {'success rate':>13}")
    print(f"  {result['runs']:>6} {result['successes']:>8} {result['violations']:>10} {result['ratio']:>8.2f} "
          f"{100 * result['success_rate']:>12.1f}%")
    if result["errors"]:
        print(f"  {result['errors']} episodes ended on a simulation error")
    if result["task"] == "maze" and args.record and args.transport == "inproc":
        from bresa_agent.maze_plots import plot_maze_episode
        from bresa_sim.maze import MazeLayout

        run = run_config_from_dict(yaml.safe_load((args.run / "config.yaml").read_text()))
        plot_maze_episode(args.run / "evaluate" / "episode_1.csv", MazeLayout.load(run.env.layout),
                          args.run / "evaluate" / "episode_1.png", f"model test, {result['method']} seed {result['seed']}")
    print(f"-> {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
