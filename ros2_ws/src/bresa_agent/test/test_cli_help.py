"""``bresa`` explains itself: a line per command, ``--version``, the choices of --task / --method, and
shell completion through argcomplete."""

import os
import subprocess
import sys
from importlib.metadata import version

import pytest

from bresa_agent.cli import PACKAGES, SUMMARIES, executables
from bresa_agent.cli import main as bresa


def test_help_gives_every_command_one_line(capsys):
    assert bresa(["--help"]) == 0
    out = capsys.readouterr().out
    installed = {(package, name) for package in PACKAGES.values() for name in executables(package)}
    assert {("bresa_agent", "train"), ("bresa_sim", "maze"), ("bresa_controller", "controller")} <= installed
    assert set(SUMMARIES) == installed  # a new executable needs its line, a removed one loses it
    lines = out.splitlines()
    for package, name in installed:
        shown = name if package == "bresa_agent" else f"{package.removeprefix('bresa_')} {name}"
        rows = [line for line in lines if line.split(None, len(shown.split()))[: len(shown.split())] == shown.split()]
        assert len(rows) == 1, (shown, rows)
        assert rows[0].rstrip().endswith(SUMMARIES[package, name]) and len(rows[0]) <= 110
    assert "ros2 run bresa_agent <command>" in out and "bresa --version" in out


def test_version_is_the_packages(capsys):
    assert bresa(["--version"]) == 0
    assert capsys.readouterr().out == f"bresa {version('bresa_agent')}\n"
    proc = subprocess.run(
        [sys.executable, "-m", "bresa_agent.cli", "--version"], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0 and proc.stdout.strip() == f"bresa {version('bresa_agent')}"


@pytest.mark.parametrize(
    "args, wrong",
    [
        (["train", "--task", "swim", "--method", "bresa", "--out", "x"], "--task: invalid choice: 'swim'"),
        (["train", "--task", "nav", "--method", "ppo", "--out", "x"], "--method: invalid choice: 'ppo'"),
        (["tune", "--task", "cave", "--trials", "1", "--out", "x"], "--task: invalid choice: 'cave'"),
        (
            ["tune", "--task", "nav", "--method", "sac", "--trials", "1", "--out", "x"],
            "--method: invalid choice: 'sac'",
        ),
        (["evaluate", "--run", "x", "--task", "swim"], "--task: invalid choice: 'swim'"),
        (["study", "smoke", "--out", "x", "--methods", "bresa", "ppo"], "--methods: invalid choice: 'ppo'"),
        (["bench", "train", "--task", "swim"], "--task: invalid choice: 'swim'"),
        (["bench", "control", "--task", "nav"], "--task: invalid choice: 'nav'"),
    ],
)
def test_task_and_method_take_only_their_choices(args, wrong, capsys):
    with pytest.raises(SystemExit) as exit_:
        bresa(args)
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert wrong in err and "choose from" in err


def _complete(line: str) -> list[str]:
    """What the shell's Tab offers for ``line`` (argcomplete's protocol: COMP_LINE in, words on fd 8)."""
    env = {
        **os.environ,
        "_ARGCOMPLETE": "1",
        "_ARGCOMPLETE_IFS": "\n",
        "COMP_LINE": line,
        "COMP_POINT": str(len(line)),
        "COMP_TYPE": "9",
    }
    proc = subprocess.run(
        ["bash", "-c", f"{sys.executable} -m bresa_agent.cli 8>&1 9>/dev/null"],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    return sorted(word.strip() for word in proc.stdout.split("\n") if word.strip())


def test_shell_completion_offers_commands_then_the_commands_own_choices():
    assert _complete("bresa tr") == ["train", "trigger"]
    assert _complete("bresa sim ") == sorted(["-h", "--help", *executables("bresa_sim")])
    assert _complete("bresa train --task ") == ["maze", "nav"]
    assert _complete("bresa train --method b") == ["baseline", "bresa"]
    assert _complete("bresa --vers") == ["--version"]
