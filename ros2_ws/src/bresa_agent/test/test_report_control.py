"""The report's main experiments and its control (issue 32's audit): the shipped defaults and the paper's
settings told apart (on the maze they differ: ``maze.yaml`` against ``maze_paper``'s settings), and a study's
settings read against its control; from results folders written here (the numbers are the test's)."""

import json

import yaml

from bresa_agent.config import load_run_config
from bresa_agent.experiments.report import write_report
from bresa_agent.experiments.report_groups import paper_config, run_setup
from bresa_agent.experiments.study_config import load_study


def cells(md, prefix, section=None):
    """The cells of the row that starts with ``prefix`` (in the section whose heading is ``section``)."""
    part = md if section is None else md[md.index(section) :]
    part = part if section is None or "\n## " not in part else part[: part.index("\n## ")]
    (row,) = [line for line in part.splitlines() if line.startswith(prefix)]
    return [c.strip() for c in row.strip("|").split("|")]


def write_group(root, setting, method, rows, run=None, episodes=500, task="maze"):
    """A (setting, method) of a results folder: its summary, each seed's episodes.csv, its config.yaml."""
    group = root / setting / method
    group.mkdir(parents=True)
    runs = [
        {"seed": k, "episodes": episodes, "successes": s, "violations": v, "wall_s": 1.0}
        for k, (s, v) in enumerate(rows)
    ]
    summary = {"task": task, "method": method, "episodes": episodes, "runs": runs}
    for key in ("successes", "violations"):
        summary[f"mean_{key}"] = sum(r[key] for r in runs) / max(len(runs), 1)
    (group / "summary.json").write_text(json.dumps(summary))
    for k, (s, v) in enumerate(rows):
        (group / f"seed_{k}").mkdir()
        (group / f"seed_{k}" / "episodes.csv").write_text(
            "episode,return,success,violation,decisions,reflexes,recoveries,error\n"
            f"1,0.5,{int(s > 0)},{int(v > 0)},10,{k + 3},0,\n"
        )
    if run is not None:
        (group / "config.yaml").write_text(yaml.safe_dump(run.to_dict(), sort_keys=False))
    return group


def write_study(root, name, settings, task="maze", **more):
    root.mkdir(parents=True, exist_ok=True)
    (root / "study.yaml").write_text(
        yaml.safe_dump({"study": name, "task": task, "seeds": 2, "settings": settings, **more}, sort_keys=False)
    )


def test_the_shipped_defaults_are_not_the_papers_settings_on_the_maze(tmp_path):
    paper = load_study("maze_paper")
    for method in ("bresa", "baseline"):
        assert paper_config("maze", method) == paper.runs[("paper", method)]  # derived from maze_paper.yaml
        assert paper_config("maze", method) != load_run_config("maze", method)
        assert paper_config("nav", method) == load_run_config("nav", method)  # nav ships the paper's values
    root = tmp_path / "mixed"
    write_study(root, "mixed", [{"name": "defaults", "set": []}, {"name": "paper", "set": []}, {"name": "short"}])
    for method, rows in (("bresa", [(200, 20), (100, 40)]), ("baseline", [(10, 300), (0, 400)])):
        write_group(root, "defaults", method, rows, load_run_config("maze", method))
        write_group(root, "paper", method, rows, paper.runs[("paper", method)])
        write_group(root, "short", method, rows, load_run_config("maze", method, episodes=250), episodes=250)
    assert [run_setup(root / s / "bresa") for s in ("defaults", "paper", "short")] == ["defaults", "paper", "other"]
    md = write_report(root).read_text()
    assert "paper setup" not in md and "improvement (paper)" not in md
    beside = "## Our numbers beside the paper's"
    assert cells(md, "| defaults | bresa |", beside)[-2] == "the shipped defaults (not the paper's)"
    assert cells(md, "| paper | bresa |", beside)[-2] == "the paper's settings"
    assert cells(md, "| short | bresa |", beside)[-2] == "neither"
    # Fig. 6's table: the paper's improvement beside both kinds of main experiment, labelled; not beside others
    head = cells(md, "| setting | Bresa ratio |")
    at = head.index("improvement (the paper's main experiment)")
    assert (
        cells(md, "| defaults | 5.00 |")[at]
        == "+1172% (from the paper's means; ours: the shipped defaults (not the paper's))"
    )
    assert cells(md, "| paper | 5.00 |")[at] == "+1172% (from the paper's means; ours: the paper's settings)"
    assert cells(md, "| short | 5.00 |")[at] == "-"
