"""The README's result tables are generated (issue 32, section 6): the block between its marker lines is
what ``bresa report --readme`` makes from the repository's ``results/`` folders, whatever they hold so far."""

import json
import shutil
from pathlib import Path

import pytest

from bresa_agent.cli import main as bresa
from bresa_agent.experiments.readme_block import README_BEGIN, README_END, readme_block, readme_with_block

ROOT = Path(__file__).resolve().parents[4]
"""The repository: README.md and results/."""


def block_of(text):
    return text.split(README_BEGIN + "\n", 1)[1].split(README_END, 1)[0]


def test_the_readme_block_is_the_one_generated_from_results():
    text = (ROOT / "README.md").read_text()
    assert text.count(README_BEGIN) == 1 and text.count(README_END) == 1, (
        f"README.md has no generated block: put the lines {README_BEGIN} and {README_END} in it"
    )
    assert block_of(text) == readme_block(ROOT / "results"), (
        "README.md's result tables are not those of results/: run `bresa report --readme`"
    )


def fake_run(folder, study, task, method, rows, planned, evaluate=None, perturbation=None, wall_s=1.0):
    group = folder / study / "default" / method
    group.mkdir(parents=True, exist_ok=True)
    (folder / study / "study.yaml").write_text(
        json.dumps(
            {"study": study, "task": task, "seeds": list(range(planned)), "settings": [{"name": "default", "set": []}]}
        )
    )
    runs = [
        {"seed": k, "episodes": 500, "successes": s, "violations": v, "wall_s": wall_s * (k + 1)}
        for k, (s, v) in enumerate(rows)
    ]
    (group / "summary.json").write_text(
        json.dumps(
            {
                "task": task,
                "method": method,
                "episodes": 500,
                "runs": runs,
                "mean_successes": sum(r["successes"] for r in runs) / max(len(runs), 1),
                "mean_violations": sum(r["violations"] for r in runs) / max(len(runs), 1),
            }
        )
    )
    for k in range(len(rows)):
        (group / f"seed_{k}").mkdir(exist_ok=True)
        (group / f"seed_{k}" / "episodes.csv").write_text("episode,return,success,violation\n")
    for name, data in (("evaluate.json", evaluate), ("perturbation.json", perturbation)):
        if data:
            (group / name).write_text(json.dumps(data))


def test_the_block_of_empty_partial_and_complete_results(tmp_path, capsys):
    results = tmp_path / "results"
    results.mkdir()
    empty = readme_block(results)
    assert empty.count("no results in `results/` yet") == 2 and "| bresa | 12 | 81.6 | 165.6 |" in empty
    assert "| bresa | 12 | 61.75 | 1.08 |" in empty and "| model test, simulation | - | 200 | 196 | 2 |" in empty
    fake_run(results, "maze_main", "maze", "bresa", [(200, 10), (100, 30)], 12)  # 2 of 12 seeds so far
    partial = readme_block(results)
    assert (
        "| [`maze_main`](results/maze_main) | bresa | 2 of 12 | 150.00 ± 50.00 | 20.00 ± 10.00 | 81.6 | 165.6 |"
        in partial
        and "model test" not in partial
    )
    fake_run(results, "maze_main", "maze", "baseline", [(0, 400)], 12)
    test = {
        "seed": 0,
        "runs": 200,
        "successes": 199,
        "violations": 1,
        "ratio": 199.0,
        "success_rate": 0.995,
        "reflexes": 7,
    }
    levels = {
        "seed": 0,
        "push_rate": 0.5,
        "push_duration": 0.2,
        "forces": [5, 10],
        "levels": [{"push_force": 5, **test, "successes": 190, "ratio": 190.0, "success_rate": 0.95, "reflexes": 40}],
    }
    fake_run(results, "maze_main", "maze", "bresa", [(200, 10), (100, 30)], 12, test, levels)
    fake_run(results, "nav_main", "nav", "bresa", [(60, 1)], 12)
    full = readme_block(results)
    assert (
        "| [`maze_main`](results/maze_main) | baseline | 1 of 12 | 0.00 ± 0.00 | 400.00 ± 0.00 | 10.5 | 271.1 |" in full
    )
    assert "| [`maze_main`](results/maze_main) | model test | 0 | 200 | 199 | 1 | 199.00 | 99.5% | 7 |" in full
    assert "| pushes of 5 N (0.5/s, 0.2 s each) | 0 | 200 | 190 | 1 | 190.00 | 95.0% | 40 |" in full
    assert "| paper (maze, Bresa's best seed) | model test, simulation | - | 200 | 196 | 2 | 98 | 98% | - |" in full
    assert "**Navigation**" in full and "| [`nav_main`](results/nav_main) | bresa | 1 of 12 |" in full
    # the command rewrites the block only, and says when it is up to date
    readme = tmp_path / "README.md"
    readme.write_text(f"# title\n\n{README_BEGIN}\nold tables\n{README_END}\n\nthe rest\n")
    assert bresa(["report", "--readme", str(readme)]) == 0 and "rewritten" in capsys.readouterr().out
    assert readme.read_text() == f"# title\n\n{README_BEGIN}\n{full}{README_END}\n\nthe rest\n"
    assert bresa(["report", "--readme", str(readme)]) == 0 and "up to date" in capsys.readouterr().out
    shutil.rmtree(results / "nav_main")
    assert "**Navigation** (Sec. IV-B.1): no results" in block_of(
        readme_with_block(readme.read_text(), readme_block(results), readme)
    )
    readme.write_text("# no markers\n")
    assert bresa(["report", "--readme", str(readme)]) == 2 and README_BEGIN in capsys.readouterr().err
    with pytest.raises(ValueError, match="once each and in this order"):
        readme_with_block(f"{README_END}\n{README_BEGIN}\n", "x\n", readme)


def test_the_block_says_how_long_the_main_study_takes_on_n_workers(tmp_path):
    """Issue 32: the README says how long the study takes on N cores, from the finished jobs' wall times."""
    results = tmp_path / "results"
    fake_run(results, "maze_main", "maze", "bresa", [(200, 10)], 12, wall_s=3600.0)
    assert "its finished job (a seed of one method) took 1.00 h (on the machine that ran it," in readme_block(results)
    fake_run(results, "maze_main", "maze", "bresa", [(200, 10), (100, 30)], 12, wall_s=3600.0)  # 1 h and 2 h
    block = readme_block(results)
    assert (
        "Training time of [`maze_main`](results/maze_main): its 2 finished jobs (a seed of one method each) took "
        "1.50 h each on average (1.00-2.00 h," in block
    )
    # Bresa's mean for both methods (the baseline has no job yet): 2 x 12 x 1.5 h; never under the longest job
    assert "its 24 jobs take about 36 core-hours, 18.0 h on 2, 4.5 h on 8, 2.0 h on 24 workers" in block
    fake_run(results, "maze_main", "maze", "baseline", [(0, 400)], 12, wall_s=1800.0)  # the baseline: 0.5 h
    block = readme_block(results)
    assert "its 3 finished jobs" in block and "about 24 core-hours, 12.0 h on 2, 3.0 h on 8, 2.0 h on 24" in block
    fake_run(results, "maze_paper", "maze", "bresa", [(1, 400)], 12, wall_s=99999.0)  # only the main study's
    assert readme_block(results).count("Training time of") == 1 and "27.78" not in readme_block(results)


def test_the_readmes_figure_is_drawn_from_the_demo_studys_results(tmp_path, capsys):
    """``bresa report --readme`` also draws the README's figure, results/demo/comparison.png (what ``make
    demo`` draws), from the demo study's two methods; without their results it leaves the figure alone."""
    from bresa_agent.experiments.readme_block import README_FIGURE, update_readme_figure

    shutil.copy(ROOT / "README.md", tmp_path / "README.md")
    (tmp_path / "results").mkdir()
    assert update_readme_figure(tmp_path / "results") is None
    assert bresa(["report", "--readme", str(tmp_path / "README.md")]) == 0
    assert "no demo results for its figure" in capsys.readouterr().out
    assert not (tmp_path / "results" / README_FIGURE).exists()
    fake_run(tmp_path / "results", "demo", "nav", "bresa", [(12, 1), (9, 0)], 2)
    fake_run(tmp_path / "results", "demo", "nav", "baseline", [(3, 2)], 2)
    assert update_readme_figure(tmp_path / "results") is None  # a seed of the baseline still to come
    fake_run(tmp_path / "results", "demo", "nav", "baseline", [(3, 2), (5, 1)], 2)
    assert bresa(["report", "--readme", str(tmp_path / "README.md")]) == 0
    figure = tmp_path / "results" / README_FIGURE
    assert f"its figure {figure}" in capsys.readouterr().out
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and figure.stat().st_size > 5000
    assert "](results/demo/comparison.png)" in (ROOT / "README.md").read_text()  # the README shows it ...
    assert (ROOT / "results" / README_FIGURE).is_file()  # ... and it is committed


def test_the_demo_study_trains_what_make_demo_trains():
    """The README's figure is drawn from ``bresa study demo``'s runs and called what ``make demo`` draws: the
    study's runs are config/nav_demo.yaml's, for each method, on the Makefile's DEMO_SEEDS."""
    import re

    from bresa_agent.config import load_run_config
    from bresa_agent.experiments.study_config import load_study

    study = load_study("demo")
    demo_yaml = ROOT / "ros2_ws" / "src" / "bresa_agent" / "config" / "nav_demo.yaml"
    for method in ("bresa", "baseline"):
        assert study.runs[("default", method)] == load_run_config("nav", method, config=demo_yaml)
    seeds = re.search(r"^DEMO_SEEDS \?= (.+)$", (ROOT / "Makefile").read_text(), re.M).group(1).split()
    assert list(study.seeds) == [int(k) for k in seeds]
