"""What ``bresa report`` writes and what a study's commit takes (issue 32's audit): a report's outputs in a
results folder are never committed with the study's files; Table I renders only the study's own model test."""

import json
import shutil
import subprocess
from pathlib import Path

from bresa_agent.experiments.results_export import commit_results

ROOT = Path(__file__).resolve().parents[4]
"""The repository: its .gitignore and results/."""


def git(repo, *args):
    return subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True, check=True).stdout


def test_a_studys_commit_does_not_take_the_report_written_into_its_results_folder(tmp_path):
    repo = tmp_path / "repo"
    repo.mkdir()
    git(repo, "init", "-q")
    git(repo, "config", "user.email", "test@example.org")
    git(repo, "config", "user.name", "test")
    shutil.copy(ROOT / ".gitignore", repo / ".gitignore")
    folder = repo / "results" / "study"
    (folder / "default" / "bresa" / "seed_0").mkdir(parents=True)
    (folder / "study.yaml").write_text("study: study\n")
    (folder / "default" / "bresa" / "seed_0" / "episodes.csv").write_text("episode\n1\n")
    (folder / "report.md").write_text("# Report\n")  # what `bresa report results/study` writes
    (folder / "figures").mkdir()
    (folder / "figures" / "fig5_default.png").write_bytes(b"\x89PNG")
    assert commit_results(folder, "results/study: seed 0") is not None
    assert sorted(git(repo, "ls-files").split()) == [
        "results/study/default/bresa/seed_0/episodes.csv",
        "results/study/study.yaml",
    ]
    # the repository's own results folders: nothing tracked there is a report's output
    tracked = git(ROOT, "ls-files", "results").split()
    assert not [p for p in tracked if p.endswith("/report.md") or "/figures/" in p]


def maze_study(results, evaluate, perturbation):
    """``results/maze_main`` of a study with a model test (200 runs) and a perturbation test at 5, 10, 20 N:
    Bresa's two seeds (seed 1 the best), its test files as given."""
    import yaml

    root = results / "maze_main"
    group = root / "default" / "bresa"
    group.mkdir(parents=True, exist_ok=True)
    (root / "study.yaml").write_text(
        yaml.safe_dump(
            {
                "study": "maze_main",
                "task": "maze",
                "seeds": 2,
                "settings": [{"name": "default", "set": []}],
                "model_test": {"episodes": 200, "methods": ["bresa"], "test_seed": 10000},
                "perturbation_test": {"forces": [5, 10, 20], "episodes": 200},
            }
        )
    )
    runs = [
        {"seed": 0, "episodes": 500, "successes": 100, "violations": 50, "wall_s": 1.0},
        {"seed": 1, "episodes": 500, "successes": 300, "violations": 20, "wall_s": 1.0},
    ]
    (group / "summary.json").write_text(
        json.dumps(
            {
                "task": "maze",
                "method": "bresa",
                "episodes": 500,
                "runs": runs,
                "mean_successes": 200.0,
                "mean_violations": 35.0,
            }
        )
    )
    for k in (0, 1):
        (group / f"seed_{k}").mkdir(exist_ok=True)
        (group / f"seed_{k}" / "episodes.csv").write_text("episode,return,success,violation\n1,0.5,1,0\n")
    for name, data in (("evaluate.json", evaluate), ("perturbation.json", perturbation)):
        (group / name).unlink(missing_ok=True)
        if data is not None:
            (group / name).write_text(json.dumps(data))
    return root


TEST = {
    "seed": 1,
    "test_seed": 10000,
    "runs": 200,
    "successes": 198,
    "violations": 1,
    "ratio": 198.0,
    "success_rate": 0.99,
    "reflexes": 12,
    "errors": 2,
    "deterministic": True,
}
PUSHED = {
    "seed": 1,
    "test_seed": 10000,
    "runs": 200,
    "forces": [5, 10, 20],
    "push_rate": 0.5,
    "push_duration": 0.2,
    "levels": [
        {
            "push_force": 5,
            **{k: TEST[k] for k in ("runs", "successes", "violations", "ratio", "success_rate", "reflexes", "errors")},
        }
    ],
}


def test_table_one_is_the_studys_model_test_of_the_best_seed_with_errors_and_the_levels_to_come(tmp_path):
    from bresa_agent.experiments.readme_block import readme_block
    from bresa_agent.experiments.report import write_report

    results = tmp_path / "results"
    root = maze_study(results, TEST, PUSHED)
    md = write_report(root).read_text()
    assert "| ours: default / bresa | model test | 1 | 200 | 198 | 1 | 198.00 | 99.0% | 12 | 2 |" in md
    assert (
        "| ours: default / bresa | pushes of 5 N (0.5/s, 0.2 s each) | 1 | 200 | 198 | 1 | 198.00 | 99.0% | 12 | 2 |"
        in md
    )
    for force in (10, 20):
        row = f"| ours: default / bresa | pushes of {force} N (0.5/s, 0.2 s each) | - | - | not run yet | not run yet |"
        assert row in md
    assert "| errors |" in md and "Not rendered as Table I" not in md
    assert (
        "| [`maze_main`](results/maze_main) | model test | 1 | 200 | 198 | 1 | 198.00 | 99.0% | 12 | 2 |"
        in readme_block(results)
    )
    # a user's `bresa evaluate` of another seed, stochastic or shorter wrote the same file: not Table I
    for change, why in [
        ({"seed": 0}, "seed 0, not the best seed 1"),
        ({"deterministic": False}, "stochastic task actions"),
        ({"runs": 50}, "50 runs, not the study's 200"),
        ({"test_seed": 7}, "test seed 7, not the study's 10000"),
    ]:
        root = maze_study(results, {**TEST, **change}, None)
        md = write_report(root).read_text()
        assert (
            f"- `default/bresa`: evaluate.json is not the study's model test ({why}): `bresa study` runs it again" in md
        )
        assert "| ours: default / bresa | model test |" not in md
        assert "[`maze_main`](results/maze_main) | model test |" not in readme_block(results)
    root = maze_study(results, TEST, {**PUSHED, "seed": 0})
    md = write_report(root).read_text()
    assert "perturbation.json is not the study's model test (seed 0, not the best seed 1)" in md
    assert "| ours: default / bresa | pushes of 5 N | - | - | not run yet |" in md  # its levels: to run again
    assert "| ours: default / bresa | model test | 1 |" in md


def test_a_study_runs_its_model_test_again_over_a_stochastic_one(tmp_path):
    """``bresa evaluate --stochastic`` writes ``evaluate.json`` too: the study does not take it as its test."""
    from bresa_agent.experiments.study_config import load_study
    from bresa_agent.experiments.study_outputs import StudyGroup
    from bresa_agent.experiments.study_plan import JobGraph

    study = load_study("smoke")
    setting = study.settings[0]
    group = tmp_path / setting.name / "bresa"
    group.mkdir(parents=True)
    runs = [{"seed": k, "episodes": study.episodes, "successes": 2 - k, "violations": 0} for k in study.seeds]
    (group / "summary.json").write_text(json.dumps({"runs": runs}))
    for k in study.seeds:
        (group / f"seed_{k}").mkdir()
        (group / f"seed_{k}" / "episodes.csv").write_text("episode\n1\n")
    g = StudyGroup(study, setting, "bresa", tmp_path)
    (job,) = JobGraph(study, tmp_path, {(setting.name, "bresa"): g}, (set(), set(), set()), {}).test_jobs(g)
    test = {"seed": 0, "runs": job.episodes, "test_seed": job.test_seed, "deterministic": True}
    (group / "evaluate.json").write_text(json.dumps(test))
    assert g.test_done(job)
    (group / "evaluate.json").write_text(json.dumps({**test, "deterministic": False}))
    assert not g.test_done(job)
