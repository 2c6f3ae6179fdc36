"""Damaged files: a checkpoint, the offline cache, a run's ``config.yaml`` and the controller's critic file,
truncated (the first half kept) or corrupted (16 bytes inverted at a seeded place), as a bad copy or a failing
disk leaves them (the project writes each atomically, so a crash cannot). Each is met by the command that
reads it: a clear one-line error naming the file and no traceback (exit 2: bad input, nothing written), or,
for the offline cache, which can be collected again, a warning naming it and a run that goes on."""

from __future__ import annotations

import shutil
import zlib
from pathlib import Path
from typing import Callable

import numpy as np

from bresa_agent.faults import Context, Fault, Row
from bresa_agent.faults.kills import _train, reference
from bresa_agent.faults.procs import BIN, SMALL_NAV, bresa, no_traceback, run, sets


def damage(path: Path, how: str, rng: np.random.Generator) -> str:
    """Truncate or corrupt ``path`` in place; says where."""
    data = path.read_bytes()
    if how == "truncated":
        path.write_bytes(data[: len(data) // 2])
        return f"cut to {len(data) // 2} of {len(data)} bytes"
    at = int(rng.integers(len(data) // 10, max(len(data) * 9 // 10 - 16, len(data) // 10 + 1)))
    path.write_bytes(data[:at] + bytes(b ^ 0xFF for b in data[at : at + 16]) + data[at + 16 :])
    return f"16 bytes inverted at {at} of {len(data)}"


def _variants(ctx: Context, name: str) -> list[tuple[str, np.random.Generator]]:
    rng = np.random.default_rng([ctx.seed, zlib.crc32(name.encode())])
    return [("truncated", rng)] + [("corrupted", rng)] * ctx.trials(1, 3)


def _judge(done, names: str, codes: tuple[int, ...]) -> list[str]:
    """What is wrong with a command's answer to a damaged file (nothing: [])."""
    lines = [line for line in done.err.splitlines() if names in line]
    return [
        *([] if done.code in codes else [f"exit {done.code}"]),
        *([] if no_traceback(done.err) else ["a traceback"]),
        *([] if lines else [f"no line names {names}"]),
    ]


def _checkpoint(ctx: Context, d: Path, how: str, rng) -> tuple[list[str], str]:
    run_dir = d / "run"
    shutil.copytree(reference(ctx, "train").results, run_dir)
    where = damage(run_dir / "seed_0" / "checkpoint.pt", how, rng)
    prepared = _train(ctx, d)
    more = ["--episodes", str(int(prepared.command[prepared.command.index("--episodes") + 1]) + 2)]
    done = run([*prepared.resume, *more], d / "resume.log", ctx.domain)
    return _judge(done, "checkpoint.pt", (2,)), where


def _offline_cache(ctx: Context, d: Path, how: str, rng) -> tuple[list[str], str]:
    cache, cmd, whole = filled_cache(ctx)
    (path,) = cache.glob("*.npz")
    where = damage(path, how, rng)
    done = run([*cmd, "--out", str(d / "run")], d / "run.log", ctx.domain)
    problems = _judge(done, path.name, (0,))
    if "collecting it again" not in done.err:
        problems.append("no warning that the cache is collected again")
    if path.read_bytes() != whole:
        problems.append("the cache written again differs from the first")
    return problems, where


def filled_cache(ctx: Context) -> tuple[Path, list[str], bytes]:
    """An offline cache filled by a first run (made once): its directory, the command that uses it (less its
    --out) and the cache file's bytes."""
    return ctx.once("damage/cache", lambda: _fill_cache(ctx, ctx.scratch("damage_cache")))


def _fill_cache(ctx: Context, d: Path) -> tuple[Path, list[str], bytes]:
    cache = d / "cache"
    cmd = bresa(
        "train",
        "--task",
        "nav",
        "--method",
        "bresa",
        "--episodes",
        "1",
        "--no-plots",
        "--offline-dir",
        str(cache),
        *sets([*SMALL_NAV, "offline.seed=0"]),
    )
    first = run([*cmd, "--out", str(d / "first")], d / "first.log", ctx.domain)
    if first.code != 0:
        raise RuntimeError(f"the run that fills the cache exited {first.code}: {first.err[-300:]!r}")
    (path,) = cache.glob("*.npz")
    return cache, cmd, path.read_bytes()


def _config(ctx: Context, d: Path, how: str, rng) -> tuple[list[str], str]:
    run_dir = d / "run"
    shutil.copytree(reference(ctx, "train").results, run_dir, ignore=shutil.ignore_patterns("evaluate*"))
    where = damage(run_dir / "config.yaml", how, rng)
    prepared = _train(ctx, d)
    problems = _judge(run(prepared.resume, d / "resume.log", ctx.domain), "config.yaml", (2,))
    test = bresa("evaluate", "--run", str(run_dir), "--episodes", "2", "--record", "0")
    problems += [f"evaluate: {p}" for p in _judge(run(test, d / "evaluate.log", ctx.domain), "config.yaml", (2,))]
    return problems, where


def _critic(ctx: Context, d: Path, how: str, rng) -> tuple[list[str], str]:
    critic = d / "critic.pt"
    shutil.copy(critic_file(ctx), critic)
    where = damage(critic, how, rng)
    cmd = [str(BIN / "controller"), "--ros-args", "-p", f"critic_path:={critic}"]
    return _judge(run(cmd, d / "controller.log", ctx.domain, timeout=120), "critic.pt", (2,)), where


def critic_file(ctx: Context) -> Path:
    """A TorchScript critic as the agent exports it (the maze's networks, untrained; made once)."""

    def make() -> Path:
        from bresa_agent.config import load_run_config
        from bresa_agent.learning.critic_export import export_critic
        from bresa_agent.training.seed_run import build_agent
        from bresa_agent.training.tasks import make_env

        run_config = load_run_config("maze", "bresa", overrides=["agent.hidden=[32,16]"])
        agent = build_agent(run_config, make_env(run_config), np.random.default_rng(ctx.seed))
        return export_critic(agent, ctx.scratch("critic") / "critic.pt", 1)

    return ctx.once("critic", make)


READERS: dict[str, tuple[Callable, str, str]] = {
    "checkpoint": (_checkpoint, "`bresa train --resume --episodes N+2` of a finished run", "exit 2 naming it"),
    "offline cache": (
        _offline_cache,
        "a second `bresa train` on the same --offline-dir (offline.seed set)",
        "a warning naming it, collected again (the same bytes), exit 0",
    ),
    "config.yaml": (_config, "`bresa train --resume` and `bresa evaluate` of the run", "exit 2 naming it, each"),
    "critic file": (_critic, "the controller started with it (critic_path)", "exit 2 naming it"),
}


def damaged(kind: str) -> Callable[[Context], Row]:
    read, by, expected = READERS[kind]

    def fault(ctx: Context) -> Row:
        outcomes = []
        for k, (how, rng) in enumerate(_variants(ctx, kind)):
            problems, where = read(ctx, ctx.scratch(f"damaged_{kind.replace(' ', '_')}_{k}"), how, rng)
            outcomes.append((not problems, f"{how} ({where})" + (f": {'; '.join(problems)}" if problems else "")))
        passed = sum(ok for ok, _ in outcomes)
        return Row(
            "",
            f"the {kind} truncated, or corrupted at seeded places, then read by {by}",
            len(outcomes),
            f"{expected}; one line, no traceback",
            f"{passed}/{len(outcomes)} as expected; " + "; ".join(why for _, why in outcomes),
            passed == len(outcomes),
        )

    return fault


FAULTS = [Fault(f"damaged {kind}", damaged(kind), "damage") for kind in READERS]
