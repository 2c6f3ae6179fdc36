"""Results as data (issue 32, section 6): ``bresa results export`` keeps only the small files, ``bresa study
--results DIR --commit`` exports and commits each finished job, a fresh study directory resumes from DIR
without training its seeds again (but the model test's best seed, whose checkpoint DIR does not hold), and
``bresa report`` makes its tables and figures from DIR alone; the perturbation test on a tiny maze run."""

import json
import shutil
import subprocess

import pytest
import yaml

from bresa_agent.cli import main as bresa
from bresa_agent.experiments.readme_block import README_BEGIN, README_END, readme_block, readme_with_block
from bresa_agent.experiments.results_export import export_study, regenerate_readme
from bresa_agent.experiments.study import main as study_main
from bresa_agent.training.model_test import default_out

from agent_test_helpers import read_json as read

SMOKE = ["smoke", "--set", "episodes=1", "--settings", "sigma_0.02", "--workers", "2", "--quiet"]
"""The shipped smoke study, one episode per seed, one of its settings (both methods, two seeds, the model test)."""
SMALL_FILES = {
    "study.yaml",
    "study.json",
    "provenance.json",
    "config.yaml",
    "layout.json",
    "summary.json",
    "episodes.csv",
    "offline.json",
    "violations.csv",
    "evaluate.json",
    "meta.json",
}
MAZE_SMALL = [
    "offline.n_tuples=150",
    "agent.pretrain_steps=20",
    "agent.batch_size=32",
    "agent.hidden=[32, 32]",
    "agent.learning_starts=8",
    "agent.buffer_size=5000",
    "env.horizon=6",
]


def git(repo, *args):
    return subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True, check=True).stdout


@pytest.fixture(scope="module")
def committed(tmp_path_factory):
    """The smoke study run with ``--results repo/results/smoke --commit`` in a git repository of its own."""
    base = tmp_path_factory.mktemp("results")
    repo = base / "repo"
    repo.mkdir()
    git(repo, "init", "-q")
    git(repo, "config", "user.email", "test@example.org")
    git(repo, "config", "user.name", "test")
    (repo / "README.md").write_text(f"# a project\n\n{README_BEGIN}\n{README_END}\n\nthe rest\n")
    git(repo, "add", "README.md")
    git(repo, "commit", "-q", "-m", "the README, its results block empty")
    (repo / "other.txt").write_text("not the study's: never committed by it\n")
    results = repo / "results" / "smoke"
    assert study_main([*SMOKE, "--out", str(base / "runs"), "--results", str(results), "--commit"]) == 0
    return base, repo, results


def test_the_results_folder_holds_only_the_small_files_and_a_commit_per_job(committed):
    base, repo, results = committed
    out = base / "runs"
    files = [p for p in results.rglob("*") if p.is_file()]
    traces = {p.relative_to(results).as_posix() for p in files if p.parent.name == "trajectories"}
    assert {p.name for p in files if p.parent.name != "trajectories"} <= SMALL_FILES
    assert not any(p.suffix in (".pt", ".npz") for p in files)
    assert traces == {  # Fig. 7's: the nav training's first (and last) episode, of one seed per group
        f"sigma_0.02/{m}/seed_0/trajectories/episode_1{end}.csv"
        for m in ("bresa", "baseline")
        for end in ("", "_actions")
    }
    assert sum(p.stat().st_size for p in files) < 1_000_000
    assert any(out.rglob("checkpoint.pt")) and any(out.rglob("events.out.tfevents*"))  # (which stay in --out)
    for method in ("bresa", "baseline"):
        group = "sigma_0.02/" + method
        assert read(results / group / "summary.json")["runs"] == read(out / group / "summary.json")["runs"]
        for seed in (0, 1):
            for name in ("episodes.csv", "offline.json"):
                assert (results / group / f"seed_{seed}" / name).read_bytes() == (
                    out / group / f"seed_{seed}" / name
                ).read_bytes()
        assert read(results / "sigma_0.08" / method / "summary.json")["runs"] == []  # left for a later run
    assert read(results / "sigma_0.02/bresa/evaluate.json") == read(out / "sigma_0.02/bresa/evaluate.json")
    assert (results / "sigma_0.02/bresa/evaluate/episodes.csv").is_file()
    assert not (results / "sigma_0.02/bresa/evaluate/episode_1.csv").exists()  # a recorded trajectory stays out
    provenance = read(results / "provenance.json")
    assert provenance["source"] == "the running study" and provenance["cpu"] and provenance["host"]
    assert read(results / "study.json")["invocations"][-1]["code"]["describe"] == provenance["describe"]
    log = git(repo, "log", "--format=%s").splitlines()
    assert sorted(log) == sorted(
        [
            "the README, its results block empty",
            "results/smoke: the study's record",
            "results/smoke: sigma_0.02/bresa model test",
            *(f"results/smoke: sigma_0.02/{m} seed {k}" for m in ("bresa", "baseline") for k in (0, 1)),
        ]
    )
    assert git(repo, "status", "--porcelain") == "?? other.txt\n"  # every result committed, nothing else
    # the README's generated block follows the results in the same commits: the last one left it true
    readme = (repo / "README.md").read_text()
    assert readme == readme_with_block(readme, readme_block(repo / "results"), repo / "README.md")
    assert f"{README_BEGIN}\n{README_END}" not in readme and readme.endswith("the rest\n")  # (filled, kept around)
    touched = git(repo, "log", "--format=%s", "--", "README.md").splitlines()
    assert len(touched) == 2 and touched[-1] == "the README, its results block empty"  # once filled, then true


def test_a_readme_with_changes_of_its_own_is_left_alone(committed, tmp_path):
    """A results commit does not take a README that someone is editing: it says so and leaves the file."""
    _, repo, results = committed
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(repo), str(clone)], check=True)
    edited = (clone / "README.md").read_text() + "a line being written\n"
    (clone / "README.md").write_text(edited)
    readme, why = regenerate_readme(clone / "results" / "smoke")
    assert readme is None and "uncommitted changes" in why and "bresa report --readme" in why
    assert (clone / "README.md").read_text() == edited
    git(clone, "checkout", "-q", "--", "README.md")
    assert regenerate_readme(clone / "results" / "smoke") == (None, None)  # clean and already true: nothing to do
    assert git(clone, "status", "--porcelain") == ""


def test_a_fresh_study_directory_resumes_from_the_results_and_retrains_only_the_tests_seed(committed, tmp_path, capsys):
    _, _, results = committed
    assert study_main([*SMOKE, "--out", str(tmp_path / "fresh"), "--results", str(results)]) == 0
    record = read(tmp_path / "fresh/study.json")
    assert (record["ran"], record["skipped"]) == (0, 5) and not any((tmp_path / "fresh").rglob("checkpoint.pt"))
    assert len(record["invocations"]) == 2  # the results' record goes on
    for method in ("bresa", "baseline"):
        assert (
            read(tmp_path / "fresh/sigma_0.02" / method / "summary.json")["runs"]
            == read(results / "sigma_0.02" / method / "summary.json")["runs"]
        )
    # without its model test, the best seed is trained again first (its checkpoint is not in the results)
    copy = tmp_path / "copy"
    shutil.copytree(results, copy)
    (copy / "sigma_0.02/bresa/evaluate.json").unlink()
    capsys.readouterr()
    assert study_main([*SMOKE, "--out", str(tmp_path / "again"), "--results", str(copy)]) == 0
    err = capsys.readouterr().err
    seed = read(results / "sigma_0.02/bresa/evaluate.json")["seed"]
    assert f"needs its best seed {seed}'s checkpoint" in err and "every episode as in the results" in err
    record = read(tmp_path / "again/study.json")
    assert sorted(j["job"] for j in record["jobs"] if j["status"] == "done") == [
        "sigma_0.02/bresa/model_test",
        f"sigma_0.02/bresa/seed_{seed}",
    ]
    assert read(copy / "sigma_0.02/bresa/evaluate.json") == read(results / "sigma_0.02/bresa/evaluate.json")
    assert (copy / f"sigma_0.02/bresa/seed_{seed}/episodes.csv").read_bytes() == (
        results / f"sigma_0.02/bresa/seed_{seed}/episodes.csv"
    ).read_bytes()


def test_the_report_is_made_from_the_results_folder_alone(committed, tmp_path):
    _, _, results = committed
    copy = tmp_path / "smoke"
    shutil.copytree(results, copy)
    assert bresa(["report", str(copy)]) == 0
    md = (copy / "report.md").read_text()
    assert "## Model test (Table I)" in md and "| ours: sigma_0.02 / bresa | model test |" in md
    assert "| real world: obstacles, human perturbation | - | 10 | 10 | 0 | - | 100% | - |" in md
    assert "## Compute: where the training time went" in md and "| sigma_0.02 | bresa | 2 |" in md
    assert (copy / "figures/fig5_sigma_0.02.png").stat().st_size > 10_000
    assert (copy / "figures/fig8_sigma_0.02.png").stat().st_size > 10_000


def test_export_from_the_command_line_and_what_it_refuses(committed, tmp_path, capsys):
    base, _, results = committed
    assert bresa(["results", "export", str(base / "runs"), "--to", str(tmp_path / "x")]) == 0
    assert "4 finished seeds" in capsys.readouterr().out
    assert (
        read(tmp_path / "x/sigma_0.02/bresa/summary.json")["runs"]
        == read(results / "sigma_0.02/bresa/summary.json")["runs"]
    )
    # a seed only the destination holds stays (an export never loses a finished seed)
    summary = read(base / "runs/sigma_0.02/baseline/summary.json")
    partial = tmp_path / "partial"
    shutil.copytree(base / "runs", partial, ignore=shutil.ignore_patterns("*.pt", "*.npz", "tb"))
    (partial / "sigma_0.02/baseline/summary.json").write_text(json.dumps({**summary, "runs": summary["runs"][:1]}))
    assert export_study(partial, tmp_path / "x")["seeds"] == 4
    assert read(tmp_path / "x/sigma_0.02/baseline/summary.json")["runs"] == summary["runs"]
    config = yaml.safe_load((partial / "sigma_0.02/bresa/config.yaml").read_text())
    config["agent"]["gamma_safe"] = 0.5
    (partial / "sigma_0.02/bresa/config.yaml").write_text(yaml.safe_dump(config))
    assert bresa(["results", "export", str(partial), "--to", str(tmp_path / "x")]) == 2
    assert "another config" in capsys.readouterr().err
    assert bresa(["results", "export", str(tmp_path / "nothing"), "--to", str(tmp_path / "y")]) == 2
    assert "not a study directory" in capsys.readouterr().err and not (tmp_path / "y").exists()
    assert study_main([*SMOKE, "--out", str(tmp_path / "o"), "--commit"]) == 2
    assert study_main([*SMOKE, "--out", str(tmp_path / "o"), "--results", str(tmp_path / "r"), "--commit"]) == 2
    assert "not in a git work tree" in capsys.readouterr().err and not (tmp_path / "o").exists()


def test_the_perturbation_test_runs_the_model_test_with_pushes_per_force(tmp_path, capsys):
    spec = {
        "study": "tiny_maze",
        "task": "maze",
        "episodes": 1,
        "seeds": 1,
        "methods": ["bresa"],
        "set": MAZE_SMALL,
        "model_test": {"episodes": 2},
        "perturbation_test": {"forces": [5, 20], "episodes": 2},
    }
    (tmp_path / "maze.yaml").write_text(yaml.safe_dump(spec))
    out = tmp_path / "out"
    assert (
        study_main([str(tmp_path / "maze.yaml"), "--out", str(out), "--results", str(tmp_path / "res"), "--quiet"]) == 0
    )
    group = out / "default/bresa"
    levels = read(group / "perturbation.json")
    assert (levels["seed"], levels["forces"], levels["push_rate"], levels["push_duration"]) == (0, [5, 20], 0.5, 0.2)
    assert [lv["push_force"] for lv in levels["levels"]] == [5, 20]
    for level in levels["levels"]:
        pushed = read(group / default_out(None, [f"env.push_force={level['push_force']}"]))
        assert pushed["env"] == [f"env.push_force={level['push_force']}"] and pushed["runs"] == 2
        assert {k: pushed[k] for k in ("successes", "violations", "reflexes")} == {
            k: level[k] for k in ("successes", "violations", "reflexes")
        }
    # the same test as `bresa evaluate --set env.push_force=5` on the trained run
    assert (
        bresa(
            [
                "evaluate",
                "--run",
                str(group),
                "--episodes",
                "2",
                "--set",
                "env.push_force=5",
                "--out",
                str(tmp_path / "by_hand.json"),
            ]
        )
        == 0
    )
    by_hand, study_made = read(tmp_path / "by_hand.json"), read(group / "evaluate_push_force5.json")
    assert by_hand == study_made
    assert read(group / "evaluate.json").get("env") is None  # the model test itself: no pushes
    assert read(tmp_path / "res/default/bresa/perturbation.json") == levels
    assert bresa(["report", str(tmp_path / "res")]) == 0
    md = (tmp_path / "res/report.md").read_text()
    assert "| ours: default / bresa | pushes of 20 N (0.5/s, 0.2 s each) | 0 | 2 |" in md
    record = read(out / "study.json")
    assert sorted(j["job"] for j in record["jobs"]) == [
        "default/bresa/model_test",
        "default/bresa/model_test_push_force20",
        "default/bresa/model_test_push_force5",
        "default/bresa/seed_0",
    ]
    assert study_main([str(tmp_path / "maze.yaml"), "--out", str(out), "--quiet"]) == 0
    assert read(out / "study.json")["ran"] == 0  # every level done: skipped on a rerun
    # the nav task has no pushes: refused before anything runs
    (tmp_path / "nav.yaml").write_text(yaml.safe_dump({**spec, "task": "nav", "set": []}))
    assert study_main([str(tmp_path / "nav.yaml"), "--out", str(tmp_path / "nav"), "--quiet"]) == 2
    assert "perturbation_test" in capsys.readouterr().err and not (tmp_path / "nav").exists()
