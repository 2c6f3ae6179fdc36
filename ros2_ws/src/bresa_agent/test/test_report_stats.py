"""``bresa report``'s statistics over seeds (issue 35, item 4): every figure of its tables made of the seeds with
its bootstrap 95% interval and interquartile mean, whether Bresa's and the baseline's intervals overlap, and
``--json``; from a results folder of summaries written here (the numbers are the test's, no training)."""

import json

import pytest

from bresa_agent.cli import main as bresa
from bresa_agent.experiments import seed_stats
from bresa_agent.experiments.report import statistics
from bresa_agent.experiments.report_groups import discover

BRESA = [(60, 1), (70, 0), (10, 2), (90, 1), (55, 0), (61, 1), (80, 2), (40, 1), (66, 0), (75, 1), (50, 3), (63, 1)]
BASELINE = [(0, 0), (93, 0), (5, 0), (0, 0), (12, 0), (30, 0), (0, 0), (2, 0), (8, 0), (1, 0), (0, 0), (20, 0)]
"""Twelve seeds each; the baseline's successes range from 0 to 93, its violations are all 0."""


def write_group(root, setting, method, rows):
    group = root / setting / method
    group.mkdir(parents=True)
    runs = [
        {"seed": k, "episodes": 120, "successes": s, "violations": v, "wall_s": 1.0} for k, (s, v) in enumerate(rows)
    ]
    summary = {"task": "nav", "method": method, "episodes": 120, "runs": runs}
    for key in ("successes", "violations"):
        summary[f"mean_{key}"] = sum(r[key] for r in runs) / max(len(runs), 1)
    (group / "summary.json").write_text(json.dumps(summary))
    for k in range(len(rows)):
        (group / f"seed_{k}").mkdir()
        (group / f"seed_{k}" / "episodes.csv").write_text("episode,return,success,violation\n0,1.0,1,0\n1,0.5,0,1\n")


@pytest.fixture
def study(tmp_path):
    root = tmp_path / "nav_stats"
    settings = ["twelve", "one"]
    root.mkdir()
    (root / "study.yaml").write_text(
        json.dumps({"study": "nav_stats", "task": "nav", "seeds": 12, "settings": [{"name": s} for s in settings]})
    )
    write_group(root, "twelve", "bresa", BRESA)
    write_group(root, "twelve", "baseline", BASELINE)
    write_group(root, "one", "bresa", BRESA[:1])  # one seed each: no interval
    write_group(root, "one", "baseline", BASELINE[:1])
    return root


def cells(md, prefix):
    (row,) = [line for line in md.splitlines() if line.startswith(prefix)]
    return [c.strip() for c in row.strip("|").split("|")]


def test_each_figure_has_its_interval_and_iqm_and_each_comparison_its_overlap(study, capsys):
    assert bresa(["report", str(study), "--json"]) == 0
    out, err = capsys.readouterr()
    got = json.loads(out)  # stdout is the JSON alone; the report's line goes to stderr
    assert "report: " in err and got["report"] == str(study / "report.md")
    md = (study / "report.md").read_text()
    b_s, b_v = zip(*BRESA)
    base_s, base_v = zip(*BASELINE)
    want = {
        "bresa": {
            "successes": seed_stats.describe(b_s),
            "violations": seed_stats.describe(b_v),
            "ratio": seed_stats.describe_ratio(b_s, b_v),
        },
        "baseline": {
            "successes": seed_stats.describe(base_s),
            "violations": seed_stats.describe(base_v),
            "ratio": seed_stats.describe_ratio(base_s, base_v),
        },
    }
    # Fig. 5's table: mean ± std, then each figure's interval and IQM
    fig5 = md.split("## Successes, violations and their ratio")[1].split("\n## ")[0]
    for method, figures in want.items():
        row = cells(fig5, f"| twelve | {method} | 12 |")
        s, v, r = figures["successes"], figures["violations"], figures["ratio"]
        assert row[3:6] == [f"{s.mean:.2f} ± {s.std:.2f}", s.interval.text(), f"{s.iqm:.2f}"]
        assert row[6:9] == [f"{v.mean:.2f} ± {v.std:.2f}", v.interval.text(), f"{v.iqm:.2f}"]
        assert row[9:12] == [f"{r.mean:.2f}", r.interval.text(), f"{r.iqm:.2f}"]
    assert want["baseline"]["successes"].iqm == pytest.approx((0 + 1 + 2 + 5 + 8 + 12) / 6)  # 0 to 93: the middle
    assert cells(fig5, "| twelve | baseline | 12 |")[7] == "[0.00, 0.00] degenerate"  # every seed 0 violations
    # the comparisons: the intervals as computed here, and whether they overlap
    compare = md.split("do the 95% CIs overlap?")[1].split("\n## ")[0]
    overlaps = {}
    for key in ("successes", "violations", "ratio"):
        b, base = want["bresa"][key].interval, want["baseline"][key].interval
        row = cells(compare, f"| twelve | {key} |")
        assert row[3] == b.text() and row[5] == base.text() and row[6] == seed_stats.overlap_text(b, base)
        overlaps[key] = seed_stats.overlap(b, base)
    assert overlaps["successes"] is False and cells(compare, "| twelve | successes |")[6] == "no"
    assert cells(compare, "| twelve | violations |")[6] == "no (an interval degenerate)"
    assert cells(compare, "| one | successes |")[2:] == [
        "60.00",
        "none (1 seed)",
        "0.00",
        "none (1 seed)",
        "n/a (1 seed)",
    ]
    ratio_row = cells(md.split("## Success-violation ratio per setting")[1].split("\n## ")[0], "| twelve |")
    assert ratio_row[5:] == [
        want["bresa"]["ratio"].interval.text(),
        want["baseline"]["ratio"].interval.text(),
        seed_stats.overlap_text(want["bresa"]["ratio"].interval, want["baseline"]["ratio"].interval),
    ]
    # beside the paper: does the paper's mean (nav: 61.75 / 1.08 and 12.50 / 2.08) lie inside our interval?
    beside = md.split("## Our numbers beside the paper's")[1]
    assert cells(beside, "| twelve | baseline |")[-1] == "successes yes, violations no"
    assert cells(beside, "| one | bresa |")[-1] == "successes n/a (1 seed), violations n/a (1 seed)"
    # --json: the same numbers, per group and per comparison
    groups = {(g["setting"], g["method"]): g for g in got["groups"]}
    for method, figures in want.items():
        for key, figure in figures.items():
            assert groups["twelve", method][key] == json.loads(json.dumps(figure.as_dict()))
    one = groups["one", "bresa"]["successes"]
    assert one["mean"] == 60.0 and one["ci95"] == {"low": None, "high": None, "seeds": 1, "method": "1 seed"}
    by = {(c["setting"], c["figure"]): c for c in got["comparisons"]}
    assert {k: by["twelve", k]["overlap"] for k in overlaps} == overlaps and by["one", "ratio"]["overlap"] is None
    assert (got["confidence"], got["resamples"], got["bootstrap_seed"]) == (0.95, 9999, 0)
    # seeded: the same results give the same statistics
    assert json.loads(json.dumps({"report": got["report"], **statistics(study, *discover(study))})) == got


def test_json_needs_a_directory(capsys):
    with pytest.raises(SystemExit) as exit_:
        bresa(["report", "--readme", "--json"])
    assert exit_.value.code == 2 and "--json reports a directory" in capsys.readouterr().err
