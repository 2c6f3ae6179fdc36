"""The report's main experiments and its control (issue 32's audit): the shipped defaults and the paper's
settings told apart (on the maze they differ: ``maze.yaml`` against ``maze_paper``'s settings), and a study's
settings read against its control; from results folders written here (the numbers are the test's)."""

import json
from pathlib import Path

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


ROOT = Path(__file__).resolve().parents[4]
"""The repository: docs/maze_results.md and results/."""


def offline(group, seed, auc, above):
    (group / f"seed_{seed}" / "offline.json").write_text(
        json.dumps(
            {
                "tuples": 100,
                "pretrained/risk_auc": auc,
                "pretrained/risk_safe_p50": 1e-3,
                "pretrained/risk_violation_p50": 0.9,
                "pretrained/safe_above_eps": above,
            }
        )
    )


def hypotheses(results, name="maze_hypotheses", control="paper", episodes=250):
    """A results folder of a study with a control: ``paper`` (both methods), ``terminal`` (both) and
    ``target_recovery`` (Bresa alone), three seeds each, offline.json per seed."""
    settings = [{"name": "paper", "set": []}, {"name": "terminal", "set": ["agent.terminal_on_violation=true"]}]
    settings.append({"name": "target_recovery", "set": ["agent.risk_target=recovery"], "methods": ["bresa"]})
    write_study(results / name, name, settings, seeds=3, **({"control": control} if control else {}))
    (results / name / "study.yaml").write_text(
        (results / name / "study.yaml").read_text().replace("seeds: 2", "seeds: 3")
    )
    rows = {
        ("paper", "bresa"): [(10, 200), (12, 190), (14, 180)],
        ("paper", "baseline"): [(0, 250), (1, 249), (2, 248)],
        ("terminal", "bresa"): [(40, 100), (50, 90), (60, 80)],
        ("terminal", "baseline"): [(1, 240), (2, 250), (0, 245)],
        ("target_recovery", "bresa"): [(11, 190), (13, 200), (12, 185)],
    }
    for (setting, method), seeds in rows.items():
        group = write_group(results / name, setting, method, seeds, episodes=episodes)
        for k in range(len(seeds)):
            offline(group, k, auc=0.5 + 0.1 * k + (setting == "target_recovery") * 0.2, above=0.01 * (k + 1))


def test_each_setting_is_read_against_the_control_with_the_pretrained_critics_figures(tmp_path):
    from bresa_agent.experiments.report_control import control_rows, critic_figures, hypotheses_block
    from bresa_agent.experiments.report_groups import discover

    results = tmp_path / "results"
    hypotheses(results)
    groups, study = discover(results / "maze_hypotheses")
    rows = {(r["group"].setting, r["group"].method): r for r in control_rows(groups, "paper")}
    assert rows[("terminal", "bresa")]["successes"]["delta"] == 38.0  # 50 - 12
    assert rows[("terminal", "bresa")]["violations"]["delta"] == -100.0  # 90 - 190
    assert rows[("terminal", "bresa")]["successes"]["overlap"] == "no"
    assert rows[("target_recovery", "bresa")]["successes"]["overlap"] == "yes"
    assert ("target_recovery", "baseline") not in rows and rows[("paper", "bresa")]["control"]
    critic = critic_figures(groups, "target_recovery")
    assert critic["seeds"] == 3 and abs(critic["pretrained/risk_auc"] - 0.8) < 1e-12
    assert abs(critic["pretrained/safe_above_eps"] - 0.02) < 1e-12 and critic["first episode's reflexes"] == 4.0
    md = write_report(results / "maze_hypotheses").read_text()
    section = md[md.index("## Each setting against the control (`paper`)") :]
    assert cells(section, "| `terminal` | bresa |")[2:] == [
        "3 of 3",
        f"50.00 {rows[('terminal', 'bresa')]['group'].stats['successes'].interval.text()}",
        f"90.00 {rows[('terminal', 'bresa')]['group'].stats['violations'].interval.text()}",
        "+38.00 (overlap: no)",
        "-100.00 (overlap: no)",
    ]
    assert cells(section, "| `paper` | baseline |")[-2:] == ["(the control)", "(the control)"]
    assert cells(section, "| `target_recovery` | 3 (bresa) |")[2:] == [
        "0.800",
        "1.00e-03",
        "9.00e-01",
        "2.00e-02",
        "4.0",
    ]
    # the doc's block: the probe (one episode) gives its critic's figures alone; a folder not there says so
    block = hypotheses_block(results)
    assert "[`maze_hypotheses_probe`](../results/maze_hypotheses_probe): no results yet" in block
    assert "| `terminal` | bresa | 3 of 3 |" in block and block.count("| `target_recovery` | 3 (bresa) |") == 1
    hypotheses(results, "maze_hypotheses_probe", control=None, episodes=1)
    block = hypotheses_block(results)
    assert "no results yet" not in block and block.count("| `target_recovery` | 3 (bresa) |") == 2
    assert block.count("| `terminal` | bresa |") == 1  # no table against the control for the probe
    # a study without a control (nor a shipped file that names one) has no such section
    hypotheses(tmp_path / "other", "not_shipped", control=None)
    assert "against the control" not in write_report(tmp_path / "other" / "not_shipped").read_text()


def test_the_docs_hypothesis_figures_are_the_ones_generated_from_results(tmp_path, capsys):
    from bresa_agent.cli import main as bresa
    from bresa_agent.experiments.report_control import HYPOTHESES_BEGIN, HYPOTHESES_END, hypotheses_block

    text = (ROOT / "docs" / "maze_results.md").read_text()
    assert text.count(HYPOTHESES_BEGIN) == 1 and text.count(HYPOTHESES_END) == 1
    block = text.split(HYPOTHESES_BEGIN + "\n", 1)[1].split(HYPOTHESES_END, 1)[0]
    assert block == hypotheses_block(ROOT / "results"), (
        "docs/maze_results.md's hypothesis figures are not those of results/: run `bresa report --hypotheses`"
    )
    # the command rewrites the block alone, from the results folder beside the doc's folder
    (tmp_path / "docs").mkdir()
    doc = tmp_path / "docs" / "maze_results.md"
    doc.write_text(f"# the doc\n\n| verdicts |\n\n{HYPOTHESES_BEGIN}\nold\n{HYPOTHESES_END}\n\nthe rest\n")
    hypotheses(tmp_path / "results")
    assert bresa(["report", "--hypotheses", str(doc)]) == 0 and "rewritten" in capsys.readouterr().out
    assert doc.read_text() == (
        f"# the doc\n\n| verdicts |\n\n{HYPOTHESES_BEGIN}\n{hypotheses_block(tmp_path / 'results')}"
        f"{HYPOTHESES_END}\n\nthe rest\n"
    )
    assert bresa(["report", "--hypotheses", str(doc)]) == 0 and "up to date" in capsys.readouterr().out
    doc.write_text("# no markers\n")
    assert bresa(["report", "--hypotheses", str(doc)]) == 2 and HYPOTHESES_BEGIN in capsys.readouterr().err


def test_a_results_commit_of_the_hypotheses_takes_the_docs_block_with_it(tmp_path):
    """A study's --commit of maze_hypotheses' seeds rewrites docs/maze_results.md's block in the same commit
    (else the figures lag results/ and the test above fails); another study's leaves the doc alone, and so
    does one while the doc has edits of its own (said in one line)."""
    import subprocess

    from bresa_agent.experiments.report_control import HYPOTHESES_BEGIN, HYPOTHESES_END, hypotheses_block
    from bresa_agent.experiments.results_export import commit_results, regenerate_hypotheses

    def git(*args):
        return subprocess.run(["git", "-C", str(tmp_path), *args], check=True, capture_output=True, text=True).stdout

    git("init", "-q")
    git("config", "user.email", "t@example.invalid")
    git("config", "user.name", "t")
    (tmp_path / "docs").mkdir()
    doc = tmp_path / "docs" / "maze_results.md"
    doc.write_text(f"# the doc\n\n{HYPOTHESES_BEGIN}\nold\n{HYPOTHESES_END}\n")
    (tmp_path / "results" / "other").mkdir(parents=True)
    (tmp_path / "results" / "other" / "x.json").write_text("{}")
    git("add", "-A")
    git("commit", "-q", "-m", "the doc")
    assert regenerate_hypotheses(tmp_path / "results" / "other") == (None, None)
    hypotheses(tmp_path / "results")
    folder = tmp_path / "results" / "maze_hypotheses"
    path, why = regenerate_hypotheses(folder)
    assert (path, why) == (doc, None)
    commit_results(folder, "maze_hypotheses: paper/bresa seed 2", also=[path])
    assert git("status", "--porcelain") == ""
    assert hypotheses_block(tmp_path / "results") in doc.read_text()
    assert git("log", "-1", "--name-only", "--format=").split().count("docs/maze_results.md") == 1
    assert regenerate_hypotheses(folder) == (None, None)  # true already: nothing to commit
    doc.write_text(doc.read_text() + "a line being written\n")
    path, why = regenerate_hypotheses(folder)
    assert path is None and "uncommitted changes" in why and "bresa report --hypotheses" in why


def test_every_test_the_packages_docstrings_name_exists():
    """A docstring that says which test guards it (``test_x``: a test module; ``test_x.py::test_y``: a test of
    it) names one that exists, so that the guard it promises is there to fail."""
    import re

    package, tests = Path(__file__).parents[1] / "bresa_agent", Path(__file__).parent
    named = {
        (path.name, match.group(1), match.group(2))
        for path in package.rglob("*.py")
        for match in re.finditer(r"``(test_\w+?)(?:\.py)?(?:::(test_\w+))?``", path.read_text())
    }
    assert named, "no docstring names a test: the pattern is stale"
    missing = [
        f"{where}: {module}{'.py::' + test if test else ''}"
        for where, module, test in sorted(named)
        if not (tests / f"{module}.py").is_file()
        or (test and not re.search(rf"^def {test}\(", (tests / f"{module}.py").read_text(), re.M))
    ]
    assert not missing, f"docstrings name tests that do not exist: {missing}"
