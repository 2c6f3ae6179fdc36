"""``bresa evaluate --video``: the first test episode as an MP4 or GIF, a frame per decision, read back."""

import csv

import numpy as np
import pytest

from bresa_agent.cli import main as bresa
from bresa_agent.video import episode_frames, write_video
from bresa_sim.maze import MazeLayout

from agent_test_helpers import SMALL

iio = pytest.importorskip("imageio.v3", reason="the video extra (requirements-extras.txt)")


def _decisions(actions_csv):
    with open(actions_csv, newline="") as f:
        return len(list(csv.DictReader(f)))


@pytest.fixture(scope="module")
def nav_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("video") / "bresa"
    args = [
        "train",
        "--task",
        "nav",
        "--method",
        "bresa",
        "--seeds",
        "0",
        "--episodes",
        "1",
        "--out",
        str(run),
        "--no-plots",
    ]
    for s in [*SMALL, "env.horizon=12"]:
        args += ["--set", s]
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
