"""The maze graph as data (GraphConfig, NodeSpec), its launch file, `bresa launch` and the MCAP recorder.

The recorder test is real: `record` runs as a subprocess (found like every launched node, through its
console script), messages cross Fast DDS from this process, and the MCAP file is read back with the
standard mcap reader and mcap_ros2 decoder, which decode the CDR bytes with the recorded schema text.
"""
import importlib.util
import io
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from bresa_agent import graph, launcher
from bresa_agent.graph import GraphConfig, NodeSpec
from bresa_agent.recorder import McapRecording, graph_topics, message_definition, msg_dependencies

LAUNCH_FILE = Path(__file__).resolve().parents[1] / "launch" / "maze.launch.py"


def by_name(config):
    return {spec.name: spec for spec in graph.nodes(config)}


# --- GraphConfig and NodeSpec ----------------------------------------------------------------------------

def test_default_graph_is_three_nodes_in_lockstep_on_sim_time():
    specs = graph.nodes(GraphConfig())
    assert [(s.package, s.executable, s.name) for s in specs] == [
        ("bresa_sim", "maze", "bresa_sim"), ("bresa_controller", "controller", "bresa_controller"),
        ("bresa_agent", "train", "bresa_agent")]
    sim, controller, agent = specs
    assert sim.parameters == {"mode": "lockstep", "seed": 0, "use_sim_time": False}  # it publishes /clock
    assert controller.parameters["use_sim_time"] is True and agent.parameters["use_sim_time"] is True
    assert controller.parameters["reflex"] is True and controller.parameters["dry_run"] is False
    assert "eps_safe" not in controller.parameters  # None: the task YAML's
    assert agent.arguments == ["--transport", "ros", "--task", "maze", "--method", "bresa", "--seeds", "0",
                               "--episodes", "500", "--out", "runs/graph"]


def test_realtime_baseline_evaluation_and_overrides():
    nodes = by_name(GraphConfig(mode="realtime", method="baseline", eps_safe=0.3, seed=4, episodes=7,
                                critic_path="/tmp/q.pt", dry_run=True, topics={"joint_states": "/robot/joints"},
                                sim_params={"layout": "maze_b.yaml", "perturbation_duration": 0.5},
                                sets=("agent.batch_size=32",)))
    assert all(not spec.parameters["use_sim_time"] for spec in nodes.values())
    controller = nodes["bresa_controller"].parameters
    assert controller["reflex"] is False and controller["eps_safe"] == 0.3 and controller["dry_run"] is True
    assert controller["critic_path"] == "/tmp/q.pt"
    assert all(spec.parameters["topics.joint_states"] == "/robot/joints" for spec in nodes.values())
    assert nodes["bresa_sim"].parameters["layout"] == "maze_b.yaml" and nodes["bresa_sim"].parameters["seed"] == 4
    args = nodes["bresa_agent"].arguments
    assert args[args.index("--method") + 1] == "baseline" and args[args.index("--episodes") + 1] == "7"
    assert args[-4:] == ["--set", "agent.batch_size=32", "--set", "agent.eps_safe=0.3"]  # the agent agrees
    evaluate = by_name(GraphConfig(run="runs/x", episodes=200))["bresa_agent"]
    assert (evaluate.executable, evaluate.arguments) == ("evaluate", ["--transport", "ros", "--run", "runs/x",
                                                                      "--episodes", "200"])
    # eps_safe given only as a training override reaches the controller too
    assert by_name(GraphConfig(sets=("agent.eps_safe=0.2",)))["bresa_controller"].parameters["eps_safe"] == 0.2


def test_from_arguments_reads_launch_arguments():
    config = GraphConfig.from_arguments([
        "mode:=realtime", "method=baseline", "episodes:=3", "seed:=2", "eps_safe:=0.4", "dry_run:=True",
        "out:=runs/a", "topics.wrench:=/ft/w", "sim.randomize_spheres:=false", "controller.kp:=[1, 2.5]",
        "set:=agent.hidden=[32,32]", "set:=env.horizon=10", "critic_path:="])
    assert config == GraphConfig(mode="realtime", method="baseline", episodes=3, seed=2, eps_safe=0.4, dry_run=True,
                                 out="runs/a", topics={"wrench": "/ft/w"}, sim_params={"randomize_spheres": False},
                                 controller_params={"kp": [1.0, 2.5]},
                                 sets=("agent.hidden=[32,32]", "env.horizon=10"))
    assert GraphConfig.from_arguments(["eps_safe:=", "sets:=[]", "topics:={}"]) == GraphConfig()
    assert GraphConfig.from_arguments(["episodes:=5", "episodes:=6"]).episodes == 6  # the last one wins


@pytest.mark.parametrize("arguments, message", [
    (["mode:=fast"], "unknown mode 'fast'"),
    (["method:=sac"], "unknown method 'sac'"),
    (["episodes:=zero"], "episodes must be an integer, got 'zero'"),
    (["episodes:=0"], "episodes must be an integer >= 1, got 0"),
    (["eps_safe:=1.5"], "eps_safe must be a number in [0, 1] or None, got 1.5"),
    (["dry_run:=maybe"], "dry_run must be true or false, got 'maybe'"),
    (["speed:=3"], "unknown graph argument 'speed'"),
    (["episodes"], "argument 'episodes' is not key:=value"),
    (["topics.nope:=/x"], "unknown topic parameter 'nope'"),
    (["topics.wrench:=not a topic"], "not a valid ROS topic name: 'not a topic'"),
    (["sim.mode:=realtime"], "sim.mode is set by the graph; use mode:=... instead"),
    (["controller.gains:=[]"], "controller.gains: a ROS parameter cannot be an empty list"),
    (["agent.x:={a: 1}"], "agent.x: {'a': 1} is not a bool, int, float, string"),
    (["run:=runs/x", "set:=agent.lr=1"], "sets and eps_safe apply to training"),
    (["eps_safe:=0.3", "set:=agent.eps_safe=0.4"], "eps_safe=0.3 and set agent.eps_safe=0.4 disagree"),
])
def test_bad_arguments_are_value_errors_naming_the_value(arguments, message):
    with pytest.raises(ValueError) as err:
        GraphConfig.from_arguments(arguments)
    assert message in str(err.value)


def test_graph_methods_are_the_agents():
    from bresa_agent.config import METHODS

    assert graph.METHODS == METHODS


def test_parameters_reach_a_node_with_their_types(monkeypatch):
    """ros_arguments() as rcl parses it: each parameter comes back with its value and ROS type."""
    import rclpy
    from rclpy.node import Node

    monkeypatch.setenv("ROS_DOMAIN_ID", "61")
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    params = {"s": "runs/graph", "empty": "", "looks_bool": "true", "looks_float": "1e-05", "quote": "it's",
              "b": True, "i": 3, "f": 1.0, "tiny": 1e-05, "fl": [0.5, 1.0], "il": [1, 2], "sl": ["a", "b c"]}
    spec = NodeSpec("pkg", "exe", "renamed_node", params, [])
    context = rclpy.Context()
    rclpy.init(args=["x", *graph.ros_arguments(spec)], context=context)
    try:
        node = Node("original", context=context, automatically_declare_parameters_from_overrides=True)
        assert node.get_name() == "renamed_node"
        got = {name: node.get_parameter(name).value for name in params}
        assert got == {k: (list(v) if isinstance(v, list) else v) for k, v in params.items()}
        assert all(type(got[k]) is type(params[k]) for k in params if not isinstance(params[k], list))
        node.destroy_node()
    finally:
        context.try_shutdown()


# --- the launch file ---------------------------------------------------------------------------------------

def test_launch_file_imports_and_names_the_three_nodes():
    spec = importlib.util.spec_from_file_location("maze_launch", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # without `launch` installed: it imports launch lazily
    assert module.NODE_NAMES == ("bresa_sim", "bresa_controller", "bresa_agent")
    assert [exe for _, exe, _ in module.NODES] == ["maze", "controller", "train"]
    assert callable(module.generate_launch_description)
    # the declared defaults read back as the default config
    defaults = [f"{key}:={module._default_text(key)}" for key in GraphConfig.keys()]
    assert GraphConfig.from_arguments(defaults) == GraphConfig()
    if importlib.util.find_spec("launch") is None:
        with pytest.raises(ImportError):
            module.generate_launch_description()
    else:
        assert len(module.generate_launch_description().entities) == len(GraphConfig.keys()) + 2


def _stub_launch(monkeypatch):
    """Minimal `launch` / `launch_ros` modules that record what the launch file builds."""
    import types

    class Action:
        def __init__(self, *args, **kwargs):
            self.args, self.kwargs = args, kwargs

    class LaunchConfiguration(Action):
        def perform(self, context):
            return context[self.args[0]]

    class LaunchDescription(Action):
        @property
        def entities(self):
            return self.args[0]

    modules = {"launch": {"LaunchDescription": LaunchDescription},
               "launch.actions": {"DeclareLaunchArgument": Action, "OpaqueFunction": Action},
               "launch.substitutions": {"LaunchConfiguration": LaunchConfiguration},
               "launch_ros": {}, "launch_ros.actions": {"Node": Action}}
    for name, attrs in modules.items():
        module = types.ModuleType(name)
        module.__dict__.update(attrs)
        monkeypatch.setitem(sys.modules, name, module)


def test_launch_file_builds_one_node_per_spec_from_its_arguments(monkeypatch):
    _stub_launch(monkeypatch)
    spec = importlib.util.spec_from_file_location("maze_launch_stubbed", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    entities = module.generate_launch_description().entities
    declared = {e.args[0]: e.kwargs["default_value"] for e in entities[:-1]}
    assert set(declared) == {*GraphConfig.keys(), "set"}
    context = {**declared, "mode": "realtime", "method": "baseline", "eps_safe": "0.3", "set": "env.horizon=9",
               "sim_params": "{layout: maze_b.yaml}"}
    nodes = entities[-1].kwargs["function"](context)
    expected = graph.nodes(GraphConfig(mode="realtime", method="baseline", eps_safe=0.3, sets=("env.horizon=9",),
                                       sim_params={"layout": "maze_b.yaml"}))
    assert [(n.kwargs["package"], n.kwargs["executable"], n.kwargs["name"], n.kwargs["parameters"],
             n.kwargs["arguments"]) for n in nodes] == [
        (s.package, s.executable, s.name, [s.parameters], s.arguments) for s in expected]
    with pytest.raises(ValueError, match="unknown mode 'fast'"):
        entities[-1].kwargs["function"]({**declared, "mode": "fast"})


# --- bresa launch ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("argv, message", [
    ([], "no graph named"),
    (["nav"], "unknown graph 'nav'"),
    (["maze", "mode:=fast"], "unknown mode 'fast'"),
    (["maze", "bogus:=1"], "unknown graph argument 'bogus'"),
    (["maze", "--frobnicate"], "unknown option '--frobnicate'"),
    (["maze", "--record"], "--record needs a file name"),
    (["maze", "--record", "out.bag"], "must end in .mcap"),
])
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


def test_bresa_launch_dispatches_to_the_launcher():
    proc = subprocess.run([sys.executable, "-m", "bresa_agent.cli", "launch", "maze", "episodes:=-1"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "episodes must be an integer >= 1, got -1" in proc.stderr
    assert proc.stdout == ""


def test_command_runs_the_console_script_with_ros_args():
    spec = NodeSpec("bresa_agent", "train", "bresa_agent", {"use_sim_time": True}, ["--episodes", "2"])
    argv = launcher.command(spec)
    assert argv[:2] == [sys.executable, "-c"] and "from bresa_agent.train import main" in argv[2]
    assert argv[3:] == ["--episodes", "2", "--ros-args", "-r", "__node:=bresa_agent", "-p", "use_sim_time:=true"]
    with pytest.raises(LookupError, match="has no executable 'nope'"):
        launcher.command(NodeSpec("bresa_agent", "nope", "x", {}, []))
    with pytest.raises(LookupError, match="not installed"):
        launcher.command(NodeSpec("no_such_package", "x", "x", {}, []))
    assert launcher.child_environment({})["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert launcher.child_environment({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"})[
        "ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"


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
    agent = _python(WAIT_FOR.format(paths=list(up.values())) + """
    print("agent done\\npartial", end="", flush=True)
    raise SystemExit(3)
    """)
    start = time.monotonic()
    code = supervisor.run([("bresa_sim", _python(NODE_UNTIL_SIGINT.format(name="sim", up=up["sim"]))),
                           ("bresa_controller", _python(NODE_IGNORING_SIGINT.format(up=up["controller"]))),
                           ("bresa_agent", agent),
                           ("bresa_recorder", _python(NODE_UNTIL_SIGINT.format(name="rec", up=up["rec"])))],
                          main="bresa_agent", required=["bresa_sim", "bresa_controller"], after=["bresa_recorder"])
    assert code == 3
    assert time.monotonic() - start < 15.0
    lines = out.getvalue().splitlines()
    for line in ("[bresa_sim] sim up", "[bresa_sim] sim bye", "[bresa_controller] stubborn up",
                 "[bresa_agent] agent done", "[bresa_agent] partial", "[bresa_recorder] rec bye"):
        assert line in lines, out.getvalue()
    # the recorder is stopped last, after the simulator said goodbye
    assert lines.index("[bresa_recorder] rec bye") > lines.index("[bresa_sim] sim bye")
    assert supervisor.children["bresa_controller"].escalated == ["SIGTERM"]
    assert supervisor.children["bresa_controller"].process.returncode == -signal.SIGTERM
    assert supervisor.children["bresa_sim"].escalated == [] and all(
        c.process.poll() is not None for c in supervisor.children.values())


def test_supervisor_stops_the_graph_when_the_simulator_dies(tmp_path):
    up = str(tmp_path / "agent")
    out = io.StringIO()
    supervisor = launcher.Supervisor(out=out, sigint_timeout=5.0)
    code = supervisor.run([("bresa_sim", _python(WAIT_FOR.format(paths=[up]) + "    raise SystemExit(5)\n")),
                           ("bresa_agent", _python(NODE_UNTIL_SIGINT.format(name="agent", up=up)))],
                          main="bresa_agent", required=["bresa_sim"])
    assert code == 1
    assert "[launch] bresa_sim exited with code 5 before bresa_agent; stopping the graph" in out.getvalue()
    assert "[bresa_agent] agent bye" in out.getvalue()


def test_ctrl_c_stops_the_whole_graph_and_exits_130(tmp_path):
    up = [str(tmp_path / "sim"), str(tmp_path / "agent")]
    script = textwrap.dedent(f"""
        import sys
        from bresa_agent.launcher import Supervisor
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


# --- the recorder ------------------------------------------------------------------------------------------

def test_message_definition_is_rosbag2s_concatenation():
    files = {"pkg/Outer": "pkg/Inner a\nInner[] b  # same type, relative\nstd_msgs/Header h\nuint8 K=1\n"
                          "string<=5 s\nfloat64[3] v\n",
             "pkg/Inner": "std_msgs/Header h\nint32 x\n", "std_msgs/Header": "builtin_interfaces/Time stamp\n",
             "builtin_interfaces/Time": "int32 sec\n"}
    text = message_definition("pkg/msg/Outer", read=lambda name: files[name])
    sep = "=" * 80
    assert text == (files["pkg/Outer"] + f"\n{sep}\nMSG: pkg/Inner\n" + files["pkg/Inner"]
                    + f"\n{sep}\nMSG: std_msgs/Header\n" + files["std_msgs/Header"]
                    + f"\n{sep}\nMSG: builtin_interfaces/Time\n" + files["builtin_interfaces/Time"])
    assert msg_dependencies(files["pkg/Outer"], "pkg") == ["pkg/Inner", "std_msgs/Header"]
    real = message_definition("sensor_msgs/msg/JointState")
    assert real.count("MSG: ") == 2 and f"{sep}\nMSG: std_msgs/Header\n" in real and "float64[] position" in real


def _wait(predicate, timeout, what):
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)


class Publishers:
    """Publishers of the graph's topics in this process (the contract's QoS, deeper history)."""

    def __init__(self, topics):
        import rclpy
        from geometry_msgs.msg import WrenchStamped
        from rclpy.node import Node
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray, String

        from bresa_msgs_py.qos import critic_qos, sensor_qos

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = Node("graph_launch_test_publisher", context=self.context)
        self.critic = self.node.create_publisher(String, topics.critic, critic_qos())
        self.critic.publish(String(data='{"path": "/tmp/q.pt", "version": 1}'))  # latched, before the recorder
        self.node.get_logger().info("hello recorder")
        self.joints = self.node.create_publisher(JointState, topics.joint_states, sensor_qos(10))
        self.wrench = self.node.create_publisher(WrenchStamped, topics.wrench, sensor_qos(10))
        self.effort = self.node.create_publisher(Float64MultiArray, topics.effort_commands, sensor_qos(10))
        self.types = JointState, WrenchStamped, Float64MultiArray

    def wait_for_recorder(self, timeout=15.0):
        for pub in (self.joints, self.wrench, self.effort, self.critic):
            _wait(lambda: pub.get_subscription_count() >= 1, timeout, f"the recorder on {pub.topic_name}")

    def publish(self, n_joints=5, n_wrench=3, n_effort=4):
        from rclpy.duration import Duration

        JointState, WrenchStamped, Float64MultiArray = self.types
        for i in range(max(n_joints, n_wrench, n_effort)):
            if i < n_joints:
                msg = JointState(name=[f"j{k}" for k in range(7)], position=[0.1 * i + k for k in range(7)])
                msg.header.stamp.sec, msg.header.frame_id = i, "base"
                self.joints.publish(msg)
            if i < n_wrench:
                msg = WrenchStamped()
                msg.wrench.force.z = -2.0 * i
                self.wrench.publish(msg)
            if i < n_effort:
                self.effort.publish(Float64MultiArray(data=[float(i)] * 7))
            time.sleep(0.01)
        for pub in (self.joints, self.wrench, self.effort, self.critic):
            assert pub.wait_for_all_acked(Duration(seconds=5.0)), pub.topic_name

    def close(self):
        self.node.destroy_node()
        self.context.try_shutdown()


def start_recorder(path, config, *extra):
    """`record` as `bresa launch --record` starts it (in this test's ROS_DOMAIN_ID)."""
    spec = graph.recorder(config, str(path))
    spec = NodeSpec(spec.package, spec.executable, spec.name, spec.parameters, [*spec.arguments, *extra])
    env = launcher.child_environment()
    return subprocess.Popen(launcher.command(spec), env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)


def test_recorder_writes_every_topic_into_a_readable_mcap(tmp_path, monkeypatch):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from bresa_msgs_py.topics import TopicNames

    monkeypatch.setenv("ROS_DOMAIN_ID", "62")
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    config = GraphConfig(topics={"joint_states": "/rec_test/joint_states"})
    topics = TopicNames.from_parameters(config.topics)
    path = tmp_path / "graph.mcap"
    pubs = Publishers(topics)
    recorder = start_recorder(path, config)
    try:
        pubs.wait_for_recorder()
        pubs.publish()
        recorder.send_signal(signal.SIGINT)
        output, _ = recorder.communicate(timeout=15)
    finally:
        if recorder.poll() is None:
            recorder.kill()
        pubs.close()
    assert recorder.returncode == 0, output
    assert "recording 10 topics" in output and "recorded" in output

    messages = {}
    with open(path, "rb") as f:  # the standard reader, decoding with the recorded schema text
        for _, channel, _, decoded in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            messages.setdefault(channel.topic, []).append(decoded)
    assert [m.position for m in messages["/rec_test/joint_states"]] == [
        [0.1 * i + k for k in range(7)] for i in range(5)]
    assert [m.header.stamp.sec for m in messages["/rec_test/joint_states"]] == list(range(5))
    assert [m.wrench.force.z for m in messages["/ft_sensor/wrench"]] == [0.0, -2.0, -4.0]
    assert [m.data for m in messages["/joint_group_effort_controller/commands"]] == [
        [float(i)] * 7 for i in range(4)]
    assert [m.data for m in messages["/bresa/critic"]] == ['{"path": "/tmp/q.pt", "version": 1}']
    assert "hello recorder" in [m.msg for m in messages["/rosout"]]
    assert "/joint_states" not in messages  # renamed by topics.joint_states

    with open(path, "rb") as f:
        reader = make_reader(f)
        header, summary = reader.get_header(), reader.get_summary()
    assert header.profile == "ros2"
    channels = {c.topic: c for c in summary.channels.values()}
    assert set(channels) == {t.name for t in graph_topics(topics)}
    joint_schema = summary.schemas[channels["/rec_test/joint_states"].schema_id]
    assert (joint_schema.name, joint_schema.encoding) == ("sensor_msgs/msg/JointState", "ros2msg")
    assert "MSG: std_msgs/Header" in joint_schema.data.decode()
    assert channels["/ft_sensor/wrench"].message_encoding == "cdr"
    qos = channels["/bresa/critic"].metadata["offered_qos_profiles"]
    assert "reliability: reliable" in qos and "durability: transient_local" in qos
    assert summary.statistics.channel_message_counts[channels["/rec_test/joint_states"].id] == 5


def test_a_crashed_recorder_leaves_the_flushed_messages_readable(tmp_path, monkeypatch):
    from mcap.exceptions import EndOfFile
    from mcap.reader import make_reader
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader
    from rclpy.serialization import deserialize_message

    from bresa_msgs_py.topics import TopicNames

    monkeypatch.setenv("ROS_DOMAIN_ID", "63")
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    path = tmp_path / "crash.mcap"
    pubs = Publishers(TopicNames())
    recorder = start_recorder(path, GraphConfig(), "--flush-interval", "0.1")
    try:
        pubs.wait_for_recorder()
        pubs.publish(n_joints=4, n_wrench=0, n_effort=0)
        time.sleep(0.6)  # several flush intervals
        recorder.kill()  # no footer
        recorder.wait(timeout=10)
    finally:
        if recorder.poll() is None:
            recorder.kill()
        pubs.close()
    with open(path, "rb") as f, pytest.raises(Exception):  # an indexed reader needs the footer ...
        make_reader(f).get_summary()
    channels, positions = {}, []
    with open(path, "rb") as f:  # ... a streaming reader reads every flushed chunk
        try:
            for record in StreamReader(f).records:
                if isinstance(record, Channel):
                    channels[record.id] = record.topic
                elif isinstance(record, Message) and channels[record.channel_id] == "/joint_states":
                    positions.append(list(deserialize_message(record.data, pubs.types[0]).position))
        except EndOfFile:
            pass
    assert positions == [[0.1 * i + k for k in range(7)] for i in range(4)]


def test_recording_refuses_an_existing_file(tmp_path):
    (tmp_path / "x.mcap").write_bytes(b"keep")
    with pytest.raises(FileExistsError):
        McapRecording(tmp_path / "x.mcap")
    assert (tmp_path / "x.mcap").read_bytes() == b"keep"
