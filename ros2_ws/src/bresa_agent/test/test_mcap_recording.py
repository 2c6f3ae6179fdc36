"""The MCAP recorder of `bresa launch maze --record`: rosbag2's message definitions, every graph topic
recorded over real DDS and read back, a crashed recorder's flushed messages, no overwriting."""

import signal
import subprocess
import time

import pytest

from bresa_agent.graph import launcher, node_specs
from bresa_agent.graph.mcap_recording import McapRecording, graph_topics, message_definition, msg_dependencies
from bresa_agent.graph.node_specs import GraphConfig, NodeSpec

from agent_test_helpers import wait_until as _wait
from ros_domains import ros_domain


def test_message_definition_is_rosbag2s_concatenation():
    files = {
        "pkg/Outer": "pkg/Inner a\nInner[] b  # same type, relative\nstd_msgs/Header h\nuint8 K=1\n"
        "string<=5 s\nfloat64[3] v\n",
        "pkg/Inner": "std_msgs/Header h\nint32 x\n",
        "std_msgs/Header": "builtin_interfaces/Time stamp\n",
        "builtin_interfaces/Time": "int32 sec\n",
    }
    text = message_definition("pkg/msg/Outer", read=lambda name: files[name])
    sep = "=" * 80
    assert text == (
        files["pkg/Outer"]
        + f"\n{sep}\nMSG: pkg/Inner\n"
        + files["pkg/Inner"]
        + f"\n{sep}\nMSG: std_msgs/Header\n"
        + files["std_msgs/Header"]
        + f"\n{sep}\nMSG: builtin_interfaces/Time\n"
        + files["builtin_interfaces/Time"]
    )
    assert msg_dependencies(files["pkg/Outer"], "pkg") == ["pkg/Inner", "std_msgs/Header"]
    real = message_definition("sensor_msgs/msg/JointState")
    assert real.count("MSG: ") == 2 and f"{sep}\nMSG: std_msgs/Header\n" in real and "float64[] position" in real
    typed = message_definition("bresa_interfaces/msg/ActionResult")  # (the .msg above the generated package)
    assert typed.startswith("# How action seq ended") and "uint8 REFLEX=2" in typed and typed.count("MSG: ") == 2


class Publishers:
    """Publishers of the graph's topics in this process (the contract's QoS, deeper history)."""

    def __init__(self, topics):
        import rclpy
        from geometry_msgs.msg import WrenchStamped
        from rclpy.node import Node
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        from bresa_msgs_py.events import CriticUpdate
        from bresa_msgs_py.qos import critic_qos, sensor_qos
        from bresa_msgs_py.topics import message_type

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = Node("graph_launch_test_publisher", context=self.context)
        self.critic = self.node.create_publisher(message_type("critic"), topics.critic, critic_qos())
        self.critic.publish(CriticUpdate("/tmp/q.pt", 1, 5).to_msg())  # latched, before the recorder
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
    spec = node_specs.recorder(config, str(path))
    spec = NodeSpec(spec.package, spec.executable, spec.name, spec.parameters, [*spec.arguments, *extra])
    env = launcher.child_environment()
    return subprocess.Popen(
        launcher.command(spec), env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )


def test_recorder_writes_every_topic_into_a_readable_mcap(tmp_path, monkeypatch):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from bresa_msgs_py.topics import TopicNames

    monkeypatch.setenv("ROS_DOMAIN_ID", ros_domain(35))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    config = GraphConfig(topics={"joint_states": "/rec_test/joint_states"})
    topics = TopicNames.from_parameters(config.topics)
    path = tmp_path / "node_specs.mcap"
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
        [0.1 * i + k for k in range(7)] for i in range(5)
    ]
    assert [m.header.stamp.sec for m in messages["/rec_test/joint_states"]] == list(range(5))
    assert [m.wrench.force.z for m in messages["/ft_sensor/wrench"]] == [0.0, -2.0, -4.0]
    assert [m.data for m in messages["/joint_group_effort_controller/commands"]] == [[float(i)] * 7 for i in range(4)]
    assert [(m.path, m.version, m.header.stamp.nanosec) for m in messages["/bresa/critic"]] == [("/tmp/q.pt", 1, 5)]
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
    critic_schema = summary.schemas[channels["/bresa/critic"].schema_id]
    assert critic_schema.name == "bresa_interfaces/msg/CriticUpdate" and "uint64 version" in critic_schema.data.decode()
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

    monkeypatch.setenv("ROS_DOMAIN_ID", ros_domain(36))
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
