"""``bresa evaluate --video``: the first test episode as an MP4 or GIF, a frame per decision, read back."""

import csv

import imageio.v3 as iio  # the video extra (requirements-extras.txt), which `make test` installs
import numpy as np
import pytest

from bresa_agent.cli import main as bresa
from bresa_agent.training.run_records import read_trajectory
from bresa_agent.training.video import episode_frames, episode_video, read_episode, write_video
from bresa_sim.maze import MazeLayout

from agent_test_helpers import SMALL, nav_args

MAZE_SMALL = [
    "offline.n_tuples=150",
    "agent.pretrain_steps=20",
    "agent.batch_size=32",
    "agent.hidden=[32, 32]",
    "agent.learning_starts=8",
    "agent.buffer_size=5000",
    "env.horizon=3",
]
"""test_maze_agent's sizes, three decisions an episode."""


def _decisions(actions_csv):
    with open(actions_csv, newline="") as f:
        return len(list(csv.DictReader(f)))


@pytest.fixture(scope="module")
def nav_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("video") / "bresa"
    args = nav_args(run, ("0",), 1, overrides=[*SMALL, "env.horizon=12"])
    assert bresa(args) == 0
    return run


@pytest.mark.parametrize("name", ["episode.mp4", "episode.gif"])
def test_evaluate_writes_the_first_episode_a_frame_per_decision(nav_run, name, capsys):
    video = nav_run / name
    assert bresa(["evaluate", "--run", str(nav_run), "--episodes", "1", "--video", str(video)]) == 0
    decisions = _decisions(nav_run / "evaluate" / "episode_1_actions.csv")
    assert f"-> {video} (episode 1, {decisions} decisions)" in capsys.readouterr().out
    frames = iio.imread(video, index=None)
    assert frames.shape == (decisions, 480, 480, 3) and frames.dtype == np.uint8
    assert not np.array_equal(frames[0], frames[-1])  # the path grew


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--video", "ep.avi"], "--video ep.avi: the file must end in .mp4 or .gif"),
        (["--video", "ep.mp4", "--record", "0"], "--video shows the first recorded episode: it needs --record >= 1"),
    ],
)
def test_a_video_that_cannot_be_written_exits_2_before_the_test(nav_run, extra, message, capsys, tmp_path):
    out = tmp_path / "t.json"
    assert bresa(["evaluate", "--run", str(nav_run), "--episodes", "1", "--out", str(out), *extra]) == 2
    assert message in capsys.readouterr().err and not out.exists()


def test_maze_frames_colour_the_risk_and_mark_reflexes(tmp_path):
    layout = MazeLayout.load("maze_layout.yaml")
    x0, y0 = layout.start
    # three decisions: a safe stretch, one the reflex stopped (risky), then a recovery stretch
    minor = np.array([[x0 + 0.01 * i, y0, 0.1, 0.0, 1 + i // 4] for i in range(12)])  # along the first stretch
    minor[4:8, 2] = 0.9
    minor[8:, 3] = 1.0
    decisions = np.array([[1, 0], [2, 1], [3, 0]], dtype=np.float64)
    frames = list(episode_frames("maze", layout, minor, decisions, width=240, height=200))
    assert len(frames) == 3 and all(f.shape == (200, 240, 3) and f.dtype == np.uint8 for f in frames)
    red = lambda f: np.count_nonzero((f[..., 0] > 150) & (f[..., 1] < 90) & (f[..., 2] < 90))  # noqa: E731
    assert red(frames[1]) > red(frames[0])  # the risky stretch is drawn red
    assert write_video(tmp_path / "maze.gif", frames) == 3
    assert iio.imread(tmp_path / "maze.gif", index=None).shape == (3, 200, 240, 3)
    with pytest.raises(ValueError, match="no decision to show"):
        write_video(tmp_path / "none.mp4", [])


def _maze_minor(layout, n=12):
    x0, y0 = layout.start
    return np.array([[x0 + 0.01 * i, y0, 0.1, 0.0, 1 + i // 4] for i in range(n)])


def test_maze_frames_draw_the_contact_force_as_an_arrow_at_the_tip():
    layout = MazeLayout.load("maze_layout.yaml")
    minor, decisions, limit = _maze_minor(layout), np.array([[1, 0], [2, 0], [3, 0]], dtype=np.float64), 30.0

    def last_frame(force):
        forces = np.zeros((len(minor), 3))
        if force is not None:
            forces[-1] = force
        frames = episode_frames(
            "maze", layout, minor, decisions, 240, 200, forces if force is not None else None, limit
        )
        return list(frames)[-1].astype(int)

    bare = last_frame(None)
    drawn = {name: last_frame(f) for name, f in [("+x", (20, 0, 0)), ("-x", (-20, 0, 0)), ("+y", (0, 20, 0))]}
    drawn["above"] = last_frame((45, 0, 0))

    def changed(frame):  # (rows, cols) of the pixels the force drew, below the text box (its |F| line)
        rows, cols = np.nonzero(np.abs(frame - bare).sum(axis=2) > 60)
        return rows[rows > 45], cols[rows > 45]

    assert all(len(changed(f)[0]) > 20 for f in drawn.values())  # an arrow and its limit circle
    assert changed(drawn["+x"])[1].mean() > changed(drawn["-x"])[1].mean() + 2  # it points along fx
    assert changed(drawn["+y"])[0].mean() < changed(drawn["+x"])[0].mean() - 2  # +y is up the frame
    red = lambda f: np.count_nonzero((f[..., 0] > 180) & (f[..., 1] < 80) & (f[..., 2] < 80))  # noqa: E731
    assert red(drawn["above"]) > red(drawn["+x"]) + 5  # above the limit the arrow turns red
    # every reflex at the first tick: no minor action ran, the tip is drawn at the start and no force yet
    (alone,) = episode_frames("maze", layout, np.zeros((0, 5)), np.array([[1.0, 1.0]]), 240, 200, np.zeros((0, 3)), 30)
    assert alone.shape == (200, 240, 3)
    with pytest.raises(ValueError, match="force_limit > 0"):
        next(episode_frames("maze", layout, minor, decisions, 240, 200, np.zeros((len(minor), 3)), None))


def test_a_maze_test_records_the_force_and_its_video_draws_it(tmp_path, capsys):
    run = tmp_path / "maze"
    # (the baseline: its actions run, where an untrained critic's reflex may stop every one at its first tick)
    args = ["train", "--task", "maze", "--method", "baseline", "--seeds", "0", "--episodes", "1"]
    args += ["--out", str(run), "--workers", "1", "--no-plots"]
    for s in MAZE_SMALL:
        args += ["--set", s]
    assert bresa(args) == 0
    video = tmp_path / "maze.gif"
    assert bresa(["evaluate", "--run", str(run), "--episodes", "1", "--video", str(video)]) == 0
    recorded = run / "evaluate" / "episode_1.csv"
    with open(recorded, newline="") as f:
        header, *rows = list(csv.reader(f))
    assert header == ["x", "y", "risk", "recovery", "decision", "fx", "fy", "fz"] and rows
    assert read_trajectory(recorded).shape == (len(rows), 5)  # the plots' reader takes the first five columns
    minor, decisions, forces = read_episode(recorded)
    assert forces.shape == (len(rows), 3) and np.isfinite(forces).all()
    assert (np.abs(forces) > 0).any()  # the F/T sensor reads the peg's contact (and its weight's share)
    frames = iio.imread(video, index=None)
    assert frames.shape[0] == len(decisions) == _decisions(run / "evaluate" / "episode_1_actions.csv")
    assert f"-> {video} (episode 1, {len(decisions)} decisions)" in capsys.readouterr().out
    assert episode_video(recorded, "maze", MazeLayout.load("maze_layout.yaml"), tmp_path / "bare.gif") == len(decisions)
    bare = iio.imread(tmp_path / "bare.gif", index=None)  # the same episode without force_limit: no arrow
    assert not np.array_equal(frames, bare)
