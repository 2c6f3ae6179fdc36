"""``bresa train --transport ros``: one maze seed trained through the node graph (the agent node's
``GraphSession``: the controller runs each action at 1 kHz, the sim or the robot answers), by the same
trainer as the in-process runs, with Q_risk exported to the controller after pretraining and after every
episode."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from bresa_agent import atomic
from bresa_agent.config import ConfigError, RunConfig
from bresa_agent.graph.agent_node import GraphSession
from bresa_agent.out_dir import begin_run_dir
from bresa_agent.training.seed_run import train_seed
from bresa_msgs_py.shutdown import shutting_down


def train_over_graph(
    run: RunConfig,
    seed: int,
    out: Path,
    resume: bool = False,
    offline_dir: Path | None = None,
    action_timeout: float = 10.0,
    graph_timeout: float = 60.0,
) -> dict[str, Any]:
    """One seed through the node graph: the same trainer, with the GraphEnv and the critic exported to
    the controller after pretraining and after every episode. A reset waits ``graph_timeout`` s for the
    nodes: TimeoutError if they never came up, ``GraphLost`` in mid-run (the episodes done checkpointed)."""
    # a bad node parameter: nothing written
    session = GraphSession(run.env, action_timeout=action_timeout, reset_timeout=graph_timeout)
    try:
        differ = session.differences(run.method, run.agent.eps_safe)  # waits for the controller and the sim
        if differ:  # the run's config.yaml would not say what the nodes ran
            raise ConfigError(
                "the graph's nodes run other settings than this run: "
                + "; ".join(f"{key}: {node!r} in the node, {mine!r} in the run" for key, (node, mine) in differ.items())
                + ". Launch the nodes with the run's (`bresa launch maze set:=env.KEY=VALUE` passes env settings "
                "on, method:= the reflex, eps_safe:= its threshold) or train with theirs (--set env.KEY=VALUE, "
                "--set agent.eps_safe=X)"
            )
        begin_run_dir(run, out)

        def report(msg: dict[str, Any]) -> None:
            if msg.get("phase") == "train":
                print(
                    f"episode {msg.get('episode')}: successes {msg.get('success', 0)}, "
                    f"violations {msg.get('violation', 0)}, reflexes {msg.get('reflexes', 0)}",
                    flush=True,
                )

        try:
            result = train_seed(
                run,
                seed,
                out / f"seed_{seed}",
                resume,
                report,
                offline_dir,
                env=session.env,
                on_update=lambda agent: session.export(agent, out),
            )
        except Exception:
            if shutting_down():  # a SIGINT shut rclpy down under a publish or a wait: that is the Ctrl-C
                raise KeyboardInterrupt from None
            raise
    finally:
        session.close()
    summary = {
        "task": run.task,
        "method": run.method,
        "episodes": run.episodes,
        "transport": "ros",
        "runs": [result],
        "mean_successes": result["successes"],
        "mean_violations": result["violations"],
    }
    atomic.write_json(out / "summary.json", summary)
    return summary
