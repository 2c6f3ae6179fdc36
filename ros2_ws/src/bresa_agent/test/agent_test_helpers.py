"""Helpers that the agent's tests import by name (``conftest`` is not importable by name: every package
has one, and the first imported would win)."""

import json
import time

import yaml

from bresa_agent.faults.procs import SMALL_NAV, train_args

STUDY_BASE = list(SMALL_NAV)
"""The studies' tests' runs (the fault catalogue's small nav run): a permissive threshold, so that Bresa's
agent moves and the seeds' episodes differ."""
SMALL = [s for s in SMALL_NAV if not s.startswith("agent.eps_safe=")]
"""Small, fast versions of the nav run (the real components, smaller sizes), at the shipped threshold."""


def nav_args(out, seeds=("0",), episodes=2, *extra, plots=False, overrides=SMALL):
    """``bresa train`` arguments of a small Bresa nav run into ``out`` (``faults.procs.train_args``), at
    ``SMALL`` unless ``overrides`` says otherwise."""
    return train_args(out, episodes, *extra, seeds=seeds, plots=plots, overrides=overrides)


def wait_until(predicate, timeout, what):
    """Poll ``predicate`` until true; AssertionError naming ``what`` after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)


def interrupt_when(cmd, ready, whole_group, log, start_timeout=240.0, stop_timeout=90.0, times=1, outlive_s=15.0):
    """Start ``cmd`` in a session of its own, wait until ``ready()``, then SIGINT the command alone or, as
    a terminal's Ctrl-C does, its whole process group, ``times`` times half a second apart; (exit code,
    stderr). Asserts that no process of the group (its workers) outlives the command by ``outlive_s``.
    Its stderr goes to the file ``log``, not a pipe, which nobody would read until the end."""
    import os
    import signal
    import subprocess

    with open(log, "w") as stderr:
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=stderr, text=True, start_new_session=True)
        try:
            deadline = time.monotonic() + start_timeout
            while not ready():
                assert proc.poll() is None and time.monotonic() < deadline, open(log).read()
                time.sleep(0.1)
            for i in range(times):
                if i:
                    time.sleep(0.5)
                if whole_group:
                    os.killpg(proc.pid, signal.SIGINT)
                else:
                    proc.send_signal(signal.SIGINT)
            proc.wait(timeout=stop_timeout)
            deadline = time.monotonic() + outlive_s
            while True:
                try:
                    os.killpg(proc.pid, 0)
                except ProcessLookupError:
                    break  # the group is empty
                assert time.monotonic() < deadline, f"processes of the command outlived it by {outlive_s} s"
                time.sleep(0.1)
        finally:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
    return proc.returncode, open(log).read()


def write_study(path, **changes):
    data = {
        "study": "tiny",
        "task": "nav",
        "episodes": 2,
        "seeds": 2,
        "methods": ["bresa", "baseline"],
        "set": STUDY_BASE,
        "sweep": {"key": "env.sigma", "values": [0.02, 0.08]},
        "model_test": {"episodes": 2, "methods": ["bresa"]},
    }
    data.update(changes)
    path.write_text(yaml.safe_dump({k: v for k, v in data.items() if v is not None}, sort_keys=False))
    return path


def read_json(path):
    return json.loads(path.read_text())
