"""The cores' spinners: one per core, pinned, SCHED_IDLE, gone with their parent."""

import os
import signal
import subprocess
import sys
import time

import pytest

from bresa_agent.graph import launcher
from bresa_agent.graph.awake_cores import AwakeCores, available

pytestmark = pytest.mark.skipif(available() is not None, reason="needs Linux's SCHED_IDLE")


def _gone(pid: int, timeout_s: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            with open(f"/proc/{pid}/stat") as f:
                if f.read().split(") ")[1].split()[0] == "Z":  # a zombie has stopped running
                    return True
        except (FileNotFoundError, ProcessLookupError):
            return True
        time.sleep(0.02)
    return False


def test_one_idle_spinner_per_core_pinned_and_stopped():
    cpus = os.sched_getaffinity(0)
    with AwakeCores() as awake:
        assert len(awake.spinners) == len(cpus)
        time.sleep(0.5)  # each has set its policy and affinity
        for cpu, p in zip(sorted(cpus), awake.spinners):
            assert p.poll() is None
            assert os.sched_getscheduler(p.pid) == os.SCHED_IDLE
            assert os.sched_getaffinity(p.pid) == {cpu}
        pids = [p.pid for p in awake.spinners]
    assert awake.spinners == [] and all(_gone(pid) for pid in pids)


def test_spinners_exit_when_their_parent_is_killed():
    code = (
        "import sys, time; from bresa_agent.graph.awake_cores import AwakeCores; a = AwakeCores({0}).start(); "
        "print(a.spinners[0].pid, flush=True); time.sleep(60)"
    )
    parent = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        spinner = int(parent.stdout.readline())
        time.sleep(0.3)
        assert not _gone(spinner, 0.1)
        parent.send_signal(signal.SIGKILL)  # no clean-up runs in the parent
        parent.wait()
        assert _gone(spinner), "a spinner outlived its parent"
    finally:
        parent.kill()


def test_launch_and_bench_graph_take_the_option():
    assert launcher._parse(["maze", "--keep-cores-awake"])[3] is True
    assert launcher._parse(["maze", "mode:=realtime"])[3] is False
    from bresa_agent.bench.benchmarks import parser

    assert parser().parse_args(["graph"]).keep_cores_awake is False  # the machine as it is, unless told
    assert parser().parse_args(["graph", "--keep-cores-awake"]).keep_cores_awake is True
