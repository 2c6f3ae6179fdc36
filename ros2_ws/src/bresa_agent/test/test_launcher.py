"""`bresa launch maze` (``launcher.py``): bad arguments, the resume hint, the console scripts it runs, and its
supervisor, which waits for the agent and stops the graph in stages, or at once when a node dies or on
Ctrl-C (real processes: small Python programs standing in for the nodes)."""

import io
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from bresa_agent.graph import launcher
from bresa_agent.graph.node_specs import NodeSpec

from agent_test_helpers import wait_until as _wait

# --- bresa launch ------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "argv, message",
    [
        ([], "no graph named"),
        (["nav"], "unknown graph 'nav'"),
        (["maze", "mode:=fast"], "unknown mode 'fast'"),
        (["maze", "bogus:=1"], "unknown graph argument 'bogus'"),
        (["maze", "sim.layout:=no_such_maze.yaml"], "sim.layout 'no_such_maze.yaml'"),
        (["maze", "--frobnicate"], "unknown option '--frobnicate'"),
        (["maze", "--record"], "--record needs a file name"),
        (["maze", "--record", "out.bag"], "must end in .mcap"),
    ],
)
def test_launcher_rejects_bad_arguments_with_exit_2_and_starts_nothing(argv, message, monkeypatch, capsys):
    def no_process(*args, **kwargs):
        raise AssertionError(f"started a process: {args}")

    monkeypatch.setattr(subprocess, "Popen", no_process)
    assert launcher.main(argv) == 2
    assert message in capsys.readouterr().err


def test_launcher_refuses_to_overwrite_a_recording(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(subprocess, "Popen", lambda *a, **k: pytest.fail("started a process"))
    (tmp_path / "old.mcap").write_bytes(b"")
    assert launcher.main(["maze", "--record", str(tmp_path / "old.mcap")]) == 2
    assert "exists" in capsys.readouterr().err


@pytest.mark.parametrize(
    "code, resume, checkpoint, hint",
    [
        (1, False, True, True),
        (130, False, True, True),
        (130, False, False, False),
        (0, False, True, False),
        (1, True, True, False),
    ],
)
def test_a_graph_stopped_at_a_checkpoint_says_how_to_resume(
    code, resume, checkpoint, hint, tmp_path, monkeypatch, capsys
):
    monkeypatch.setattr(launcher.Supervisor, "run", lambda self, *a, **k: code)  # the agent's exit code
    if checkpoint:  # (stopped before its first checkpoint, a rerun starts over: no hint)
        (tmp_path / "seed_0").mkdir()
        (tmp_path / "seed_0" / "checkpoint.pt").write_bytes(b"")
    assert launcher.main(["maze", f"out:={tmp_path}", f"resume:={'true' if resume else 'false'}"]) == code
    assert ("the same command with resume:=true" in capsys.readouterr().err) == hint


def test_bresa_launch_dispatches_to_the_launcher():
    proc = subprocess.run(
        [sys.executable, "-m", "bresa_agent.cli", "launch", "maze", "episodes:=-1"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2 and "episodes must be an integer >= 1, got -1" in proc.stderr
    assert proc.stdout == ""


def test_command_runs_the_console_script_with_ros_args():
    spec = NodeSpec("bresa_agent", "train", "bresa_agent", {"use_sim_time": True}, ["--episodes", "2"])
    argv = launcher.command(spec)
    assert argv[:2] == [sys.executable, "-c"] and "from bresa_agent.training.train import main" in argv[2]
    assert argv[3:] == ["--episodes", "2", "--ros-args", "-r", "__node:=bresa_agent", "-p", "use_sim_time:=true"]
    with pytest.raises(LookupError, match="has no executable 'nope'"):
        launcher.command(NodeSpec("bresa_agent", "nope", "x", {}, []))
    with pytest.raises(LookupError, match="not installed"):
        launcher.command(NodeSpec("no_such_package", "x", "x", {}, []))
    assert launcher.child_environment({})["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert (
        launcher.child_environment({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"})["ROS_AUTOMATIC_DISCOVERY_RANGE"]
        == "SUBNET"
    )


def _python(code):
    return [sys.executable, "-c", textwrap.dedent(code)]


NODE_UNTIL_SIGINT = """
    import pathlib, signal, sys, time
    def bye(*_):
        print("{name} bye", flush=True); sys.exit(0)
    signal.signal(signal.SIGINT, bye)
    print("{name} up", flush=True)
    pathlib.Path(r"{up}").touch()  # its SIGINT handler is in place
    while True:
        time.sleep(0.01)
"""
NODE_IGNORING_SIGINT = """
    import pathlib, signal, time
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    print("stubborn up", flush=True)
    pathlib.Path(r"{up}").touch()
    while True:
        time.sleep(0.01)
"""
WAIT_FOR = """
    import pathlib, time
    while not all(pathlib.Path(p).exists() for p in {paths!r}):
        time.sleep(0.01)
"""


def test_supervisor_waits_for_the_agent_then_stops_the_rest_in_stages(tmp_path):
    up = {name: str(tmp_path / name) for name in ("sim", "controller", "rec")}
    out = io.StringIO()
    supervisor = launcher.Supervisor(out=out, sigint_timeout=0.5, sigterm_timeout=5.0)
    agent = _python(
        WAIT_FOR.format(paths=list(up.values()))
        + """
    print("agent done\\npartial", end="", flush=True)
    raise SystemExit(3)
    """
    )
    start = time.monotonic()
    code = supervisor.run(
        [
            ("bresa_sim", _python(NODE_UNTIL_SIGINT.format(name="sim", up=up["sim"]))),
            ("bresa_controller", _python(NODE_IGNORING_SIGINT.format(up=up["controller"]))),
            ("bresa_agent", agent),
            ("bresa_recorder", _python(NODE_UNTIL_SIGINT.format(name="rec", up=up["rec"]))),
        ],
        main="bresa_agent",
        required=["bresa_sim", "bresa_controller"],
        after=["bresa_recorder"],
    )
    assert code == 3
    assert time.monotonic() - start < 15.0
    lines = out.getvalue().splitlines()
    for line in (
        "[bresa_sim] sim up",
        "[bresa_sim] sim bye",
        "[bresa_controller] stubborn up",
        "[bresa_agent] agent done",
        "[bresa_agent] partial",
        "[bresa_recorder] rec bye",
    ):
        assert line in lines, out.getvalue()
    # the recorder is stopped last, after the simulator said goodbye
    assert lines.index("[bresa_recorder] rec bye") > lines.index("[bresa_sim] sim bye")
    assert supervisor.children["bresa_controller"].escalated == ["SIGTERM"]
    assert supervisor.children["bresa_controller"].process.returncode == -signal.SIGTERM
    assert supervisor.children["bresa_sim"].escalated == [] and all(
        c.process.poll() is not None for c in supervisor.children.values()
    )


def test_supervisor_stops_the_graph_when_the_simulator_dies(tmp_path):
    up = str(tmp_path / "agent")
    out = io.StringIO()
    supervisor = launcher.Supervisor(out=out, sigint_timeout=5.0)
    code = supervisor.run(
        [
            ("bresa_sim", _python(WAIT_FOR.format(paths=[up]) + "    raise SystemExit(5)\n")),
            ("bresa_agent", _python(NODE_UNTIL_SIGINT.format(name="agent", up=up))),
        ],
        main="bresa_agent",
        required=["bresa_sim"],
    )
    assert code == 1
    assert "[launch] bresa_sim exited with code 5 before bresa_agent; stopping the graph" in out.getvalue()
    assert "[bresa_agent] agent bye" in out.getvalue()


def test_ctrl_c_stops_the_whole_graph_and_exits_130(tmp_path):
    up = [str(tmp_path / "sim"), str(tmp_path / "agent")]
    script = textwrap.dedent(f"""
        import sys
        from bresa_agent.graph.launcher import Supervisor
        node = {textwrap.dedent(NODE_UNTIL_SIGINT)!r}
        children = [("bresa_sim", [sys.executable, "-c", node.format(name="sim", up={up[0]!r})]),
                    ("bresa_agent", [sys.executable, "-c", node.format(name="agent", up={up[1]!r})])]
        sys.exit(Supervisor(sigint_timeout=5.0).run(children, main="bresa_agent", required=["bresa_sim"]))
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        _wait(lambda: all(Path(p).exists() for p in up) or proc.poll() is not None, 20, "the children")
        assert proc.poll() is None
        proc.send_signal(signal.SIGINT)
        output, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, output
    assert "[launch] SIGINT: stopping the graph" in output
    assert "[bresa_agent] agent bye" in output and "[bresa_sim] sim bye" in output
    assert output.index("agent bye") < output.index("sim bye")  # the agent first
