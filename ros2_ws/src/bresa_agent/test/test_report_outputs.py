"""What ``bresa report`` writes and what a study's commit takes (issue 32's audit): a report's outputs in a
results folder are never committed with the study's files; Table I renders only the study's own model test."""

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
