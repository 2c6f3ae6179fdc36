"""The pre-flight checks' verdicts (``bresa_controller.preflight``, pure): each check passes on what franka_ros2
offers and fails, with its fix, on what would leave the controller without a stream, ticking slowly, reading
the wrong joints, frames or sign, or commanding nobody. Against the live sim: ``test_preflight_graph.py``."""

import itertools

import numpy as np
import pytest

from bresa_controller import preflight as pf
from bresa_msgs_py import cdr
from bresa_msgs_py.contract import ContractError
from bresa_msgs_py.robot import JointState

FR3 = tuple(f"fr3_joint{i}" for i in range(1, 8))
SETTINGS = pf.PreflightSettings(
    joint_states="/franka/joint_states",
    wrench="/franka_robot_state_broadcaster/external_wrench_in_base_frame",
    effort_commands="/bresa/torque_guard/commands",
    effort_topic="/joint_group_effort_controller/commands",
    joint_names=FR3,
    wrench_best_effort=True,
    world_frames=("", "base", "world", "fr3_link0", "panda_link0"),
    ft_frame="peg",
    max_state_age=0.01,
)


def _stamps(rate: float, n: int, jitter_s: float = 0.0, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(n) / rate + rng.uniform(0.0, jitter_s, n)
    return np.sort(np.round(1e9 * (1.7e9 + t)).astype(np.int64))


def test_the_rate_is_the_publishers_whatever_the_reader_misses_or_the_publisher_catches_up():
    stamps = _stamps(1000.0, 2000)
    seq = list(range(1, 2001))
    heard = np.sort(np.random.default_rng(1).choice(2000, 1400, replace=False))  # a reader that missed 30%
    rate, how = pf.stream_rate(stamps[heard], [seq[i] for i in heard])
    assert rate == pytest.approx(1000.0, rel=1e-3) and "sequence numbers" in how
    late = _stamps(1000.0, 2000, jitter_s=3e-3)  # late ticks caught up: the spacing's median is not the rate
    assert pf.stream_rate(late, seq)[0] == pytest.approx(1000.0, rel=5e-3)
    assert 1 / np.median(np.diff(late) * 1e-9) > 1100
    rate, how = pf.stream_rate(stamps[heard], [None] * len(heard))  # no sequence numbers: the median spacing
    assert rate == pytest.approx(1000.0, rel=1e-3) and "median" in how
    assert pf.stream_rate(stamps[:1]) == (None, "")
    assert pf.stream_rate([5, 5, 5], [1, 2, 3])[0] == 0.0


@pytest.mark.parametrize("rate, status", [(1000.0, pf.PASS), (990.0, pf.PASS), (985.0, pf.FAIL), (30.0, pf.FAIL)])
def test_the_joint_state_rate_passes_at_990_hz_and_above(rate, status):
    n = int(2 * rate)
    check = pf.check_rate("joint-state rate", "/t", _stamps(rate, n), list(range(1, n + 1)), 2.0, 990.0, "the fix")
    assert check.status == status, check.line()
    assert f"{rate:.0f} Hz" in check.measured and f"{n / 2:.0f} messages/s heard" in check.measured
    assert check.line().endswith("; fix: the fix") == (status == pf.FAIL)


def test_no_stream_or_stamps_that_do_not_advance_fail():
    silent = pf.check_rate("wrench rate", "/w", [], [], 2.0, 990.0, "the fix")
    assert silent.status == pf.FAIL and "0 messages in 2.0 s" in silent.measured and "ROS_DOMAIN_ID" in silent.fix
    unstamped = pf.check_rate("wrench rate", "/w", [0] * 50, list(range(1, 51)), 2.0, 990.0, "the fix")
    assert unstamped.status == pf.FAIL and "do not advance" in unstamped.measured


def _controller_takes(layout, names) -> bool:
    """Whether the controller's own reading of a joint state (bresa_msgs_py.robot) accepts ``layout``."""
    n = len(layout)
    data = cdr.JointStateTemplate(layout).encode(1, np.zeros(n), np.zeros(n), np.zeros(n))
    try:
        JointState.from_cdr(data, names)
    except ContractError:
        return False
    return True


@pytest.mark.parametrize(
    "layout",
    [
        FR3,
        (*FR3[::-1], "fr3_finger_joint1", "fr3_finger_joint2"),  # other order, the gripper's joints too
        tuple(f"panda_joint{i}" for i in range(1, 8)),
        FR3[:6],
        (*FR3, "fr3_joint1"),
    ],
)
def test_the_joint_names_check_is_the_controllers_own(layout):
    check = pf.check_joint_names("/franka/joint_states", {layout}, FR3)
    assert (check.status == pf.PASS) == _controller_takes(layout, FR3), check.line()
    if check.status == pf.FAIL:
        assert "joint_names" in check.fix and str(list(layout)) in check.measured


def test_no_joint_state_fails_the_names():
    assert pf.check_joint_names("/j", set(), FR3).status == pf.FAIL


@pytest.mark.parametrize(
    "frames, status",
    [({"base"}, pf.PASS), ({""}, pf.PASS), ({"peg"}, pf.PASS), ({"fr3_link8"}, pf.FAIL), ({"base", "x"}, pf.FAIL)],
)
def test_the_wrench_frame_is_a_world_frame_or_the_ft_frame(frames, status):
    check = pf.check_wrench_frame("/w", frames, SETTINGS.world_frames, SETTINGS.ft_frame)
    assert check.status == status, check.line()
    if status == pf.FAIL:
        assert "world_frames" in check.fix and "ft_frame" in check.fix


def test_the_clock_offset_is_the_median_age_of_the_stamps():
    stamps = _stamps(1000.0, 1000)
    ok = pf.check_clock("/j", stamps, stamps + 300_000, 0.005, 0.01)
    assert ok.status == pf.PASS and "0.3 ms behind" in ok.measured and "0% older" in ok.measured
    behind = pf.check_clock("/j", stamps, stamps + 500_000_000, 0.005, 0.01)
    assert behind.status == pf.FAIL and "500.0 ms behind" in behind.measured and "100% older" in behind.measured
    assert "chrony" in behind.fix
    ahead = pf.check_clock("/j", stamps, stamps - 20_000_000, 0.005, 0.01)
    assert ahead.status == pf.FAIL and "20.0 ms ahead of" in ahead.measured


@pytest.mark.parametrize(
    "pub_reliable, pub_transient, sub_reliable, sub_transient",
    list(itertools.product((False, True), repeat=4)),
)
def test_incompatibility_is_ddss_rule_as_rclpy_tells_it(pub_reliable, pub_transient, sub_reliable, sub_transient):
    from rclpy.qos import DurabilityPolicy, QoSCompatibility, QoSProfile, ReliabilityPolicy, qos_check_compatible

    def profile(reliable, transient):
        return QoSProfile(
            depth=1,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE,
        )

    compatible, _ = qos_check_compatible(profile(pub_reliable, pub_transient), profile(sub_reliable, sub_transient))
    ours = pf.incompatibility(
        pf.Endpoint("", pub_reliable, pub_transient), pf.Endpoint("", sub_reliable, sub_transient)
    )
    assert (ours is None) == (compatible != QoSCompatibility.ERROR)


JS = "sensor_msgs/msg/JointState"


def test_a_stream_needs_one_publisher_of_its_type_that_the_controllers_subscription_matches():
    reader = pf.Endpoint("", reliable=True, type=JS)
    fix = "the fix"
    assert pf.check_publishers("q", "/j", [pf.Endpoint("/driver", True, type=JS)], reader, fix).status == pf.PASS
    none = pf.check_publishers("q", "/j", [], reader, fix)
    assert none.status == pf.FAIL and "no publisher" in none.measured
    two = pf.check_publishers(
        "q", "/j", [pf.Endpoint("/a", True, type=JS), pf.Endpoint("/b", True, type=JS)], reader, fix
    )
    assert two.status == pf.FAIL and "/a, /b" in two.measured
    best_effort = pf.check_publishers("q", "/j", [pf.Endpoint("/driver", False, type=JS)], reader, fix)
    assert best_effort.status == pf.FAIL and "best effort" in best_effort.measured and best_effort.fix == fix
    other = pf.check_publishers("q", "/j", [pf.Endpoint("/driver", True, type="std_msgs/msg/String")], reader, fix)
    assert other.status == pf.FAIL and "std_msgs/msg/String" in other.measured
    taker = pf.Endpoint("", reliable=False, type=JS)  # a best-effort reader takes a reliable publisher's
    assert pf.check_publishers("q", "/j", [pf.Endpoint("/driver", True, type=JS)], taker, fix).status == pf.PASS


F64 = "std_msgs/msg/Float64MultiArray"
COMMANDS = pf.Endpoint("", reliable=True, type=F64)


def test_the_effort_controller_must_subscribe_with_a_qos_the_commands_match():
    ok = pf.check_subscribers("e", "/c", [pf.Endpoint("/joint_group_effort_controller", True, type=F64)], COMMANDS, "f")
    assert ok.status == pf.PASS and "/joint_group_effort_controller" in ok.measured
    none = pf.check_subscribers("e", "/c", [], COMMANDS, "spawn it")
    assert none.status == pf.FAIL and none.fix == "spawn it"
    latched = pf.check_subscribers("e", "/c", [pf.Endpoint("/x", True, True, F64)], COMMANDS, "f")
    assert latched.status == pf.FAIL and "transient local" in latched.measured


def test_the_torques_go_through_the_guard():
    guard = [pf.Endpoint("/bresa_torque_guard", True, type=F64)]
    assert pf.check_torque_guard(SETTINGS, guard, COMMANDS).status == pf.PASS
    absent = pf.check_torque_guard(SETTINGS, [], COMMANDS)
    assert absent.status == pf.SKIP and "mode:=robot" in absent.measured
    import dataclasses

    past = dataclasses.replace(SETTINGS, effort_commands=SETTINGS.effort_topic)
    bypass = pf.check_torque_guard(past, guard, COMMANDS)
    assert bypass.status == pf.FAIL and "bypass" in bypass.measured and "/bresa/torque_guard/commands" in bypass.fix


def _push(force, start=1.0, length=0.3, rate=1000.0, noise=0.3, seed=0):
    """Wrench forces at ``rate`` for 3 s: an offset and noise, and ``force`` from ``start`` for ``length`` s."""
    t = np.arange(0.0, 3.0, 1 / rate)
    rng = np.random.default_rng(seed)
    f = np.array([1.4, -0.4, 1.7]) + rng.normal(0.0, noise, (len(t), 3))
    f[(t >= start) & (t < start + length)] += force
    return t, f


@pytest.mark.parametrize(
    "force, status, words",
    [
        ((8.0, 0.0, 0.0), pf.PASS, "+x, the force on the tool"),
        ((-8.0, 1.0, 0.0), pf.FAIL, "mirrored"),
        ((1.0, 8.0, 0.0), pf.FAIL, "mostly along y"),
    ],
)
def test_the_sign_of_a_push_toward_plus_x(force, status, words):
    t, f = _push(np.array(force))
    push = pf.find_push(t, f, np.array([1.4, -0.4, 1.7]), SETTINGS.push_force, SETTINGS.push_hold)
    assert push is not None and np.allclose(push, force, atol=0.2)
    check = pf.check_sign("/w", push, SETTINGS)
    assert check.status == status and words in check.measured, check.line()


def test_no_push_or_a_skipped_one():
    baseline = np.array([1.4, -0.4, 1.7])
    t, f = _push(np.array([8.0, 0.0, 0.0]), length=0.05)  # a knock, shorter than push_hold
    assert pf.find_push(t, f, baseline, SETTINGS.push_force, SETTINGS.push_hold) is None
    t, f = _push(np.array([4.0, 0.0, 0.0]))  # under the threshold
    assert pf.find_push(t, f, baseline, SETTINGS.push_force, SETTINGS.push_hold) is None
    none = pf.check_sign("/w", None, SETTINGS)
    assert none.status == pf.FAIL and "--skip-push" in none.fix
    skipped = pf.check_sign("/w", None, SETTINGS, skipped=True)
    assert skipped.status == pf.SKIP and skipped.line().startswith("SKIP wrench sign: skipped (--skip-push)")


def test_a_fail_line_says_the_fix_and_the_summary_counts():
    checks = [
        pf.Check("a", pf.PASS, "ok", "unused"),
        pf.Check("b", pf.FAIL, "bad", "do this"),
        pf.Check("c", pf.SKIP, "-"),
    ]
    assert [c.line() for c in checks] == ["PASS a: ok", "FAIL b: bad; fix: do this", "SKIP c: -"]
    assert pf.summary(checks).startswith("preflight: 1 pass, 1 fail, 1 skipped: NOT ready")
    assert "NOT" not in pf.summary(checks[::2])


@pytest.mark.parametrize("field", ["min_rate", "max_clock_offset", "push_force", "push_hold", "push_timeout"])
def test_thresholds_must_be_positive(field):
    import dataclasses

    with pytest.raises(ValueError, match=field):
        dataclasses.replace(SETTINGS, **{field: 0.0})
