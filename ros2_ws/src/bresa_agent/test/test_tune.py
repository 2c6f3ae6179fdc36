"""Tuning (``bresa tune``): a two-trial run writes a loadable best config and resumes with new draws, a
trial's chunked training is the unchunked one's, a trial below the earlier ones' median is pruned, and an
interrupted trial (Ctrl-C, or its process killed) is queued again to train on in its own directory."""

import csv
import os
import shlex
import signal
import subprocess
import sys

import optuna
import pytest
import yaml

from bresa_agent.cli import main as bresa
from bresa_agent.config import load_run_config, load_saved_run
from bresa_agent.experiments.tune import trial_config

from agent_test_helpers import STUDY_BASE as BASE
from agent_test_helpers import interrupt_when, wait_until


def _rows(path):
    """episodes.csv without its timing columns."""
    with open(path, newline="") as f:
        return [{k: v for k, v in r.items() if not k.endswith("_s")} for r in csv.DictReader(f)]


ONCE = ("offline.json", "trajectories/episode_1.csv")
"""A seed's files that only its start writes (the offline data and pretraining, the first episode): a
training resumed from the checkpoint leaves them as they were; one begun again writes them anew."""


def _stopped(seed_dir):
    """(episodes.csv's rows, the episodes of checkpoint.pt, the ``ONCE`` files' inode and mtime) of a seed
    whose training was stopped."""
    from bresa_agent.training.seed_run import load_checkpoint

    once = {name: ((seed_dir / name).stat().st_ino, (seed_dir / name).stat().st_mtime_ns) for name in ONCE}
    return _rows(seed_dir / "episodes.csv"), load_checkpoint(seed_dir / "checkpoint.pt")["episode"], once


def _trained_on(stopped, seed_dir):
    """The seed's training went on from its checkpoint, not again from the start: the rows before the stop
    are the first rows after it, and the files of its start were not written again."""
    before, kept, once = stopped
    assert kept >= 1 and len(before) >= kept
    assert _rows(seed_dir / "episodes.csv")[: len(before)] == before
    for name, (inode, mtime) in once.items():
        assert ((seed_dir / name).stat().st_ino, (seed_dir / name).stat().st_mtime_ns) == (inode, mtime), name


def _tune_args(out, episodes):
    return [
        "tune",
        "--task",
        "nav",
        "--trials",
        "1",
        "--out",
        str(out),
        "--seeds",
        "0",
        "--episodes",
        str(episodes),
        "--workers",
        "1",
        "--report-every",
        "2",
        *[a for s in [*BASE, "checkpoint_every=1"] for a in ("--set", s)],
    ]


def test_tune_two_trials_writes_a_loadable_best_yaml_and_resumes(tmp_path, capsys):
    args = [
        "tune",
        "--task",
        "nav",
        "--trials",
        "2",
        "--out",
        str(tmp_path),
        "--seeds",
        "0",
        "--episodes",
        "2",
        "--workers",
        "2",
        *[a for s in BASE for a in ("--set", s)],
    ]
    assert bresa(args) == 0
    out = capsys.readouterr().out
    assert out.count("-> ratio") == 2
    best = yaml.safe_load((tmp_path / "best.yaml").read_text())  # a training config: plain YAML
    run = load_run_config("nav", "bresa", config=tmp_path / "best.yaml")
    # the printed training command is the scored config: best.yaml and the tuning's --set overrides
    command = next(line for line in out.splitlines() if line.startswith("train with it as scored: bresa train "))
    from bresa_agent.training.train import parser as train_parser

    parsed = train_parser().parse_args(shlex.split(command.partition("bresa train ")[2]))  # a command that runs
    assert parsed.config == tmp_path / "best.yaml" and parsed.out == tmp_path / "tuned"
    params = {f"{section}.{k}": v for section in ("agent", "env") for k, v in best.get(section, {}).items()}
    sets = [s for s in BASE if s.partition("=")[0] not in params]  # BASE sets eps_safe, which is tuned
    assert len(sets) == len(BASE) - 1 and len(params) == 4 and str(tmp_path / "best.yaml") in command
    assert all(f"--set {shlex.quote(s)}" in command for s in sets) and command.count("--set") == len(sets)
    assert load_run_config("nav", "bresa", config=tmp_path / "best.yaml", overrides=sets, episodes=2) == trial_config(
        "nav", "bresa", BASE, 2, params
    )
    assert run.agent.gamma_safe == best["agent"]["gamma_safe"] and run.env.a_max == best["env"]["a_max"]
    assert 0.5 <= run.agent.gamma_safe <= 0.95 and 0.85 <= run.agent.gamma_task <= 0.99
    assert 0.1 <= run.agent.eps_safe <= 0.6 and 1.0 <= run.env.a_max <= 4.0
    assert (tmp_path / "tune.db").is_file() and len(list((tmp_path / "trials").iterdir())) == 2
    # each trial reported after episode 1 and 2 (a fifth of 2 episodes: every one), and its seeds trained in
    # those two chunks equal an unchunked training of the same config
    db = optuna.load_study(study_name="bresa_nav_bresa", storage=f"sqlite:///{tmp_path / 'tune.db'}")
    assert [sorted(t.intermediate_values) for t in db.trials] == [[1, 2], [1, 2]]
    from bresa_agent.training.seed_run import train_seed

    trial_0 = tmp_path / "trials/trial_0"
    train_seed(
        load_saved_run(trial_0 / "config.yaml"), 0, tmp_path / "unchunked/seed_0", offline_dir=tmp_path / "offline"
    )
    assert _rows(trial_0 / "seed_0/episodes.csv") == _rows(tmp_path / "unchunked/seed_0/episodes.csv")
    assert bresa(args) == 0  # resumed: two trials are finished, none runs
    assert "-> ratio" not in capsys.readouterr().out and len(list((tmp_path / "trials").iterdir())) == 2
    # one more: new values (the sampler re-seeded with the same seed drew the first trial's again)
    assert bresa([*args[:4], "3", *args[5:]]) == 0
    trials = optuna.load_study(study_name="bresa_nav_bresa", storage=f"sqlite:///{tmp_path / 'tune.db'}").trials
    assert len(trials) == 3 and trials[2].params not in [t.params for t in trials[:2]]
    best_yaml = (tmp_path / "best.yaml").read_text()  # one tuning run per directory: the other method's is refused
    assert bresa([*args, "--method", "baseline"]) == 2 and (tmp_path / "best.yaml").read_text() == best_yaml
    assert "holds the tuning run 'bresa_nav_bresa'" in capsys.readouterr().err


def test_tune_queues_an_interrupted_trial_again_in_its_own_directory_once():
    """A trial failed by its interrupt (Ctrl-C) is queued with its values and trains on in its directory
    (``trials/trial_<n>``) from its seeds' checkpoints; only once, and a resumed one that is interrupted
    again is queued for the same directory. A trial that the heartbeat's callback queued again (its
    process died) trains in the dead trial's directory."""
    from optuna.storages import RetryHeartbeatStaleTrialCallback as Retry

    from bresa_agent.experiments.tune import SPACES, resume_interrupted, trial_dir_number

    space = SPACES["nav"]
    study = optuna.create_study(direction="maximize")
    params = {k: lo for k, (lo, hi, st) in space.items()}
    dists = {k: optuna.distributions.FloatDistribution(lo, hi, step=st) for k, (lo, hi, st) in space.items()}
    study.add_trial(optuna.trial.create_trial(params=params, distributions=dists, value=1.0))  # finished
    left = study.ask(dists)  # trial 1: stopped by Ctrl-C
    assert left.number == 1
    left.set_user_attr("interrupted", True)  # as the objective marks it, before it fails
    study.tell(left, state=optuna.trial.TrialState.FAIL)
    resume_interrupted(study, space)
    trials = study.get_trials(deepcopy=False)
    assert [t.state.name for t in trials] == ["COMPLETE", "FAIL", "WAITING"]
    assert trial_dir_number(trials[2]) == 1
    resume_interrupted(study, space)  # again: trial 2 already resumes it
    assert len(study.get_trials(deepcopy=False)) == 3
    again = study.ask()  # the queued trial runs, and is interrupted too
    assert again.number == 2 and trial_dir_number(again) == 1
    assert {k: again.suggest_float(k, lo, hi, step=st) for k, (lo, hi, st) in space.items()} == trials[1].params
    again.set_user_attr("interrupted", True)
    study.tell(again, state=optuna.trial.TrialState.FAIL)
    resume_interrupted(study, space)
    trials = study.get_trials(deepcopy=False)
    assert len(trials) == 4 and trials[3].state.name == "WAITING" and trial_dir_number(trials[3]) == 1
    dead = study.ask()  # trial 3 (resuming trial 1's directory) dies; the heartbeat's callback queues it
    study.tell(dead, state=optuna.trial.TrialState.FAIL)
    Retry()(study, study.get_trials(deepcopy=False)[3])
    assert trial_dir_number(study.get_trials(deepcopy=False)[4]) == 1
    study.add_trial(
        optuna.trial.create_trial(
            params=params,
            distributions=dists,  # trial 5, of its own, dies:
            state=optuna.trial.TrialState.FAIL,
        )
    )  # queued, its own directory
    Retry()(study, study.get_trials(deepcopy=False)[5])
    assert trial_dir_number(study.get_trials(deepcopy=False)[6]) == 5


def test_a_trial_below_the_earlier_trials_median_is_pruned(tmp_path, capsys):
    """MedianPruner stops a trial whose reported ratio is below the earlier trials' at the same episode:
    here an earlier trial that reported a ratio no training of 2 episodes reaches."""
    from bresa_agent.experiments.tune import SPACES

    space = SPACES["nav"]
    dists = {k: optuna.distributions.FloatDistribution(lo, hi, step=st) for k, (lo, hi, st) in space.items()}
    study = optuna.create_study(
        study_name="bresa_nav_bresa", storage=f"sqlite:///{tmp_path / 'tune.db'}", direction="maximize"
    )
    study.add_trial(
        optuna.trial.create_trial(
            params={k: lo for k, (lo, hi, st) in space.items()},
            distributions=dists,
            value=1e9,
            intermediate_values={1: 1e9, 2: 1e9},
        )
    )
    args = [
        "tune",
        "--task",
        "nav",
        "--trials",
        "2",
        "--out",
        str(tmp_path),
        "--seeds",
        "0",
        "--episodes",
        "2",
        "--workers",
        "1",
        "--startup-trials",
        "1",
        "--report-every",
        "1",
        *[a for s in BASE for a in ("--set", s)],
    ]
    assert bresa(args) == 0
    out = capsys.readouterr().out
    assert "trial 1: " in out and "-> pruned after 1 episodes at ratio" in out
    trials = optuna.load_study(study_name="bresa_nav_bresa", storage=f"sqlite:///{tmp_path / 'tune.db'}").trials
    assert [t.state.name for t in trials] == ["COMPLETE", "PRUNED"] and list(trials[1].intermediate_values) == [1]
    summary = yaml.safe_load((tmp_path / "trials/trial_1/summary.json").read_text())
    assert summary["pruned_at"] == 1 and [r["episodes"] for r in summary["runs"]] == [1]
    assert "1 trials finished, 1 pruned" in out


def test_a_killed_tune_resumes_its_trial_in_its_directory_once_the_heartbeat_is_stale(tmp_path, capsys):
    """SIGKILL mid-trial leaves the trial running in tune.db with a heartbeat that stops; the rerun waits
    for it to go stale, Optuna's RetryHeartbeatStaleTrialCallback queues it again, and it trains on in trial_0."""
    args = _tune_args(tmp_path, 30)  # many more episodes than before the kill: it cannot finish before it
    proc = subprocess.Popen(
        [sys.executable, "-m", "bresa_agent.cli", *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        wait_until(lambda: (tmp_path / "trials/trial_0/seed_0/checkpoint.pt").is_file(), 240, "a first checkpoint")
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the tune process and its pool's workers
        proc.wait()
    killed = optuna.load_study(study_name="bresa_nav_bresa", storage=f"sqlite:///{tmp_path / 'tune.db'}").trials
    assert [t.state.name for t in killed] == ["RUNNING"], "the kill came after the trial had finished"
    seed_dir = tmp_path / "trials/trial_0/seed_0"
    stopped = _stopped(seed_dir)
    assert bresa(args) == 0
    captured = capsys.readouterr()
    assert "waiting up to 20 s for the heartbeats of the trials left running to go stale" in captured.err
    trials = optuna.load_study(study_name="bresa_nav_bresa", storage=f"sqlite:///{tmp_path / 'tune.db'}").trials
    assert [t.state.name for t in trials] == ["FAIL", "COMPLETE"]
    assert [p.name for p in (tmp_path / "trials").iterdir()] == ["trial_0"]  # trial 1 trained on in trial_0
    assert len(_rows(seed_dir / "episodes.csv")) == 30
    _trained_on(stopped, seed_dir)


@pytest.mark.parametrize("whole_group", [True, False], ids=["ctrl-c", "sigint-to-tune"])
def test_a_ctrl_c_stops_tune_with_130_and_the_rerun_trains_the_trial_on_in_its_directory(tmp_path, capsys, whole_group):
    """A terminal's Ctrl-C (SIGINT to the whole process group), or a SIGINT to the command alone (which
    passes it on to its workers), while a trial trains: exit 130 and no traceback, no worker left running,
    the trial failed and marked interrupted in tune.db, its seed's checkpoint kept; the same command queues
    it again (``resume_interrupted``), and it trains on in trial_0 from that checkpoint."""
    args = _tune_args(tmp_path, 30)
    seed_dir = tmp_path / "trials/trial_0/seed_0"
    code, err = interrupt_when(
        [sys.executable, "-m", "bresa_agent.cli", *args],
        lambda: (seed_dir / "checkpoint.pt").is_file(),  # a trial is training: its first episode is done
        whole_group=whole_group,
        log=tmp_path / "stderr.txt",
        stop_timeout=60.0,  # (far less than the trial's 30 episodes: the workers stop at their checkpoint)
    )
    assert code == 130, err
    assert "Traceback" not in err and "bresa tune: interrupted; the same command resumes it" in err, err
    study = optuna.load_study(study_name="bresa_nav_bresa", storage=f"sqlite:///{tmp_path / 'tune.db'}")
    (left,) = study.trials
    assert left.state.name == "FAIL" and left.user_attrs.get("interrupted") is True, left
    stopped = _stopped(seed_dir)
    assert len(stopped[0]) < 30, "the Ctrl-C came after the trial had finished"
    assert bresa(args) == 0
    assert "trials finished" in capsys.readouterr().out
    trials = optuna.load_study(study_name="bresa_nav_bresa", storage=f"sqlite:///{tmp_path / 'tune.db'}").trials
    assert [t.state.name for t in trials] == ["FAIL", "COMPLETE"]
    assert trials[1].user_attrs.get("resumes") == 0 and trials[1].params == left.params
    assert [p.name for p in (tmp_path / "trials").iterdir()] == ["trial_0"]  # trial 1 trained on in trial_0
    assert len(_rows(seed_dir / "episodes.csv")) == 30 and (tmp_path / "best.yaml").is_file()
    _trained_on(stopped, seed_dir)


def test_a_sigint_to_the_workers_alone_stops_tune_with_130(tmp_path):
    """SIGINT to the pool's workers only (``kill -INT`` of a worker, a supervisor's stop): the trial's seed
    stops at its checkpoint, and tune stops with 130 and says how to resume, instead of Optuna taking the
    worker's ``Interrupted`` for a failed trial and going on (here: "no trial finished", exit 1)."""
    seed_dir = tmp_path / "trials/trial_0/seed_0"
    log = tmp_path / "stderr.txt"
    with open(log, "w") as stderr:
        cmd = [sys.executable, "-m", "bresa_agent.cli", *_tune_args(tmp_path, 30)]
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=stderr, start_new_session=True)
        try:
            wait_until(lambda: (seed_dir / "checkpoint.pt").is_file(), 240, "a first checkpoint")
            with open(f"/proc/{proc.pid}/task/{proc.pid}/children") as f:
                children = [int(pid) for pid in f.read().split()]  # the pool's worker (and resource tracker)
            assert children, "tune runs its trial's seeds in worker processes"
            for pid in children:
                os.kill(pid, signal.SIGINT)
            proc.wait(timeout=60)
        finally:
            os.killpg(proc.pid, signal.SIGKILL)
    err = log.read_text()
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "bresa tune: interrupted; the same command resumes it" in err, err
    assert len(_rows(seed_dir / "episodes.csv")) < 30, "the SIGINT came after the trial had finished"


def test_a_resumed_trial_trains_on_with_the_sac_update_it_was_saved_with(tmp_path):
    from bresa_agent.experiments.tune import trial_run

    run = trial_config("nav", "bresa", [*BASE, "agent.sac_update=explicit"], 2, {"agent.gamma_safe": 0.7})
    assert trial_run(tmp_path / "trial_0", run, BASE) == run  # a new trial: as the tuning sets it
    (tmp_path / "trial_0").mkdir()
    saved = run.to_dict()
    del saved["agent"]["sac_update"]  # a trial begun before the key: autograd
    (tmp_path / "trial_0" / "config.yaml").write_text(yaml.safe_dump(saved, sort_keys=False))
    assert run.agent.sac_update == "explicit"
    assert trial_run(tmp_path / "trial_0", run, BASE).agent.sac_update == "autograd"
    told = [*BASE, "agent.sac_update=explicit"]
    assert trial_run(tmp_path / "trial_0", run, told).agent.sac_update == "explicit"


def test_tune_bad_input_exits_2_and_writes_nothing(tmp_path, capsys):
    (tmp_path / "db").mkdir()
    (tmp_path / "db/tune.db").write_text("not a database")
    (tmp_path / "file").write_text("")
    for out, extra, message in [
        ("db", [], "tune.db is not a tuning database"),
        ("file/sub", [], "file is a file, not a directory"),
        ("new", ["--set", "episodes=5"], "--set episodes: a trial trains --episodes"),
    ]:
        assert bresa(["tune", "--task", "nav", "--trials", "1", "--out", str(tmp_path / out), *extra]) == 2
        assert message in capsys.readouterr().err
    assert not (tmp_path / "new").exists() and (tmp_path / "db/tune.db").read_text() == "not a database"
