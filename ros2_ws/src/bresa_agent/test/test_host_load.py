"""The benchmarks' account of the machine: hypervisor steal and busy cores from /proc/stat."""

import time
from pathlib import Path

import pytest

from bresa_agent.bench.host_load import HostLoad, describe, parse_cpu_line

STAT = """cpu  {user} 0 {system} {idle} 0 0 0 {steal} 0 0
cpu0 1 0 1 1 0 0 0 0 0 0
cpu1 1 0 1 1 0 0 0 0 0 0
intr 12345
"""


def _write(path: Path, user: int, system: int, idle: int, steal: int) -> None:
    path.write_text(STAT.format(user=user, system=system, idle=idle, steal=steal))


def test_steal_and_busy_cores_over_a_window(tmp_path):
    stat = tmp_path / "stat"
    _write(stat, user=1000, system=100, idle=5000, steal=10)
    load = HostLoad(stat).start()
    # 2 CPUs x 1000 ticks: 900 user, 100 system, 800 idle, 200 steal
    _write(stat, user=1900, system=200, idle=5800, steal=210)
    got = load.stop()
    assert got["host_steal_share"] == pytest.approx(0.1)
    assert got["host_busy_cores"] == pytest.approx(2 * 1000 / 2000)
    assert describe(got) == "hypervisor steal 10.0%, 1.00 cores busy"


def test_an_unreadable_or_odd_stat_gives_nothing_rather_than_a_wrong_figure(tmp_path):
    assert HostLoad(tmp_path / "missing").start().stop() == {}
    odd = tmp_path / "stat"
    odd.write_text("cpu 1 2 3\n")
    assert HostLoad(odd).start().stop() == {}
    with pytest.raises(ValueError, match="eight counters"):
        parse_cpu_line("intr 1\n")
    same = tmp_path / "same"
    _write(same, 1, 1, 1, 1)
    assert HostLoad(same).start().stop() == {}  # no time passed: no share to give
    assert describe({}) == ""


def test_this_machine_reports_a_share_and_some_busy_time():  # /proc/stat: Linux, where this project runs
    load = HostLoad().start()
    end = time.perf_counter() + 0.3
    while time.perf_counter() < end:  # busy for 0.3 s: some of its ticks are counted as busy
        pass
    got = load.stop()
    assert 0.0 <= got["host_steal_share"] <= 1.0
    assert got["host_busy_cores"] > 0.0
