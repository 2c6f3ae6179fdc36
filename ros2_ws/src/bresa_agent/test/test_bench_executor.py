"""``bresa bench executor``: both waits answer pings from another process over DDS, and the figures are there."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

from ros_domains import ros_domain

BRESA = Path(sys.executable).parent / "bresa"
ENV = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_DOMAIN_ID": ros_domain(38)}


def test_both_waits_answer_and_the_figures_are_finite():
    proc = subprocess.run(
        [str(BRESA), "bench", "executor", "--seconds", "0.5", "--rounds", "1", "--json"],
        capture_output=True,
        text=True,
        timeout=180,
        env=ENV,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr, proc.stderr[-2000:]
    r = json.loads(proc.stdout.strip().splitlines()[-1])
    for mode in ("hot", "events"):
        assert r[f"{mode}_answers"] > 0
        assert 0 < r[f"{mode}_round_trip_us_p50"] <= r[f"{mode}_round_trip_us_p99"] < math.inf
        assert 0 < r[f"{mode}_cpu_us_per_answer"] < math.inf
    assert r["events_over_hot_round_trip_us_p50"] > 0


def test_a_count_below_one_is_refused_in_one_line():
    proc = subprocess.run(
        [str(BRESA), "bench", "executor", "--rounds", "0"], capture_output=True, text=True, timeout=60, env=ENV
    )
    assert proc.returncode == 2
    assert proc.stderr.strip() == "bresa bench: error: --rounds must be >= 1, got 0"
