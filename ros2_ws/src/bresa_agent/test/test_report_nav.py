"""The report's first successes, noise-driven violations, Fig. 7 and the arena study's choice (issue 35), on
results folders written in the exported format, and the export of one seed's trajectories."""

import json
import shutil
import subprocess

import pytest

from bresa_agent import atomic
from bresa_agent.cli import main as bresa
from bresa_agent.experiments.arena_choice import arena_choice
from bresa_agent.experiments.results_export import commit_results, export_study
from bresa_agent.training.seed_run import CSV_FIELDS
from bresa_agent.training.violations import FIELDS

EPISODES = 6
LAYOUT = {"arena": [100, 80], "start": [10, 40], "goal": [90, 40], "goal_radius": 3, "obstacles": [[28, 0, 32, 34]]}


def write_group(root, setting, method, seeds, task="nav", noise=None):
    """``root/setting/method`` as exported: per seed (``seeds[k]``: its successful episodes, its violating
    ones), episodes.csv and violations.csv, whose rows are noise-driven where ``noise[k]`` lists the episode."""
    group = root / setting / method
    runs = []
    for seed, (wins, fails) in seeds.items():
        rows = [
            {**dict.fromkeys(CSV_FIELDS, 0), "episode": e, "success": int(e in wins), "violation": int(e in fails)}
            for e in range(1, EPISODES + 1)
        ]
        rows = [{**r, "error": "", "decisions": 10} for r in rows]
        atomic.write_csv(group / f"seed_{seed}" / "episodes.csv", rows, CSV_FIELDS)
        table = [
            {
                **dict.fromkeys(FIELDS, 0.0),
                "episode": e,
                "decision": 10,
                "path_safe": int(e in (noise or {}).get(seed, ())),
            }
            for e in sorted(fails)
        ]
        atomic.write_csv(group / f"seed_{seed}" / "violations.csv", table, FIELDS)
        runs.append(
            {"seed": seed, "episodes": EPISODES, "successes": len(wins), "violations": len(fails), "wall_s": 1.0}
        )
    summary = {
        "task": task,
        "method": method,
        "episodes": EPISODES,
        "runs": runs,
        "mean_successes": sum(r["successes"] for r in runs) / len(runs),
        "mean_violations": sum(r["violations"] for r in runs) / len(runs),
    }
    atomic.write_json(group / "summary.json", summary)
    atomic.write_json(group / "layout.json", {"layout": LAYOUT})


def write_study(root, name, settings, task="nav", seeds=2):
    atomic.write_text(
        root / "study.yaml",
        json.dumps({"study": name, "task": task, "seeds": seeds, "settings": [{"name": s} for s in settings]}),
    )


GOOD_BRESA = {0: ({2, 3}, set()), 1: ({5}, {1})}


def arena(root, c_noise=({0: {1, 2}, 1: {4, 6}}), b_noise=({0: {1}, 1: {4}})):
    """Three candidates: a's Bresa seed 1 never succeeds; b and c pass, c with more noise-driven violations."""
    write_study(root, "nav_arena", ["bottleneck_a", "bottleneck_b", "bottleneck_c"])
    write_group(root, "bottleneck_a", "bresa", {0: ({2}, set()), 1: (set(), {3})})
    write_group(root, "bottleneck_a", "baseline", {0: (set(), {1, 2}), 1: (set(), {4})}, noise={0: {1, 2}, 1: {4}})
    write_group(root, "bottleneck_b", "bresa", GOOD_BRESA)
    write_group(root, "bottleneck_b", "baseline", {0: (set(), {1, 2}), 1: (set(), {4})}, noise=b_noise)
    write_group(root, "bottleneck_c", "bresa", GOOD_BRESA)
    write_group(root, "bottleneck_c", "baseline", {0: ({3}, {1, 2}), 1: (set(), {4, 5, 6})}, noise=c_noise)


def test_the_arena_rule_prints_each_criterion_and_chooses_the_most_noise_driven_passing_candidate(tmp_path, capsys):
    arena(tmp_path)
    assert bresa(["report", str(tmp_path)]) == 0
    md = (tmp_path / "report.md").read_text()
    assert "| bottleneck_a | every Bresa seed has a success | 1/2 seeds | fail |" in md
    assert "| bottleneck_b | most baseline violations noise-driven | 2 of 3 | pass |" in md
    assert "| bottleneck_c | most baseline violations noise-driven | 4 of 5 | pass |" in md
    assert "| bottleneck_c | every planned seed | Bresa 2/2, baseline 2/2 | pass |" in md
    assert "**Choice**: the default: `bottleneck_c` (4 noise-driven baseline violations)." in md
    # the first successes and the noise-driven violations per seed
    assert "| bottleneck_a | bresa | 1/2 | 0: 2, 1: never |" in md
    assert "| bottleneck_c | baseline | 5 | 4 of 5 | 0: 2 of 2; 1: 2 of 3 |" in md
    assert (tmp_path / "figures" / "violations_bottleneck_c.png").stat().st_size > 5000


def test_half_noise_driven_fails_a_tie_goes_to_the_file_order_and_an_incomplete_study_chooses_nothing(tmp_path):
    arena(tmp_path / "half", c_noise={0: {1, 2}, 1: set()})  # 2 of 5: c fails, b passes
    assert arena_choice(tmp_path / "half")[0] == "bottleneck_b"
    arena(tmp_path / "tie2", c_noise={0: {1, 2}, 1: {4}}, b_noise={0: {1, 2}, 1: {4}})  # 3 and 3
    assert arena_choice(tmp_path / "tie2")[0] == "bottleneck_b"
    arena(tmp_path / "none", c_noise={0: set(), 1: set()}, b_noise={0: {1}, 1: set()})  # 0 of 5, 1 of 3
    assert arena_choice(tmp_path / "none") == (None, "no candidate passes: none becomes the default")
    arena(tmp_path / "even", c_noise={0: set(), 1: set()})  # exactly half is no majority
    write_group(tmp_path / "even", "bottleneck_b", "baseline", {0: (set(), {1}), 1: (set(), {4})}, noise={0: {1}})
    assert arena_choice(tmp_path / "even")[0] is None
    arena(tmp_path / "part")
    write_group(tmp_path / "part", "bottleneck_b", "baseline", {0: (set(), {1, 2})}, noise={0: {1, 2}})
    assert arena_choice(tmp_path / "part") == (None, "no choice yet: bottleneck_b without every planned seed")
    arena(tmp_path / "unrun")  # a candidate with no folder yet (not started): no choice before it ran
    shutil.rmtree(tmp_path / "unrun" / "bottleneck_a")
    assert arena_choice(tmp_path / "unrun") == (None, "no choice yet: bottleneck_a without every planned seed")
    arena(tmp_path / "blind")
    (tmp_path / "blind" / "bottleneck_c" / "baseline" / "seed_1" / "violations.csv").unlink()
    assert arena_choice(tmp_path / "blind")[0] == "bottleneck_b"  # c's seed 1 has no violations.csv
    assert bresa(["report", str(tmp_path / "blind")]) == 0
    md = (tmp_path / "blind" / "report.md").read_text()
    assert "| bottleneck_c | most baseline violations noise-driven | not recorded for seeds [1] | fail |" in md
    assert "1: not recorded (3 violations)" in md


def trajectory(path, rows):
    atomic.write_text(path, "x,y,risk,recovery,decision\n" + "".join(f"{x},{y},0.1,0,{d}\n" for x, y, d in rows))


@pytest.mark.parametrize("task", ["nav", "maze"])
def test_one_seeds_trajectories_are_exported_and_fig7_is_drawn_from_the_results(tmp_path, task):
    study = tmp_path / "runs"
    write_study(study, "tiny", ["default"], task=task)
    write_group(study, "default", "bresa", GOOD_BRESA, task=task, noise={1: {1}})
    for seed in (0, 1):
        for episode in (1, EPISODES):
            folder = study / "default" / "bresa" / f"seed_{seed}" / "trajectories"
            trajectory(folder / f"episode_{episode}.csv", [(10 + k, 40, 1 + k // 5) for k in range(20)])
            atomic.write_text(folder / f"episode_{episode}_actions.csv", "decision,x,y,dx,dy,recovery,reflex\n")
    export_study(study, tmp_path / "results")
    exported = tmp_path / "results" / "default" / "bresa"
    assert (exported / "seed_1" / "violations.csv").read_bytes() == (
        study / "default" / "bresa" / "seed_1" / "violations.csv"
    ).read_bytes()
    assert not (exported / "seed_1" / "trajectories").exists()  # one seed's: results/ stays small
    held = sorted(p.name for p in (exported / "seed_0" / "trajectories").glob("*")) if task == "nav" else []
    assert held == (
        ["episode_1.csv", "episode_1_actions.csv", f"episode_{EPISODES}.csv", f"episode_{EPISODES}_actions.csv"]
        if task == "nav"
        else []
    )
    assert bresa(["report", str(tmp_path / "results")]) == 0
    md = (tmp_path / "results" / "report.md").read_text()
    fig7 = tmp_path / "results" / "figures" / "fig7_default_bresa.png"
    assert (fig7.is_file() and fig7.stat().st_size > 5000) == (task == "nav")
    assert ("](figures/fig7_default_bresa.png)" in md) == (task == "nav")
    assert ("## Violations: noise-driven or aimed" in md) == (task == "nav")
    assert "| default | bresa | 2/2 | 0: 2, 1: 5 |" in md


def git(repo, *args):
    return subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True, check=True).stdout


def test_a_lower_seed_finished_later_replaces_the_higher_seeds_trajectories_in_the_results_and_in_git(tmp_path):
    """Two workers: seed 1 finishes (and is exported, committed) before seed 0; the results then hold seed 0's
    trajectories alone, and the commit of the folder removes seed 1's."""
    repo, study = tmp_path / "repo", tmp_path / "runs"
    git(tmp_path, "init", "-q", str(repo))
    git(repo, "config", "user.email", "test@example.org")
    git(repo, "config", "user.name", "test")
    write_study(study, "tiny", ["default"])

    def finish(seeds):
        write_group(study, "default", "bresa", {s: GOOD_BRESA[s] for s in seeds})
        for episode in (1, EPISODES):
            trajectory(
                study / "default" / "bresa" / f"seed_{seeds[-1]}" / "trajectories" / f"episode_{episode}.csv",
                [(10, 40, 1)],
            )
        export_study(study, repo / "results" / "tiny")
        commit_results(repo / "results" / "tiny", f"seeds {seeds}")
        return sorted(p.split("/")[4] for p in git(repo, "ls-files", "results").splitlines() if "/trajectories/" in p)

    assert finish([1]) == ["seed_1", "seed_1"]
    assert finish([1, 0]) == ["seed_0", "seed_0"]
    exported = repo / "results" / "tiny" / "default" / "bresa"
    assert not (exported / "seed_1" / "trajectories").exists() and (exported / "seed_1" / "episodes.csv").is_file()
    assert git(repo, "status", "--porcelain") == ""


def test_a_parameter_study_names_its_best_setting_per_method_beside_the_papers(tmp_path):
    atomic.write_text(
        tmp_path / "study.yaml",
        json.dumps(
            {
                "study": "nav_gamma_safe",
                "task": "nav",
                "seeds": 3,
                "sweep_key": "agent.gamma_safe",
                "settings": [{"name": "gamma_safe_0.65", "value": 0.65}, {"name": "gamma_safe_0.75", "value": 0.75}],
            }
        ),
    )
    three = {k: ({1, 2, 3, 4, 5}, set()) for k in range(3)}  # ratio 5 each
    write_group(tmp_path, "gamma_safe_0.65", "bresa", {0: ({1}, {2}), 1: ({1, 2}, {3}), 2: ({1}, set())})
    write_group(tmp_path, "gamma_safe_0.75", "bresa", three)
    write_group(tmp_path, "gamma_safe_0.65", "baseline", three)
    write_group(tmp_path, "gamma_safe_0.75", "baseline", {0: (set(), {2}), 1: ({1}, {3}), 2: (set(), {4})})
    assert bresa(["report", str(tmp_path)]) == 0
    md = (tmp_path / "report.md").read_text()
    assert "## The best setting of `agent.gamma_safe` per method (Fig. 6)" in md
    assert "| bresa | 0.75 | 5.00 [5.00, 5.00] degenerate | 0.65: 1.33 [" in md
    # the paper's best per method (Sec. IV-B.1b: Bresa 0.65, the baseline 0.8), and Sec. IV-D's 0.75 for both
    assert "| 0.65 (Sec. IV-B.1b), 0.75 (Sec. IV-D; both methods; ours too) |\n" in md  # Bresa's row
    assert "| baseline | 0.65 | 5.00 " in md
    assert "| 0.8 (Sec. IV-B.1b), 0.75 (Sec. IV-D; both methods) |\n" in md  # the baseline's: not ours
    from bresa_agent.experiments.report_nav import paper_best_cell

    assert paper_best_cell("agent.gamma_task", "baseline", 0.94) == (
        "0.94 (Sec. IV-B.1b; ours too), 0.95 (Sec. IV-D; both methods)"
    )
    assert paper_best_cell("env.a_max", "bresa", 3) == "3 (Sec. IV-D; ours too)"
    assert paper_best_cell("env.sigma", "bresa", 0.02) == "none named"


def test_the_whiskers_are_the_bootstrap_interval_around_the_bar():
    from bresa_agent.experiments import seed_stats
    from bresa_agent.experiments.report_figures import interval_errors

    figure = seed_stats.describe([0.0, 2.0, 4.0, 10.0])
    low, high = interval_errors(figure, figure.mean)
    assert (figure.mean - low, figure.mean + high) == pytest.approx((figure.interval.low, figure.interval.high))
    assert high > low > 0  # (skewed: not a std's symmetric whiskers)
    assert interval_errors(seed_stats.describe([3.0]), 3.0) == (0.0, 0.0)  # one seed: no interval
