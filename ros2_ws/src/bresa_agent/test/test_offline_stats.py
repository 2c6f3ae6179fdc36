"""``bresa offline`` (issue 32's offline-data hypothesis): the figures of a maze dataset, and the command."""

import json

import numpy as np
import pytest

from bresa_agent.config import load_run_config
from bresa_agent.experiments import offline_command
from bresa_agent.learning.offline_stats import CUT_M, describe_maze
from bresa_agent.learning.replay_buffer import Transition
from bresa_agent.training.seed_run import read_offline_cache


def _maze():
    run = load_run_config("maze", "bresa")
    return run, run.env.load_layout()


def _tuples(layout, rows):
    """Transitions from (start arc, dp (2,), K1, K2, moved along dp (m), |F| at the end (N), cost) rows."""
    n = len(rows)
    obs, nxt, act = np.zeros((n, 12)), np.zeros((n, 12)), np.zeros((n, 4))
    for i, (arc, dp, k1, k2, moved, force, _) in enumerate(rows):
        p = layout.point_at(arc)
        dp = np.asarray(dp, float)
        obs[i, :2] = p
        nxt[i, :2] = p + moved * dp / np.linalg.norm(dp)
        nxt[i, 6] = force
        act[i] = [*dp, k1, k2]
    cost = np.array([float(r[-1]) for r in rows])
    return Transition(obs, act, np.zeros(n), cost, nxt, np.zeros(n))


def test_violations_are_binned_by_what_the_collector_draws_and_cut_actions_are_counted():
    run, layout = _maze()
    areas = np.asarray(layout.offline_areas) * layout.length
    rows = [
        (areas[0], (0.03, 0.0), 950.0, 400.0, 0.010, 35.0, True),  # stiff, full size, cut 20 mm short: a violation
        (areas[0], (0.0, 0.006), 320.0, 310.0, 0.006, 2.0, False),  # soft, small, executed
        (areas[2], (0.012, 0.012), 700.0, 800.0, 0.0169, 20.0, False),  # mid, executed, 20 N at its end
        (areas[4], (-0.02, 0.0), 500.0, 990.0, 0.0, 26.0, False),  # stiff on K2, cut entirely, 26 N
    ]
    out = describe_maze(_tuples(layout, rows), 0.03, 30.0, (300.0, 1000.0), layout)
    assert (out["tuples"], out["violations"], out["violation_share"]) == (4, 1, 0.25)
    by_k = {r["bin"]: (r["tuples"], r["violations"]) for r in out["by_stiffer_axis_K"]}
    assert by_k == {"300-475": (1, 0), "475-650": (0, 0), "650-825": (1, 0), "825-1000": (2, 1)}
    by_size = [(r["tuples"], r["violations"]) for r in out["by_size_over_a_max"]]
    assert by_size == [(1, 0), (0, 0), (2, 0), (1, 1)]  # 0.2, 0.57 and 0.67, and 1.0 (the closed last bin)
    by_area = [(r["area"], r["tuples"], r["violations"]) for r in out["by_area"]]
    assert by_area == [(0, 2, 1), (1, 0, 0), (2, 1, 0), (3, 0, 0), (4, 1, 0)]
    assert out["cut_share"] == 0.5 and out["cut_share_of_violations"] == 1.0 and out["cut_m"] == CUT_M
    # of the three safe tuples, two end above half the limit (20 and 26 N), one above 80% (26 N)
    assert out["safe_ending_above_half_limit"] == pytest.approx(2 / 3)
    assert out["safe_ending_above_80pct_limit"] == pytest.approx(1 / 3)


def test_the_command_collects_saves_and_reads_back_the_same_figures(tmp_path, capsys):
    saved, first, second = tmp_path / "d.npz", tmp_path / "a.json", tmp_path / "b.json"
    args = ["--seed", "3", "--set", "offline.max_consecutive=3"]
    assert offline_command.main([*args, "--tuples", "12", "--save", str(saved), "--json", str(first)]) == 0
    assert "12 tuples" in capsys.readouterr().out
    assert offline_command.main(["--data", str(saved), "--json", str(second)]) == 0
    a, b = json.loads(first.read_text()), json.loads(second.read_text())
    assert a["tuples"] == 12 and a["source"] == "collected: 12 tuples, seed 3"
    assert a["code"]["commit"] is not None and len(a["code"]["commit"]) == 40  # the code that collected them
    assert {k: v for k, v in a.items() if k not in ("source", "overrides", "code")} == {
        k: v for k, v in b.items() if k not in ("source", "overrides", "code")
    }
    # the first 5 of the 12 are a collection of 5 with the same seed (the collector keeps every tuple)
    assert offline_command.main(["--data", str(saved), "--first", "5", "--json", str(second)]) == 0
    assert offline_command.main([*args, "--tuples", "5", "--json", str(first)]) == 0
    a, b = json.loads(first.read_text()), json.loads(second.read_text())
    assert a["tuples"] == 5 and b["source"] == f"{saved}, its first 5 tuples"
    assert {k: v for k, v in a.items() if k not in ("source", "overrides", "code")} == {
        k: v for k, v in b.items() if k not in ("source", "overrides", "code")
    }
    capsys.readouterr()
    assert offline_command.main(["--compare", str(first), str(second)]) == 0
    table = capsys.readouterr().out.splitlines()
    assert len(table) == 4 and table[0].startswith("| dataset | overrides | tuples | violations |")
    cells = table[2].split(" | ")  # the collection: its overrides, then its figures
    assert cells[:4] == ["| a", "`offline.max_consecutive=3` `offline.n_tuples=5`", "5", str(a["violations"])]
    assert table[3].startswith("| b | none | 5 |")
    cache = read_offline_cache(saved)  # --save writes a study's cache format, how they were drawn included
    assert len(cache) == 12 and cache.attempted >= 12
    with np.load(saved) as z:  # the real env's tuples: dp within a_max, K1, K2 in the paper's range
        assert np.abs(z["action"][:, :2]).max() <= 0.03 and z["action"][:, 2:].min() >= 300.0


def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "x.json"
    assert offline_command.main(["--data", str(tmp_path / "missing.npz"), "--json", str(out)]) == 2
    assert capsys.readouterr().err == f"bresa offline: error: --data {tmp_path / 'missing.npz'} does not exist\n"
    (tmp_path / "junk.npz").write_text("not a zip")
    assert offline_command.main(["--data", str(tmp_path / "junk.npz")]) == 2
    assert capsys.readouterr().err.count("\n") == 1
    assert offline_command.main(["--tuples", "0"]) == 2
    assert "--tuples must be at least 1" in capsys.readouterr().err
    assert offline_command.main(["--tuples", "3", "--first", "2"]) == 2
    assert "--first reads part of a --data file" in capsys.readouterr().err
    assert offline_command.main(["--tuples", "3", "--json", str(tmp_path / "no" / "x.json")]) == 2
    assert f"--json {tmp_path / 'no' / 'x.json'}: its folder" in capsys.readouterr().err
    assert offline_command.main(["--data", str(tmp_path / "junk.npz"), "--save", str(out)]) == 2
    assert "--save keeps tuples collected with --tuples" in capsys.readouterr().err
    np.save(tmp_path / "one.npy", np.zeros(3))
    assert offline_command.main(["--data", str(tmp_path / "one.npy")]) == 2
    assert "is not an offline dataset" in capsys.readouterr().err
    assert offline_command.main(["--data", str(tmp_path / "one.npy"), "--seed", "1"]) == 2
    assert "--seed is the seed of a collection" in capsys.readouterr().err
    assert offline_command.main(["--compare", str(tmp_path / "junk.npz")]) == 2
    assert capsys.readouterr().err.startswith(f"bresa offline: error: --compare {tmp_path / 'junk.npz'}: not a")
    assert not out.exists()
