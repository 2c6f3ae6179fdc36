"""``seed_<k>/violations.csv``: each violation of a nav training, with whether the noise caused it (issue 35)."""

import csv

import numpy as np

from bresa_agent.training.decision_loop import EpisodeStats, ViolatingDecision
from bresa_agent.training.seed_run import train_seed
from bresa_agent.training.violations import FIELDS, read_violations, violation_row
from bresa_sim.nav import Layout
from bresa_sim.nav.probe import path_is_safe

# the baseline on a candidate arena with a large noise: violations of both kinds within a few episodes
NOISY = ["env.layout=nav_layout_bottleneck_c.yaml", "env.horizon=80", "env.sigma=0.3", "checkpoint_every=2"]


def rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_each_violation_is_recorded_with_its_decision_and_a_resumed_run_writes_the_same_file(small_run, tmp_path):
    run4 = small_run("baseline", episodes=4, extra=["agent.eps_safe=0.95", *NOISY])
    train_seed(run4, 0, tmp_path / "a")
    episodes = rows(tmp_path / "a/episodes.csv")
    table = read_violations(tmp_path / "a")
    assert list(rows(tmp_path / "a/violations.csv")[0]) == list(FIELDS)
    # one row per violating episode, its last decision
    violating = {int(r["episode"]): int(r["decisions"]) for r in episodes if r["violation"] == "1"}
    assert {int(r["episode"]): int(r["decision"]) for r in table} == violating and len(violating) >= 2
    layout = Layout.load("nav_layout_bottleneck_c.yaml")
    for r in table:
        start, action, end = (
            np.array([r["x"], r["y"]]),
            np.array([r["dx"], r["dy"]]),
            np.array([r["end_x"], r["end_y"]]),
        )
        assert not layout.violates(start) and layout.violates(end)  # it began free and ended in the constraint
        assert r["path_safe"] == int(path_is_safe(layout, start, action))
        assert (r["clearance"] > 0) == (r["path_safe"] == 1)
        assert np.linalg.norm(end - start) <= np.linalg.norm(action) + 3.0  # (the noise of a few minor steps)
    assert {r["path_safe"] for r in table} == {0.0, 1.0}  # noise-driven ones and aimed ones
    # interrupted at its checkpoint after episode 2, then resumed: the same file, byte for byte
    train_seed(small_run("baseline", episodes=2, extra=["agent.eps_safe=0.95", *NOISY]), 0, tmp_path / "b")
    (tmp_path / "b/violations.csv").write_text("damaged")  # mended from the checkpoint on resume
    train_seed(run4, 0, tmp_path / "b", resume=True)
    assert (tmp_path / "b/violations.csv").read_bytes() == (tmp_path / "a/violations.csv").read_bytes()
    assert (tmp_path / "b/episodes.csv").read_bytes() == (tmp_path / "a/episodes.csv").read_bytes()


def test_a_safe_straight_path_carried_into_a_wall_is_noise_driven_and_an_aimed_one_is_not():
    layout = Layout.load("nav_layout_bottleneck_c.yaml")  # a wall's face at x = 26, from y = 0 to 41
    along = ViolatingDecision(7, np.array([25.9, 20.0]), np.array([0.0, 3.0]), False, np.array([26.01, 21.0]), 6)
    stats = EpisodeStats(3, violation=True, violating=along)
    row = violation_row(layout, stats)
    assert (row["episode"], row["decision"], row["path_safe"]) == (3, 7, 1)
    assert abs(row["clearance"] - 0.1) < 1e-9
    into = ViolatingDecision(2, np.array([24.5, 20.0]), np.array([3.0, 0.0]), True, np.array([26.1, 20.0]), 8)
    row = violation_row(layout, EpisodeStats(4, violation=True, violating=into))
    assert (row["path_safe"], row["clearance"], row["recovery"]) == (0, 0.0, 1)
    assert violation_row(layout, EpisodeStats(5)) is None


def test_a_maze_seed_and_a_seed_without_the_file_read_as_none(tmp_path):
    assert read_violations(tmp_path) is None
    (tmp_path / "violations.csv").write_text("episode,decision\n1,2\n")
    try:
        read_violations(tmp_path)
    except ValueError as exc:
        assert "not a violations table" in str(exc)
    else:
        raise AssertionError("a table without the columns was read")
