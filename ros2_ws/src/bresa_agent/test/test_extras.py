"""A command whose extra (requirements-extras.txt) is not installed stops with one line naming the file,
exit 2, before its work: the extra's import blocked as if it were missing (``sys.modules[name] = None``)."""

import subprocess
import sys

import pytest
from test_requirements import EXTRAS, ROOT, pins

from bresa_agent.cli import main as bresa
from bresa_agent.config import ConfigError
from bresa_agent.extras import EXTRAS_FILE, require
from bresa_agent.training.jobs import RayBackend


def test_the_extras_file_is_the_one_named():
    assert (ROOT / EXTRAS_FILE) == EXTRAS and EXTRAS.is_file()
    assert {"ray", "optuna", "sqlalchemy", "stable-baselines3", "imageio", "imageio-ffmpeg"} <= set(pins(EXTRAS))


def test_require_returns_the_module_or_names_the_file(monkeypatch):
    assert require("json", "x").dumps(1) == "1"
    monkeypatch.setitem(sys.modules, "optuna", None)
    with pytest.raises(ConfigError, match=r"^bresa tune needs the optuna package, an extra: pip install -r "):
        require("optuna", "bresa tune")


@pytest.mark.parametrize(
    "blocked, args, says",
    [
        (["optuna"], ["tune", "--task", "nav", "--trials", "1"], "bresa tune needs the optuna package"),
        (["sqlalchemy"], ["tune", "--task", "nav", "--trials", "1"], "bresa tune needs the SQLAlchemy package"),
        (["stable_baselines3"], ["bench", "train", "--task", "nav"], "bresa bench train needs the stable-baselines3"),
        (["imageio", "imageio.v3"], ["evaluate", "--video", "ep.gif"], "--video needs the imageio package"),
        (["imageio_ffmpeg"], ["evaluate", "--video", "ep.mp4"], "--video ep.mp4 needs the imageio-ffmpeg package"),
    ],
    ids=["tune-optuna", "tune-sqlalchemy", "bench-train-sb3", "video-imageio", "video-mp4-ffmpeg"],
)
def test_a_missing_extra_is_one_line_and_exit_2_before_the_work(blocked, args, says, tmp_path, monkeypatch, capsys):
    for name in blocked:
        monkeypatch.setitem(sys.modules, name, None)
    if args[0] == "tune":
        args = [*args, "--out", str(tmp_path / "tuning")]
    if args[0] == "evaluate":  # (a run that does not exist: the extra is checked before the run is read)
        args = [*args[:2], str(tmp_path / args[2]), "--run", str(tmp_path / "no_run")]
    assert bresa(args) == 2
    err = capsys.readouterr().err
    assert says in err and f"pip install -r {EXTRAS_FILE}" in err and err.count("\n") == 1, err
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_study_ray_without_ray_names_the_extras_file(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(ConfigError, match=rf"^--ray needs the ray package, an extra: pip install -r {EXTRAS_FILE}$"):
        RayBackend("local", 1)


def test_at_the_command_line_a_missing_extra_is_no_traceback(tmp_path):
    code = "import sys; sys.modules['optuna'] = None; from bresa_agent.cli import main; sys.exit(main())"
    proc = subprocess.run(
        [sys.executable, "-c", code, "tune", "--task", "nav", "--trials", "1", "--out", str(tmp_path / "t")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 2, proc.stderr
    assert (
        proc.stderr
        == f"bresa tune: error: bresa tune needs the optuna package, an extra: pip install -r {EXTRAS_FILE}\n"
    )
    assert not (tmp_path / "t").exists()
