"""The test sessions' DDS domains (``ros_domains.py``, at the repository's root): processes that take a slot at
the same moment get disjoint blocks of domains, all valid DDS domain ids; a slot is free again once its holder
has ended, even by SIGKILL; with every slot held the next session gets a clear error; an ``n`` asked for by two
files is refused. Real processes and real ``flock`` locks, on a lock directory of the test's own (the session's
own slot, in the machine's directory, is not touched)."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import ros_domains

HOLDER = """
import sys, time
from pathlib import Path
import ros_domains
go = Path(sys.argv[1])
while not go.exists():
    time.sleep(0.001)
try:
    domains = ros_domains.block()
except RuntimeError as e:
    print(e, flush=True)
    sys.exit(3)
print(ros_domains.session_slot(), domains.start, domains.stop, flush=True)
sys.stdin.read()  # the slot is held until the test closes this process's stdin
"""


class Holders:
    """Processes that each take a slot from ``where`` once ``go`` exists and hold it until told to end."""

    def __init__(self, where: Path):
        self.where = where
        self.procs: list[subprocess.Popen] = []
        self.env = dict(os.environ, BRESA_TEST_DOMAINS=str(where), PYTHONPATH=str(Path(ros_domains.__file__).parent))

    def start(self, n: int, go: Path) -> list[subprocess.Popen]:
        new = [
            subprocess.Popen(
                [sys.executable, "-c", HOLDER, str(go)],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                text=True,
                env=self.env,
            )
            for _ in range(n)
        ]
        self.procs += new
        return new

    def take(self, n: int) -> list[tuple[int, range]]:
        """``n`` new holders, released at the same moment: what each took, (slot, block)."""
        go = self.where.parent / f"go-{len(self.procs)}"
        new = self.start(n, go)
        time.sleep(0.2)  # (all of them started and waiting)
        go.touch()
        taken = []
        for proc in new:
            slot, start, stop = (int(x) for x in proc.stdout.readline().split())
            taken.append((slot, range(start, stop)))
        return taken

    def end(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                proc.stdin.close()
                proc.wait(timeout=10)


@pytest.fixture
def holders(tmp_path):
    h = Holders(tmp_path / "locks")
    yield h
    for proc in h.procs:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_sessions_taking_slots_at_once_get_disjoint_blocks_of_valid_domains(holders):
    taken = holders.take(3)
    slots = [slot for slot, _ in taken]
    assert sorted(slots) == [0, 1, 2], taken
    domains = [set(block) for _, block in taken]
    assert all(len(d) == ros_domains.BLOCK for d in domains)
    assert not (domains[0] & domains[1]) and not (domains[0] & domains[2]) and not (domains[1] & domains[2])
    assert all(0 < min(d) and max(d) <= 232 for d in domains)  # DDS domain ids; 0, ROS's default, is no one's
    holders.end()


def test_a_slot_is_free_again_once_its_holder_ends_even_by_sigkill(holders):
    (first, _), (second, _) = holders.take(2)
    by_slot = dict(zip((first, second), holders.procs))
    by_slot[0].send_signal(signal.SIGKILL)
    by_slot[0].wait(timeout=10)
    assert [slot for slot, _ in holders.take(1)] == [0]  # the kernel dropped the dead process's lock
    holders.end()


def test_with_every_slot_held_the_next_session_is_refused_in_one_line(holders):
    taken = holders.take(ros_domains.SLOTS)
    assert sorted(slot for slot, _ in taken) == list(range(ros_domains.SLOTS))
    go = holders.where.parent / "go-last"
    go.touch()
    (late,) = holders.start(1, go)
    out, _ = late.communicate(timeout=30)
    assert late.returncode == 3
    by_slot = sorted(zip((slot for slot, _ in taken), holders.procs))
    pids = ", ".join(str(proc.pid) for _, proc in by_slot)  # the slots' holders, in the slots' order
    assert out.strip() == (
        f"all {ros_domains.SLOTS} ROS domain slots in {holders.where} are held by other test sessions "
        f"(pids {pids}): wait for one to end"
    )
    holders.end()


def test_every_slot_is_within_the_dds_domain_ids():
    last = ros_domains.FIRST + ros_domains.SLOTS * ros_domains.BLOCK - 1
    assert ros_domains.FIRST >= 1 and last <= 232


def test_an_n_asked_for_by_two_files_or_out_of_range_is_refused(tmp_path):
    script = """
import ros_domains
for name in ("test_a.py", "test_a.py", "test_b.py"):
    try:
        exec(compile("print(ros_domains.ros_domain(7))", name, "exec"))
    except ValueError as e:
        print(e)
for n in (-1, ros_domains.BLOCK):
    try:
        ros_domains.ros_domain(n)
    except ValueError as e:
        print(e)
"""
    env = dict(os.environ, BRESA_TEST_DOMAINS=str(tmp_path), PYTHONPATH=str(Path(ros_domains.__file__).parent))
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=30)
    assert out.returncode == 0, out.stderr
    first, again, refused, low, high = out.stdout.strip().splitlines()
    assert first == again == str(ros_domains.FIRST + 7)  # slot 0 of the test's own directory
    assert refused == "ros_domain(7) is test_a.py's; test_b.py asks for it too: give it a free n"
    assert low == f"ros_domain: n must be in [0, {ros_domains.BLOCK}), got -1"
    assert high == f"ros_domain: n must be in [0, {ros_domains.BLOCK}), got {ros_domains.BLOCK}"
