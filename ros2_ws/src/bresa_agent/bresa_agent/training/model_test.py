"""The model test of Table I: a trained seed run without learning, episode by episode.

``evaluate`` loads a seed of a ``bresa train`` run (default: the best success-violation ratio) and runs
``episodes`` test episodes with the run's method and deterministic task actions (``Tester``), in this
process or through the node graph, and returns the result (runs, successes, violations, ratio, success
rate). Each test episode draws its randomness from its own seed, ``SeedSequence([test_seed, episode])``
(``episode_seeds``): the episodes are independent, so they run on ``workers`` processes with the same
results as on one, and the ``episodes.csv`` written after every episode lets ``resume`` skip those done.
The command around it is ``bresa_agent.training.evaluate``.
"""

from __future__ import annotations

import csv
import json
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from contextlib import nullcontext
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
import torch

from bresa_agent import atomic, worker_sigint
from bresa_agent.config import ConfigError, RunConfig, load_saved_run, with_env_overrides
from bresa_agent.training.decision_loop import run_episode
from bresa_agent.training.jobs import CtrlC, stop_children
from bresa_agent.training.run_records import best_seed, ratio, trained_episodes
from bresa_sim.cmdp import EpisodeNotStarted


def load_run(run_dir: Path, env_overrides: Sequence[str] = ()) -> RunConfig:
    """The config of the ``bresa train`` run in ``run_dir``, with ``env.KEY=VALUE`` overrides for the test."""
    path = Path(run_dir) / "config.yaml"
    if not path.is_file():
        raise ConfigError(f"{run_dir} is not a `bresa train` run directory (no config.yaml)")
    return with_env_overrides(load_saved_run(path), env_overrides)


def episode_seeds(test_seed: int, episode: int) -> tuple[int, int, int]:
    """(env, torch, numpy) seeds of test episode ``episode``, independent of every other episode."""
    env_seed, torch_seed, rng_seed = np.random.SeedSequence([test_seed, episode]).generate_state(3)
    return int(env_seed), int(torch_seed), int(rng_seed)


class Tester:
    """A run's trained seed loaded into an env of its task: ``episode(k)`` runs test episode k (1-based)."""

    def __init__(
        self,
        run: RunConfig,
        run_dir: Path,
        seed: int,
        test_seed: int,
        record: int,
        deterministic: bool,
        out_dir: Path | None,
        transport: str = "inproc",
        trace: bool = False,
        eps_safe: float | None = None,
        action_timeout: float = 10.0,
        graph_timeout: float = 60.0,
    ):
        """``out_dir`` None: ``RUN/evaluate``, or through the graph, where the nodes' env differs from the
        run's, ``RUN/evaluate_<differences>`` (``default_out``), so that the run's own test stays."""
        from bresa_agent.training.seed_run import build_agent, load_checkpoint
        from bresa_agent.training.tasks import make_env

        self.run_dir, self.test_seed, self.record, self.deterministic = Path(run_dir), test_seed, record, deterministic
        self.run = run
        """The run's config, with the test's env overrides."""
        self.eps_safe = self.run.agent.eps_safe if eps_safe is None else eps_safe
        """The threshold of the reflex (Bresa) or of the decision's check (baseline) in this test."""
        self.session = None
        self.graph_env: dict[str, Any] = {}
        """Through the graph: the env settings in which the nodes differ from the run (the test's env)."""
        self.graph_eps_safe: float | None = None
        """Through the graph, Bresa: the controller's reflex threshold where it is not the run's (the test's)."""
        if transport == "ros":
            from bresa_agent.graph.agent_node import GraphSession

            self.session = GraphSession(self.run.env, action_timeout=action_timeout, reset_timeout=graph_timeout)
            try:
                differ = self.session.differences(
                    self.run.method, self.eps_safe
                )  # waits for the controller and the sim
                if "reflex" in differ:
                    raise ConfigError(
                        f"the controller runs with its reflex {'on' if differ['reflex'][0] else 'off'}"
                        f", the run is {self.run.method}'s: launch it with method:={self.run.method}"
                    )
            except BaseException:
                self.session.close()
                raise
            if "eps_safe" in differ:  # the controller's reflex fires at its own threshold: this test's
                self.eps_safe = self.graph_eps_safe = float(differ.pop("eps_safe")[0])
            if differ:  # a test in the nodes' env, as --set env.KEY=VALUE is in this process
                self.graph_env = {key: node for key, (node, _) in differ.items()}
                self.run = with_env_overrides(self.run, graph_assignments(self.graph_env))
                self.session.env.use_config(self.run.env)
            self.env = self.session.env
        else:
            self.env = make_env(self.run)
        self.out_dir = (
            Path(out_dir)
            if out_dir is not None
            else self.run_dir / Path(default_out(self.graph_eps_safe, graph_assignments(self.graph_env))).stem
        )
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.agent = build_agent(self.run, self.env, np.random.default_rng(test_seed))
        ckpt = load_checkpoint(self.run_dir / f"seed_{seed}" / "checkpoint.pt")
        self.agent.load_state_dict(ckpt["agent"])
        if self.session is not None:
            self.session.export(self.agent, self.out_dir)
        self.trace = None
        if trace:  # the last ticks of each episode, written where it violates
            from bresa_agent.training.violation_trace import ViolationTrace

            self.trace = ViolationTrace()
            self.env.control_loop.observer = self.trace

    def episode(self, k: int) -> dict[str, Any]:
        """One test episode without learning; its row of ``out_dir/episodes.csv``."""
        env_seed, torch_seed, rng_seed = episode_seeds(self.test_seed, k)
        self.env.reset(seed=env_seed)  # seeds the env's RNG; run_episode resets from it
        torch.manual_seed(torch_seed)
        self.agent.rng = np.random.default_rng(rng_seed)
        recorded = k <= self.record
        if self.trace is not None:
            self.trace.clear()
        stats = run_episode(
            self.env,
            self.agent,
            self.run.reflex,
            self.eps_safe,
            k,
            learn=False,
            record=recorded,
            deterministic=self.deterministic,
        )
        if self.trace is not None and stats.violation and len(self.trace):
            self.trace.write(self.out_dir / "violations" / f"episode_{k}.csv")
        if recorded:
            from bresa_agent.training.seed_run import _actions_csv, _trajectory_csv

            atomic.write_text(self.out_dir / f"episode_{k}.csv", _trajectory_csv(stats))
            atomic.write_text(self.out_dir / f"episode_{k}_actions.csv", _actions_csv(stats, self.env.action_fields))
            pushes, path = getattr(self.env, "push_log", None), self.out_dir / f"episode_{k}_pushes.csv"
            if pushes:  # the maze's random pushes (env.push_force), for the plot
                atomic.write_text(
                    path,
                    "t,fx,fy,duration\n" + "".join(f"{t:.3f},{fx:.4f},{fy:.4f},{d:.3f}\n" for t, fx, fy, d in pushes),
                )
            else:
                path.unlink(missing_ok=True)
        return stats.row()

    def close(self) -> None:
        if self.session is not None:
            self.session.close()


_tester: Tester | None = None
"""The worker process's Tester (``--workers`` > 1)."""
_tester_args: tuple = ()


def _start_worker(*args) -> None:
    from bresa_agent.runtime import single_thread_cpu

    global _tester_args
    worker_sigint.install()  # a Ctrl-C stops its episode; so does its command's death
    single_thread_cpu()
    _tester_args = args


def _worker_episode(k: int) -> dict[str, Any]:
    global _tester
    with worker_sigint.job(f"test episode {k}"):
        if _tester is None:  # (in the job: a worker that a Ctrl-C found starting builds none)
            _tester = Tester(*_tester_args)
        return _tester.episode(k)


def _pooled_episodes(args: tuple, todo: list[int], workers: int, finished) -> None:
    """The test episodes ``todo`` on a pool of ``workers`` processes, ``finished(row)`` for each as it ends.
    Ctrl-C (SIGINT to the command, or to its group) is recorded (``CtrlC``: a KeyboardInterrupt raised in
    the wait came out inside the pool's lock, "release unlocked lock" and a traceback from its thread);
    then no episode starts, the running ones stop, and KeyboardInterrupt reports it."""
    ctx = worker_sigint.spawn_context()  # (a Ctrl-C while a worker starts waits for its handler)
    ctrl_c = CtrlC()
    with ProcessPoolExecutor(
        max_workers=min(workers, len(todo)), mp_context=ctx, initializer=_start_worker, initargs=args
    ) as pool:
        ctrl_c.install()
        try:
            pending = {pool.submit(_worker_episode, k) for k in todo}
            while pending and ctrl_c.at is None:
                done, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
                for future in done:
                    finished(future.result())
            if ctrl_c.at is not None:
                raise KeyboardInterrupt
        except (KeyboardInterrupt, worker_sigint.Interrupted):  # no episode starts; the running ones stop
            pool.shutdown(wait=False, cancel_futures=True)
            stop_children()  # (a SIGINT to the command alone; a worker still starting is ended)
            raise KeyboardInterrupt from None
        finally:
            ctrl_c.restore()


def read_rows(path: Path) -> dict[int, dict[str, Any]]:
    """The rows of an ``evaluate/episodes.csv``, by episode, with EpisodeStats.row()'s types."""
    from bresa_agent.training.seed_run import CSV_FIELDS

    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        if reader.fieldnames != CSV_FIELDS:
            raise ConfigError(f"{path} has columns {reader.fieldnames}, not {CSV_FIELDS}")
        rows = {}
        for line, r in enumerate(reader, start=2):
            try:
                row = {k: (r[k] if k == "error" else float(r[k]) if k == "return" else int(r[k])) for k in CSV_FIELDS}
            except (TypeError, ValueError) as exc:
                raise ConfigError(f"{path}, line {line}: not an episode row ({exc}); rerun without --resume") from None
            rows[row["episode"]] = row
    return rows


def evaluate(
    run_dir: Path,
    episodes: int,
    seed: int | None = None,
    test_seed: int = 10_000,
    record: int = 1,
    deterministic: bool = True,
    transport: str = "inproc",
    workers: int = 1,
    resume: bool | str = False,
    progress: bool = False,
    out_dir: Path | None = None,
    trace: bool = False,
    eps_safe: float | None = None,
    env_overrides: Sequence[str] = (),
    action_timeout: float = 10.0,
    graph_timeout: float = 60.0,
) -> dict[str, Any]:
    """The model test; ``out_dir/episodes.csv`` and ``out_dir/meta.json`` are rewritten after each episode,
    with the recorded episodes' trajectories beside them. ``out_dir`` by default: ``RUN/evaluate``, or for a
    test at another threshold or in another env (``env_overrides``, or the graph's nodes') the name that
    says so (``default_out``); the result's ``graph_env`` names the latter.

    ``resume``: keep the episodes done by an interrupted test of the same seed, test seed and mode (True:
    a ConfigError if ``out_dir`` holds another test; ``"or_restart"``: start that one afresh); through the
    graph, not those that ended on an error (the graph's fault, not the policy's: they run again).
    ``trace``: the last ticks before each violation to ``out_dir/violations/`` and their summary
    (``violation_trace``) in the result. ``eps_safe``: test the trained critic at another threshold than
    the run's (in this process: ``--transport ros`` takes the controller's ``eps_safe`` parameter).
    ``env_overrides``: ``env.KEY=VALUE`` assignments, the test's env (in this process too).
    ``action_timeout``, ``graph_timeout``: through the graph, how long a decision waits for its action's
    result (then the episode fails) and a reset for the nodes (then TimeoutError before the first
    episode, ``ModelTestStopped`` after it, the episodes done kept)."""
    from bresa_agent.training.seed_run import CSV_FIELDS

    _check_options(workers, transport, trace, eps_safe, env_overrides)
    env_overrides = tuple(env_overrides)
    run = load_run(run_dir, env_overrides)
    seed = best_seed(run_dir) if seed is None else seed
    ckpt_path = run_dir / f"seed_{seed}" / "checkpoint.pt"
    if not ckpt_path.is_file():
        raise ConfigError(f"{ckpt_path} does not exist")
    threshold = run.agent.eps_safe if eps_safe is None else eps_safe
    from bresa_agent.runtime import single_thread_cpu

    tester: Tester | None = None
    graph_env: dict[str, Any] = {}
    if transport == "ros":  # the nodes' env is the test's (and names its output): read it before the test's meta
        single_thread_cpu()
        tester = Tester(
            run,
            run_dir,
            seed,
            test_seed,
            record,
            deterministic,
            out_dir,
            transport=transport,
            eps_safe=threshold,
            action_timeout=action_timeout,
            graph_timeout=graph_timeout,
        )
        graph_env, out_dir = tester.graph_env, tester.out_dir
        if tester.graph_eps_safe is not None:  # Bresa: the controller's threshold is the test's
            eps_safe = threshold = tester.graph_eps_safe
    else:
        out_dir = Path(out_dir) if out_dir is not None else run_dir / Path(default_out(eps_safe, env_overrides)).stem
    bar = None
    try:
        meta = {
            "method": run.method,
            "seed": seed,
            "test_seed": test_seed,
            "deterministic": deterministic,
            "trained_episodes": trained_episodes(run_dir, seed),
            "transport": transport,
            **({"eps_safe": eps_safe} if eps_safe is not None else {}),  # (absent at the run's own threshold)
            **({"env": list(env_overrides)} if env_overrides else {}),
            **({"graph_env": graph_env} if graph_env else {}),
        }
        rows = _kept_rows(out_dir, meta, resume, episodes, transport)
        todo = [k for k in range(1, episodes + 1) if k not in rows]
        _begin_out(out_dir, rows, meta, CSV_FIELDS)
        if progress:
            from tqdm import tqdm

            bar = tqdm(
                total=episodes,
                initial=len(rows),
                desc=f"model test, {run.method} seed {seed}",
                unit="episode",
                dynamic_ncols=True,
            )

        def finished(row: dict[str, Any]) -> None:
            rows[row["episode"]] = row
            atomic.write_csv(out_dir / "episodes.csv", [rows[k] for k in sorted(rows)], CSV_FIELDS)
            if bar is not None:
                bar.update(1)
                bar.set_postfix(
                    successes=sum(r["success"] for r in rows.values()),
                    violations=sum(r["violation"] for r in rows.values()),
                )

        args = (run, run_dir, seed, test_seed, record, deterministic, out_dir, "inproc", trace, threshold)
        if todo and (tester is not None or workers == 1 or len(todo) == 1):
            if tester is None:
                single_thread_cpu()
                tester = Tester(*args[:7], trace=trace, eps_safe=threshold)
            _episodes_here(tester, todo, finished, out_dir, transport)
        elif todo:
            _pooled_episodes(args, todo, workers, finished)
    finally:
        if tester is not None:
            tester.close()
        if bar is not None:
            bar.close()
    return _result(
        run,
        seed,
        test_seed,
        [rows[k] for k in range(1, episodes + 1)],
        deterministic,
        threshold,
        tester.graph_eps_safe if tester is not None else None,
        env_overrides,
        graph_env,
        out_dir if trace else None,
    )


def _check_options(
    workers: int, transport: str, trace: bool, eps_safe: float | None, env_overrides: Sequence[str]
) -> None:
    """ConfigError for a combination of ``evaluate``'s options that cannot run."""
    if workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}")
    if transport == "ros" and workers != 1:
        raise ConfigError("--transport ros tests through one node graph: --workers must be 1")
    if transport == "ros" and trace:
        raise ConfigError("--trace-violations needs the control loop in this process (--transport inproc)")
    if eps_safe is not None and not 0.0 <= eps_safe <= 1.0:
        raise ConfigError(f"--eps-safe must be in [0, 1], got {eps_safe}")
    if transport == "ros" and eps_safe is not None:
        raise ConfigError(
            "--eps-safe: through the graph the controller's reflex reads its own eps_safe "
            "parameter; launch it with controller.eps_safe:=X"
        )
    if transport == "ros" and env_overrides:
        raise ConfigError(
            "--set env.*: through the graph the sim and the controller read their own parameters; "
            "launch them with the changed values"
        )


def _kept_rows(
    out_dir: Path, meta: dict[str, Any], resume: bool | str, episodes: int, transport: str
) -> dict[int, dict[str, Any]]:
    """The episodes of an interrupted test of the same ``meta`` that ``resume`` keeps (none for a fresh
    test); ConfigError where ``out_dir`` holds another test and ``resume`` is True."""
    if not (resume and (out_dir / "episodes.csv").is_file()):
        return {}
    try:
        held = json.loads((out_dir / "meta.json").read_text()) if (out_dir / "meta.json").is_file() else None
    except json.JSONDecodeError:
        held = "(an unreadable meta.json)"
    if held != meta:
        if resume != "or_restart":
            raise ConfigError(f"--resume: {out_dir} holds the test {held}, not {meta}; rerun without --resume")
        return {}
    rows = {k: r for k, r in read_rows(out_dir / "episodes.csv").items() if k <= episodes}
    if transport == "ros":  # an episode that the graph broke off is no test outcome: run it again
        rows = {k: r for k, r in rows.items() if not r["error"]}
    return rows


def _begin_out(out_dir: Path, rows: dict[int, dict[str, Any]], meta: dict[str, Any], fields) -> None:
    """``out_dir`` for the test: its kept rows only (a longer earlier test's others go, as evaluate.json
    counts them), or for a fresh test none of another test's episodes; then the test's meta.json."""
    if not rows:  # a fresh test: another test's episodes must not be resumed under this test's meta
        (out_dir / "episodes.csv").unlink(missing_ok=True)
        for old in (out_dir / "violations").glob("episode_*.csv"):
            old.unlink()
    else:
        atomic.write_csv(out_dir / "episodes.csv", [rows[k] for k in sorted(rows)], fields)
    atomic.write_json(out_dir / "meta.json", meta)


def _episodes_here(
    tester: Tester, todo: list[int], finished: Callable[[dict[str, Any]], None], out_dir: Path, transport: str
) -> None:
    """The ``todo`` episodes one after the other in this process (or through its graph)."""
    # a Ctrl-C stops the test between two decisions (through the graph, rclpy's handler stays)
    with worker_sigint.in_this_process() if transport == "inproc" else nullcontext():
        for k in todo:
            try:
                finished(tester.episode(k))
            except EpisodeNotStarted as exc:  # the graph went away (GraphLost): the episodes so far stay
                raise ModelTestStopped(str(exc), out_dir) from exc
            if worker_sigint.requested():  # it came after the episode's last decision
                worker_sigint.stop(f"the model test after episode {k} (its episodes so far kept)")


def _result(
    run,
    seed: int,
    test_seed: int,
    tested: list[dict[str, Any]],
    deterministic: bool,
    threshold: float,
    graph_eps_safe: float | None,
    env_overrides: Sequence[str],
    graph_env: dict[str, Any],
    traced_dir: Path | None,
) -> dict[str, Any]:
    """The model test's result (evaluate.json) from its episodes' rows."""
    episodes = len(tested)
    successes, violations = sum(r["success"] for r in tested), sum(r["violation"] for r in tested)
    result = {
        "task": run.task,
        "method": run.method,
        "seed": seed,
        "test_seed": test_seed,
        "runs": episodes,
        "successes": successes,
        "violations": violations,
        "ratio": round(ratio(successes, violations), 4),
        "success_rate": round(successes / episodes, 4),
        "reflexes": sum(r["reflexes"] for r in tested),
        "errors": sum(bool(r["error"]) for r in tested),
        "mean_decisions": round(float(np.mean([r["decisions"] for r in tested])), 2),
        "deterministic": deterministic,
        "eps_safe": threshold,
    }
    if graph_eps_safe is not None:  # the controller's, not the run's
        result["graph_eps_safe"] = graph_eps_safe
    if env_overrides:
        result["env"] = list(env_overrides)
    if graph_env:  # through the graph, the nodes' env where it is not the run's
        result["graph_env"] = graph_env
    if traced_dir is not None:
        from bresa_agent.training.violation_trace import summarize

        traced = [traced_dir / "violations" / f"episode_{r['episode']}.csv" for r in tested if r["violation"]]
        result["violation_trace"] = summarize(p for p in traced if p.is_file())
    return result


class ModelTestStopped(RuntimeError):
    """A model test through the graph stopped in mid-test (``GraphLost``); its episodes so far are kept in
    ``directory`` for ``--resume``."""

    def __init__(self, why: str, directory: Path):
        super().__init__(why)
        self.directory = directory


def graph_assignments(graph_env: dict[str, Any]) -> list[str]:
    """The env settings in which the graph's nodes differ from the run, as ``env.KEY=VALUE`` assignments
    (``with_env_overrides`` takes them; ``default_out`` names a test by them)."""
    return [f"env.{k}={v if isinstance(v, str) else json.dumps(v)}" for k, v in graph_env.items()]


def default_out(eps_safe: float | None, env_overrides: Sequence[str]) -> str:
    """``evaluate.json``, or for a test at another threshold or in a changed env ``evaluate_eps0.3.json``,
    ``evaluate_speed0.05.json``, ``evaluate_eps0.3_speed0.05.json``: the changes in the name."""
    tags = [] if eps_safe is None else [f"eps{eps_safe:g}"]
    for assignment in env_overrides:
        key, _, value = assignment.partition("=")
        tags.append(key.strip().rsplit(".", 1)[-1] + value.strip().replace("/", "_").replace(" ", ""))
    return "_".join(["evaluate", *tags]) + ".json"
