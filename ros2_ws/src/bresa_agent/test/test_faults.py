"""``bresa faults``' pure parts: the hostile messages (every field of every type the graph's nodes subscribe to,
from rosidl introspection) are each rejected by the contract code of the node that reads them, the table and
the rows; and the catalogue's names. The catalogue itself runs in ``test_faults_quick``."""

import math

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from bresa_agent.faults import Row, catalogue
from bresa_agent.faults.catalogue_command import markdown
from bresa_agent.faults.graph_faults import TARGETS
from bresa_agent.faults.hostile_messages import VARIANTS, hostile, leaf_count
from bresa_agent.faults.hostile_node import _type
from bresa_agent.faults.results import differences
from bresa_msgs_py.contract import ContractError


def _reader(topic):
    """How the node that subscribes ``topic`` reads a message (its contract code)."""
    from bresa_controller.torque_guard import beyond_limits
    from bresa_msgs_py.events import ActionCommand, ActionResult, CriticUpdate, ReflexEvent
    from bresa_msgs_py.robot import EffortCommand, JointState, Wrench

    def guard(m):
        why = beyond_limits(EffortCommand.from_cdr(serialize_message(m)).effort)
        if why:
            raise ContractError(why)

    return {
        "/joint_states": lambda m: JointState.from_cdr(serialize_message(m)),
        "/ft_sensor/wrench": lambda m: Wrench.from_cdr(serialize_message(m)),
        "/bresa/action": ActionCommand.from_msg,
        "/bresa/critic": CriticUpdate.from_msg,
        "/joint_group_effort_controller/commands": lambda m: EffortCommand.from_cdr(serialize_message(m)),
        "/sim/perturbation": Wrench.from_msg,
        "/bresa/reflex": ReflexEvent.from_msg,
        "/bresa/action_result": ActionResult.from_msg,
        "/bresa_faults/guard_in": guard,
    }[topic]


@pytest.mark.parametrize("target", TARGETS, ids=[t[0] for t in TARGETS])
def test_every_hostile_message_is_rejected_by_its_readers_contract_but_what_it_takes_by_design(target):
    topic, type_name, _, _, _, taken = target
    read = _reader(topic)
    for variant in VARIANTS:
        msg = hostile(_type(type_name), variant)
        if variant.name in taken:  # (the sim, as franka_ros2's effort controller, takes 7 finite torques)
            read(msg)
            continue
        with pytest.raises((ContractError, ValueError)):
            read(msg)


@pytest.mark.parametrize(
    "topic, taken",
    [
        ("/bresa/action", ()),
        ("/bresa/critic", ()),
        ("/bresa/reflex", ("huge", "oversized")),
        ("/bresa/action_result", ()),
    ],
)
def test_a_hostile_event_is_rejected_for_its_fields_not_only_its_stamp(topic, taken):
    """Every variant's header stamp is not a time (a negative sec, or nanosec past 1e9). With a valid stamp in
    its place, each typed event is still refused for its fields (the action by the controller's limits), but
    for two reflexes of finite numbers: the contract bounds no reflex's values, and their seq (0, 2**64 - 1)
    is none the agent sends (it counts from 1), so no action of its own is matched to them."""
    from bresa_msgs_py.events import ActionLimits

    _, type_name, *_ = next(t for t in TARGETS if t[0] == topic)
    read = _reader(topic)
    for variant in VARIANTS:
        msg = hostile(_type(type_name), variant)
        msg.header.stamp.sec, msg.header.stamp.nanosec = 1, 0
        if variant.name in taken:
            assert read(msg).seq in (0, 2**64 - 1)
            continue
        with pytest.raises((ContractError, ValueError)):
            event = read(msg)
            if topic == "/bresa/action":
                ActionLimits().check(event)


def test_every_field_of_a_hostile_message_holds_its_variants_value():
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    nan = next(v for v in VARIANTS if v.name == "nan")
    msg = hostile(JointState, nan)
    assert msg.header.stamp.sec == 2**31 - 1 and msg.header.stamp.nanosec == 2**32 - 1
    assert len(msg.header.frame_id) == 10_000 and len(msg.name) == 100 and len(msg.name[0]) == 100
    assert len(msg.position) == 100 and all(math.isnan(x) for x in msg.velocity)
    assert leaf_count(JointState) == 7  # stamp.sec, stamp.nanosec, frame_id, name, position, velocity, effort
    empty = hostile(Float64MultiArray, next(v for v in VARIANTS if v.name == "empty"))
    assert list(empty.data) == [] and list(empty.layout.dim) == [] and empty.layout.data_offset == 2**32 - 1
    for v in VARIANTS:  # under ~150 kB each: hostile by its values, not a load on DDS
        assert len(serialize_message(hostile(JointState, v))) < 200_000


def test_the_catalogue_has_every_family_and_unique_names():
    faults = catalogue()
    assert len({f.name for f in faults}) == len(faults)
    assert {f.family for f in faults} == {"kills", "disk", "damage", "messages", "nodes", "clock"}
    assert sum(f.family == "kills" for f in faults) == 6 and sum(f.family == "disk" for f in faults) == 5


def test_the_table_says_pass_and_fail_and_escapes_its_cells():
    rows = [Row("a | b", "did", 2, "x", "y", True, 1.0), Row("c", "did", 1, "x", "z", False, 2.0)]
    meta = {"quick": True, "seed": 0, "host": "h", "cores": 2, "wall_s": 3.0, "code": "abc"}
    text = markdown(rows, meta)
    assert "1 of 2 passed" in text and "| a \\| b |" in text and "**FAIL** (2 s)" in text and "pass (1 s)" in text


def test_differences_name_the_files_that_differ_or_are_missing():
    assert differences({"a": "1", "b": "2"}, {"a": "1", "b": "3", "c": "4"}) == ["b", "c"]
    assert differences({"a": "1"}, {"a": "1"}) == []


def test_a_checkpoints_digest_ignores_its_wall_time_and_sees_one_bit(tmp_path):
    import torch

    from bresa_agent.faults.results import digest

    for name, wall, w in (("a", 1.0, 0.5), ("b", 2.0, 0.5), ("c", 1.0, np.nextafter(0.5, 1.0))):
        (tmp_path / name).mkdir()
        torch.save({"wall_s": wall, "agent": {"w": torch.tensor([w])}}, tmp_path / name / "checkpoint.pt")
    a, b, c = (digest(tmp_path / n) for n in "abc")
    assert a == b and a != c


def test_bad_input_is_exit_2_and_the_list_names_every_fault(capsys):
    from bresa_agent.cli import main as bresa

    assert bresa(["faults", "--domain", "500"]) == 2
    assert "--domain must be in [0, 232], got 500" in capsys.readouterr().err
    assert bresa(["faults", "--only", "no_such_fault"]) == 2
    assert "no fault matches ['no_such_fault']" in capsys.readouterr().err
    assert bresa(["faults", "--list"]) == 0
    listed = capsys.readouterr().out.splitlines()
    assert [line.split(None, 1)[1] for line in listed] == [f.name for f in catalogue()]
