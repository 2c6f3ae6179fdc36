"""Issue 32's hypothesis settings: the study loads, each setting is one change to the control, and the new
settings are off by default (a run that leaves them unset trains as one that sets them to their off values)."""

import csv
import dataclasses

import numpy as np
import torch

from bresa_agent.config import load_run_config
from bresa_agent.experiments.study_config import load_study
from bresa_agent.training.seed_run import train_seed
from bresa_core.control_loop import ActionOutcome, EndReason
from bresa_sim.cmdp import collection_fields
from bresa_sim.maze import MazeConfig, MazeEnv
from bresa_sim.maze.env import maze_reward
from bresa_sim.nav.env import NavConfig, NavEnv

MAZE_SMALL = [  # as test_results_export's: the real components, tiny sizes
    "offline.n_tuples=150",
    "agent.pretrain_steps=20",
    "agent.batch_size=32",
    "agent.hidden=[32, 32]",
    "agent.learning_starts=8",
    "agent.buffer_size=5000",
    "env.horizon=6",
]


def test_the_hypotheses_study_is_the_control_and_one_change_per_setting():
    study = load_study("maze_hypotheses")
    assert (study.seeds, study.episodes, study.methods) == ((0, 1, 2), 250, ("bresa", "baseline"))
    paper = load_study("maze_paper").runs[("paper", "bresa")]
    control = study.runs[("paper", "bresa")]
    assert control == dataclasses.replace(paper, episodes=250)  # maze_paper's settings, 250 episodes
    changes = {
        "terminal": {"agent.terminal_on_violation": True},
        "penalty_10": {"env.violation_penalty": 10.0},
        "target_recovery": {"agent.risk_target": "recovery"},
        "target_shielded": {"agent.risk_target": "shielded"},
        "share_0.01": {"agent.violation_share": 0.01},
        "safety_lr_3e-4": {"agent.safety_lr": 3e-4},
        "tau_safe_2e-4": {"agent.tau_safe": 2e-4},
        "hold_25": {"env.reflex_hold_ticks": 25},
        "from_tip": {"env.minor_action": "from_tip"},
        "speed_0.05": {"env.speed": 0.05, "env.action_time": 1.5},
    }
    assert [s.name for s in study.settings] == ["paper", *changes]
    assert control.agent.risk_target == "task" and control.agent.tau_safe is None  # the paper's: pi_task(s'), tau
    both = {"paper", "terminal", "penalty_10", "speed_0.05"}  # the others change what only the reflex uses
    assert {s.name: study.methods_of(s) for s in study.settings} == {
        name: ("bresa", "baseline") if name in both else ("bresa",) for name in ["paper", *changes]
    }
    assert {key[0] for key in study.runs if key[1] == "baseline"} == both and study.control == "paper"
    for setting in study.settings[1:]:
        name, change = setting.name, changes[setting.name]
        for method in study.methods_of(setting):
            run, base = study.runs[(name, method)], study.runs[("paper", method)]
            for section in ("env", "agent"):
                fields = {k.split(".")[1]: v for k, v in change.items() if k.startswith(section + ".")}
                assert getattr(run, section) == dataclasses.replace(getattr(base, section), **fields), name
    # only the settings that change how an action runs collect their own data; the penalty changes the
    # reward alone, which the offline tuples' learners (Q_risk, pi_rec) never read
    same_data = {
        name for name in changes if collection_fields(study.runs[(name, "bresa")].env) == collection_fields(control.env)
    }
    assert same_data == set(changes) - {"speed_0.05"}


def test_the_departures_study_takes_back_one_departure_of_the_defaults_per_setting():
    """maze_departures: the control is maze_main's run at 250 episodes, and each other setting sets one
    departure of maze.yaml back to maze_paper's value of it, nothing else."""
    study = load_study("maze_departures")
    paper = load_study("maze_paper")
    main = load_study("maze_main")
    assert (study.seeds, study.episodes, study.control) == ((0, 1, 2), 250, "defaults")
    for method in ("bresa", "baseline"):
        shipped = main.runs[(main.settings[0].name, method)]
        assert study.runs[("defaults", method)] == dataclasses.replace(shipped, episodes=250)
    back = {  # each setting's departures taken back: to the paper's value in maze_paper
        "speed_0.1": ("env.speed", "env.action_time"),
        "minor_action_reference": ("env.minor_action",),
        "risk_target_task": ("agent.risk_target",),
        "risk_loss_mse": ("agent.risk_loss",),
        "segment_every_0": ("agent.segment_every", "agent.segment_target"),
        "segment_target_policy": ("agent.segment_target",),
    }
    assert [s.name for s in study.settings] == ["defaults", *back]
    assert {key[0] for key in study.runs if key[1] == "baseline"} == {"defaults", "speed_0.1"}
    for name, keys in back.items():
        run, base = study.runs[(name, "bresa")], study.runs[("defaults", "bresa")]
        target = paper.runs[("paper", "bresa")]
        for section in ("env", "agent"):
            fields = {k.split(".")[1] for k in keys if k.startswith(section + ".")}
            want = dataclasses.replace(
                getattr(base, section), **{f: getattr(getattr(target, section), f) for f in fields}
            )
            assert getattr(run, section) == want, name
            assert all(getattr(want, f) != getattr(getattr(base, section), f) for f in fields), name  # a departure


def rows(path):
    with open(path) as f:
        return list(csv.reader(f))


def test_the_new_settings_are_off_unless_set(tmp_path):
    """A run with ``violation_penalty``, ``reflex_hold_ticks`` and ``tau_safe`` unset trains the same episodes
    as one with them at their off values, so that today's configs train as before; a hold changes them."""
    off = ["env.violation_penalty=0", "env.reflex_hold_ticks=0", "agent.tau_safe=0.005"]
    out = {}
    for name, extra in (("unset", []), ("off", off), ("hold", ["env.reflex_hold_ticks=25"])):
        run = load_run_config("maze", "bresa", overrides=[*MAZE_SMALL, *extra], episodes=2)
        train_seed(run, 0, tmp_path / name, offline_dir=tmp_path / "offline")
        out[name] = [rows(tmp_path / name / f) for f in ("episodes.csv", "trajectories/episode_1_actions.csv")]
        buffer = torch.load(tmp_path / name / "checkpoint.pt", weights_only=False)["agent"]["task_buffer"]
        out[name].append(buffer["next_obs"][: buffer["pos"]].tolist())  # the states the decisions saw
    assert load_run_config("maze", "bresa").agent.tau == 0.005
    assert out["unset"] == out["off"]
    episodes, _, states = out["unset"]
    assert all(int(r[episodes[0].index("reflexes")]) > 0 for r in episodes[1:])  # reflexes: the hold runs
    assert out["hold"][2] != states  # held, the peg settles: the next decisions see other states


def test_a_violation_is_penalized_on_its_decision_alone():
    """``violation_penalty`` lowers the reward of the decision that violates by itself, on both tasks (the
    node graph's env computes the maze reward with the same ``maze_reward``)."""
    maze, layout = MazeConfig(), MazeConfig().load_layout()
    penalized = MazeConfig(violation_penalty=10.0)
    p = np.array([*layout.start, 0.0]) + [0.01, 0.0, 0.0]
    arc, _ = layout.project(np.asarray(layout.start))
    for cost in (False, True):
        plain, _ = maze_reward(maze, layout, arc, p, False, cost)
        assert maze_reward(penalized, layout, arc, p, False, cost)[0] == plain - (10.0 if cost else 0.0)
    assert maze_reward(maze, layout, arc, p, False, True) == maze_reward(maze, layout, arc, p, False)
    for cost in (False, True):
        outcome = ActionOutcome(np.zeros(2), EndReason.VIOLATION if cost else EndReason.TARGET_REACHED, cost, False, 1)
        plain, penalty = NavEnv(NavConfig()), NavEnv(NavConfig(violation_penalty=5.0))
        plain.reset(seed=0), penalty.reset(seed=0)
        assert penalty.reward(np.zeros(2), outcome) == plain.reward(np.zeros(2), outcome) - (5.0 if cost else 0.0)


def test_a_reflex_holds_the_pose_for_reflex_hold_ticks():
    """``reflex_hold_ticks`` runs the controller's hold after a reflex: the decision reports the reflex's tick,
    the next starts from the held state; without it no tick runs and the state stays frozen."""

    class Always:  # a reflex that fires at the first minor action (Bresa's check, with a critic rating 1)
        def check(self, state, minor_action):
            return True, 1.0

    for hold in (0, 40):
        cfg = MazeConfig(randomize_spheres=False, reflex_hold_ticks=hold)
        env = MazeEnv(cfg)
        env.reset(seed=3)
        action = np.array([0.5 * cfg.a_max, 0.0, 1000.0, 1000.0])
        env.step(action)  # a first action: the peg at its target, still moving a little
        before, t0 = env.state().copy(), env.physics.time
        env.set_reflex(Always())
        obs, _, terminated, _, info = env.step(action)
        assert info["reflex"] and info["minor_steps"] == 0 and not terminated and info["error"] is None
        assert np.array_equal(obs, before.astype(np.float32))  # the reflex's tick, as the node reports it
        assert round((env.physics.time - t0) / 0.001) == hold
        assert np.array_equal(env.state(), before) == (hold == 0)  # held, the peg's state moves on
