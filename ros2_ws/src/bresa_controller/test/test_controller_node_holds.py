"""The controller node in this process over real DDS (a domain per test), where it holds instead of running
an action: waiting for the first critic, a lost F/T sensor, the F/T tare, and the homing of its services
(with the node's callbacks on their own thread, as its main() runs them)."""

import time

import numpy as np
import pytest

from controller_test_helpers import Ticker, controller_in_process
from ros_domains import ros_domain


def test_an_action_before_the_first_critic_waits_for_it_or_is_rejected_after_critic_wait(critic_file):
    """Bresa without a critic yet: an action waits ``critic_wait`` (0.3 s here) for the first one, then is
    rejected saying so; an action whose critic comes while it waits runs (the critic and the actions come on
    different threads, in no fixed order: a loaded machine once delivered the agent's first critic after its
    first action)."""
    from bresa_msgs_py.events import ActionCommand, CriticUpdate
    from bresa_msgs_py.qos import critic_qos
    from bresa_msgs_py.topics import message_type

    with controller_in_process(
        ros_domain(14), "max_state_age:=0.0", "eps_safe:=1.0", "critic_wait:=0.3", "action_time:=10.0"
    ) as (controller, p, executor):
        pub_critic = p.node.create_publisher(message_type("critic"), "/bresa/critic", critic_qos())
        tick = Ticker(controller, executor, p).until

        def result(seq):
            return next((r for r in p.results if r.seq == seq), None)

        assert tick(lambda: controller.controller is not None and p.action.get_subscription_count() > 0)
        sent = time.monotonic()
        p.action.publish(ActionCommand(1, np.array([0.02, 0.0]), 500.0, 500.0, False).to_msg())
        assert tick(lambda: result(1) is not None)
        assert time.monotonic() - sent >= 0.3 and controller.run is None
        assert (
            result(1).reason == "rejected"
            and "no critic loaded within 0.3 s (publish /bresa/critic)" in result(1).error
        )
        # the next action waits; its critic comes meanwhile: it runs, under the reflex
        p.action.publish(ActionCommand(2, np.array([0.02, 0.0]), 500.0, 500.0, False).to_msg())
        assert tick(lambda: controller._pending is not None and controller._pending.seq == 2)
        assert tick(lambda: False, timeout=0.1) is False and controller.run is None  # waiting, not started
        pub_critic.publish(CriticUpdate(str(critic_file), 1).to_msg())
        assert tick(lambda: controller.run is not None and controller.seq == 2)
        assert result(2) is None and controller.critic.version == 1


def test_a_lost_ft_sensor_ends_the_action_holds_and_rejects_actions_until_it_is_back(critic_file):
    """No wrench for ``max_wrench_age`` (20 ms here) of joint states: a running action ends with an error
    naming the F/T topic, the pose is held (the impedance torque toward it, not zero), and actions are rejected
    until wrenches arrive again; before the first wrench too."""
    from bresa_core.robot_model import HOME_POSTURE
    from bresa_msgs_py.events import ActionCommand

    with controller_in_process(
        ros_domain(15),
        f"critic_path:={critic_file}",
        "max_state_age:=0.0",
        "eps_safe:=1.0",
        "max_wrench_age:=0.02",
        "action_time:=10.0",
    ) as (controller, p, executor):
        results, commands, pub_action = p.results, p.commands, p.action
        ticker = Ticker(controller, executor, p)

        def tick(wrench: bool, until, timeout=10.0):
            """Joint states (and wrenches) to the controller's ticks until ``until()``."""
            ticker.wrench = np.zeros(6) if wrench else None
            return ticker.until(until, timeout)

        def result(seq):
            return next((r for r in results if r.seq == seq), None)

        assert tick(False, lambda: controller.controller is not None and pub_action.get_subscription_count() > 0)
        pub_action.publish(ActionCommand(1, np.array([0.02, 0.0]), 500.0, 500.0, False).to_msg())
        assert tick(False, lambda: result(1) is not None)
        assert result(1).reason == "rejected" and "no F/T wrench yet" in result(1).error
        assert "/ft_sensor/wrench" in result(1).error
        # wrenches: the action runs (the test's states stand still, so it runs until they stop)
        assert tick(True, lambda: controller.wrench_watch.gap <= 1)
        pub_action.publish(ActionCommand(2, np.array([0.02, 0.0]), 500.0, 500.0, False).to_msg())
        assert tick(True, lambda: controller.run is not None and controller.seq == 2)
        assert tick(True, lambda: controller.run.steps > 10)
        # the wrenches stop: after 20 joint states the action ends with the reason, and the pose holds
        ticks = controller.ticks
        assert tick(False, lambda: result(2) is not None)
        assert result(2).reason == "error" and "no F/T wrench for 21 ms of joint states" in result(2).error
        assert 20 <= controller.ticks - ticks <= 22 and controller.run is None
        ticker.q = np.array(HOME_POSTURE) + 0.05  # pushed off the held pose: the impedance pulls back (not zero torque)
        n = len(commands)
        assert tick(False, lambda: len(commands) > n + 5)
        assert np.abs(commands[-1]).max() > 0.1
        pub_action.publish(ActionCommand(3, np.array([0.02, 0.0]), 500.0, 500.0, False).to_msg())
        assert tick(False, lambda: result(3) is not None) and result(3).reason == "rejected"
        # the sensor is back: actions run again
        assert tick(True, lambda: controller.wrench_watch.gap <= 1)
        pub_action.publish(ActionCommand(4, np.array([0.0, 0.0]), 500.0, 500.0, False).to_msg())
        assert tick(True, lambda: controller.seq == 4)


def test_the_ft_tare_subtracts_the_still_reading_and_refuses_a_moving_one(critic_file):
    """``/bresa_controller/tare`` with the callbacks on their own thread (as in ``main``): the mean of 20
    still readings with an offset becomes the bias, and the state reads the wrench less it; readings that
    vary by 3 N are refused and the bias stays; with ``home_tare`` a homing ends with a tare."""
    from std_srvs.srv import Trigger

    from bresa_controller.controller_node import HOME_SERVICE, TARE_SERVICE
    from bresa_controller.homing import HomingConfig

    with controller_in_process(
        ros_domain(16),
        f"critic_path:={critic_file}",
        "max_state_age:=0.0",
        "tare_samples:=20",
        "home_tare:=true",
        callbacks_thread=True,
    ) as (controller, p, executor):
        tare, home = p.node.create_client(Trigger, TARE_SERVICE), p.node.create_client(Trigger, HOME_SERVICE)
        offset = np.array([1.5, -2.0, 4.0, 0.02, 0.0, -0.01])
        noise, k = [0.0], [0]

        def wrench():
            """The offset, with +-noise on the force's z in turn."""
            k[0] += 1
            return offset + noise[0] * (-1) ** k[0] * np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])

        ticker = Ticker(controller, executor, p, wrench=wrench, timeout=20.0)
        tick_until = ticker.until
        assert tick_until(
            lambda: controller.controller is not None and tare.service_is_ready() and controller.wrench_watch.gap <= 1
        )
        np.testing.assert_allclose(controller.controller.state[6:9], offset[:3])  # untared: the offset
        call = tare.call_async(Trigger.Request())
        assert tick_until(call.done)
        assert call.result().success and "F/T bias force [1.50, -2.00, 4.00] N" in call.result().message
        np.testing.assert_allclose(controller.wrench_bias, offset)
        assert tick_until(lambda: False, timeout=0.2) is False
        np.testing.assert_allclose(controller.controller.state[6:12], np.zeros(6), atol=1e-12)
        # a force that varies by +-3 N: refused, the bias stays
        call = tare.call_async(Trigger.Request())
        noise[0] = 3.0
        assert tick_until(call.done)
        assert not call.result().success and "varied by up to 3.00 N" in call.result().message
        np.testing.assert_allclose(controller.wrench_bias, offset)
        # a homing that is already at the start (here the still arm's tip), then its tare
        noise[0], offset = 0.0, offset + np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
        controller.homing_config = HomingConfig(start=tuple(controller.controller.position), clearance_z=1.0)
        call = home.call_async(Trigger.Request())
        assert tick_until(call.done)
        message = call.result().message
        assert call.result().success and message.startswith("at the start") and "F/T bias force [2.00," in message


def test_while_homing_actions_are_refused_and_the_time_limit_answers(critic_file):
    """``/bresa_controller/home`` with the node's callbacks on their own thread, as in ``main``: the joint
    states here never move, so the homing runs until ``home_timeout`` (0.3 s of ticks) and answers
    success false, holding; meanwhile an action is rejected, and a second call waits for the first.
    Without joint states the call gives up by itself."""
    from std_srvs.srv import Trigger

    from bresa_controller.controller_node import HOME_SERVICE
    from bresa_msgs_py.events import ActionCommand

    with controller_in_process(
        ros_domain(17),
        f"critic_path:={critic_file}",
        "max_state_age:=0.0",
        "home_timeout:=0.3",
        "home_start:=[0.45, 0.0, 0.11]",
        "max_wrench_age:=0.0",
        callbacks_thread=True,
    ) as (controller, p, executor):
        results, pub_action = p.results, p.action
        home = p.node.create_client(Trigger, HOME_SERVICE)

        tick_until = Ticker(controller, executor, p, wrench=None, timeout=20.0).until

        # before any joint state: nothing ticks the homing, so the call gives up after home_timeout + 5 s
        assert home.wait_for_service(timeout_sec=10.0)
        alone = home.call_async(Trigger.Request())
        executor.spin_until_future_complete(alone, timeout_sec=10.0)
        assert alone.done() and not alone.result().success and "no joint states" in alone.result().message
        assert controller._request is None and controller._rehold  # the first state holds where it is
        assert tick_until(lambda: controller.controller is not None and not controller._rehold)
        first = home.call_async(Trigger.Request())
        assert tick_until(lambda: controller._request is not None and controller._request.homing is not None)
        ticks = controller.ticks
        second = home.call_async(Trigger.Request())
        pub_action.publish(ActionCommand(3, np.array([0.01, 0.0]), 500.0, 500.0, False).to_msg())
        assert tick_until(lambda: any(r.seq == 3 for r in results) or first.done())
        (result,) = [r for r in results if r.seq == 3]
        assert result.reason == "rejected" and result.error == "the controller is homing"
        assert tick_until(first.done)
        answer = first.result()
        assert not answer.success and "not at the start after 0.3 s" in answer.message, answer.message
        assert controller.ticks - ticks >= 300 and not second.done()
        assert tick_until(second.done)  # then the second homing, from where the first held
        assert not second.result().success and "not at the start after 0.3 s" in second.result().message
        assert controller.ticks - ticks >= 600 and controller._request is None
        # the controller holds again: the next action runs
        pub_action.publish(ActionCommand(4, np.array([0.0, 0.0]), 500.0, 500.0, False).to_msg())
        assert tick_until(lambda: controller.seq == 4)


def test_an_error_in_a_tick_ends_the_action_with_its_result_and_re_holds_the_pose_it_finds(critic_file):
    """A tick that raises (here the critic, at run time) ends the running action with an "error" result
    and the next state re-holds where the arm is: the aborted action's target is not driven to. An error
    while an action starts is answered too (it was lost: the agent waited out its timeout)."""
    from bresa_msgs_py.events import ActionCommand

    with controller_in_process(
        ros_domain(18), f"critic_path:={critic_file}", "max_state_age:=0.0", "eps_safe:=0.99", "action_time:=10.0"
    ) as (controller, p, executor):
        tick = Ticker(controller, executor, p).until

        def result(seq):
            return next((r for r in p.results if r.seq == seq), None)

        def boom(*args):
            raise RuntimeError("injected")

        assert tick(lambda: controller.controller is not None and p.action.get_subscription_count() > 0)
        controller.critic.risk = boom  # the reflex asks it at the action's first minor action
        p.action.publish(ActionCommand(4, np.array([0.03, 0.0]), 1000.0, 1000.0, False).to_msg())
        assert tick(lambda: result(4) is not None)
        assert (result(4).reason, result(4).error) == ("error", "controller: RuntimeError: injected")
        del controller.critic.risk
        n = len(p.commands)
        assert tick(lambda: len(p.commands) >= n + 20)
        assert controller.run is None and not controller._rehold
        assert np.abs(p.commands[-1]).max() < 1e-3  # held at rest where it is (the 3 cm target: tens of Nm)
        controller.loop.begin = boom  # (the re-hold built this loop; the next one is a new one again)
        p.action.publish(ActionCommand(5, np.array([0.01, 0.0]), 500.0, 500.0, False).to_msg())
        assert tick(lambda: result(5) is not None)
        assert (result(5).reason, result(5).error) == ("error", "controller: RuntimeError: injected")
        assert tick(lambda: controller.loop.begin is not boom)  # re-held: a new loop


def test_joint_states_that_break_off_or_run_backwards_end_the_action_and_re_hold_at_the_new_state(critic_file):
    """The sim (or the driver) stops and comes back: states stamped more than ``max_state_gap`` (0.2 s
    here) after the last, or before it (a restarted sim's clock), end the running action with an error
    naming the break, and the controller holds the pose of the new state, not the one before the break."""
    import time

    from bresa_core.robot_model import HOME_POSTURE
    from bresa_msgs_py.events import ActionCommand

    with controller_in_process(
        ros_domain(19),
        f"critic_path:={critic_file}",
        "max_state_age:=0.0",
        "eps_safe:=1.0",
        "action_time:=10.0",
        "max_state_gap:=0.2",
    ) as (controller, p, executor):
        ticker = Ticker(controller, executor, p)
        ticker.stamp = time.time_ns

        def result(seq):
            return next((r for r in p.results if r.seq == seq), None)

        assert ticker.until(lambda: controller.controller is not None and p.action.get_subscription_count() > 0)
        p.action.publish(ActionCommand(8, np.array([0.03, 0.0]), 500.0, 500.0, False).to_msg())
        assert ticker.until(lambda: controller.run is not None and controller.seq == 8)
        time.sleep(0.5)  # no states: the sim is gone
        ticker.q = np.array(HOME_POSTURE) + 0.05  # and comes back elsewhere
        assert ticker.until(lambda: result(8) is not None)
        assert result(8).reason == "error" and result(8).error.startswith("no joint state for 0.")
        assert "(max_state_gap 0.2 s)" in result(8).error and controller.state_gap.breaks == 1
        n = len(p.commands)
        assert ticker.until(lambda: len(p.commands) >= n + 10)
        assert controller.run is None and np.abs(p.commands[-1]).max() < 1e-3  # holds the new pose
        ticker.stamp = 1_000  # a restarted sim's clock in lockstep: from zero again
        assert ticker.until(lambda: controller.state_gap.breaks == 2)
        ticker.stamp = time.time_ns
        n = len(p.commands)
        assert ticker.until(lambda: len(p.commands) >= n + 10) and controller.state_gap.breaks == 3  # (forward)


def test_the_joint_names_are_a_parameter_for_the_driver_that_names_them_otherwise(critic_file):
    """franka_ros2 names the joints after its ``arm_id`` (``fr3_joint1``...): with ``joint_names`` set, such
    states tick; the Panda's names are then a message that lacks the joints, rejected."""
    names = [f"fr3_joint{i}" for i in range(1, 8)]
    with controller_in_process(
        ros_domain(20), f"critic_path:={critic_file}", "max_state_age:=0.0", f"joint_names:=[{','.join(names)}]"
    ) as (controller, p, executor):
        ticker = Ticker(controller, executor, p)
        assert ticker.until(lambda: controller.rejected["joint_state"] > 0, timeout=5.0)  # panda_joint names
        assert controller.ticks == 0
        ticker.names = tuple(names)
        assert ticker.until(lambda: controller.ticks > 5 and controller.controller is not None)


def test_the_torque_rate_limit_per_tick_follows_the_control_period_dt(critic_file):
    """Franka's 1000 Nm/s: 1 Nm per tick at the default 1 kHz, 2 Nm per tick at dt = 2 ms."""
    with controller_in_process(ros_domain(24), f"critic_path:={critic_file}", "max_state_age:=0.0", "dt:=0.002") as (
        controller,
        p,
        executor,
    ):
        ticker = Ticker(controller, executor, p)
        assert ticker.until(lambda: controller.controller is not None)
        config = controller.controller.impedance.config
        assert config.dt == 0.002 and config.max_torque_delta == pytest.approx(2.0)


def test_a_break_in_the_joint_states_stops_a_homing_with_its_answer(critic_file):
    """The sim or driver restarts while the controller homes the peg: the homing answers failure naming
    the break (it would drive the controller that the re-hold replaces, blind), and the next homing runs."""
    import time

    from std_srvs.srv import Trigger

    from bresa_controller.controller_node import HOME_SERVICE

    with controller_in_process(
        ros_domain(21),
        f"critic_path:={critic_file}",
        "max_state_age:=0.0",
        "home_timeout:=5.0",
        "home_start:=[0.45, 0.0, 0.11]",
        "max_state_gap:=0.2",
        callbacks_thread=True,
    ) as (controller, p, executor):
        ticker = Ticker(controller, executor, p, wrench=None, timeout=20.0)
        ticker.stamp = time.time_ns
        home = p.node.create_client(Trigger, HOME_SERVICE)
        assert home.wait_for_service(timeout_sec=10.0)
        assert ticker.until(lambda: controller.controller is not None)
        call = home.call_async(Trigger.Request())
        assert ticker.until(lambda: controller._request is not None and controller._request.homing is not None)
        time.sleep(0.5)  # no states: the sim is gone, and comes back
        assert ticker.until(call.done)
        assert not call.result().success and call.result().message.startswith("homing stopped: no joint state for")
        assert controller._request is None and controller.state_gap.breaks == 1
        again = home.call_async(Trigger.Request())
        assert ticker.until(lambda: controller._request is not None and controller._request.homing is not None)
        assert not again.done()


def test_a_lost_ft_sensor_stops_a_homing_with_its_answer(critic_file):
    """The F/T readings stop while the controller homes the peg: the homing answers failure naming the
    topic (its tare would read a frozen force), the pose holds, and the next homing runs once they are back."""
    from std_srvs.srv import Trigger

    from bresa_controller.controller_node import HOME_SERVICE

    with controller_in_process(
        ros_domain(22),
        f"critic_path:={critic_file}",
        "max_state_age:=0.0",
        "home_timeout:=5.0",
        "home_start:=[0.45, 0.0, 0.11]",
        "max_wrench_age:=0.02",
        callbacks_thread=True,
    ) as (controller, p, executor):
        ticker = Ticker(controller, executor, p, wrench=np.zeros(6), timeout=20.0)
        home = p.node.create_client(Trigger, HOME_SERVICE)
        assert home.wait_for_service(timeout_sec=10.0)
        assert ticker.until(lambda: controller.controller is not None and controller.wrench_watch.gap <= 1)
        call = home.call_async(Trigger.Request())
        assert ticker.until(lambda: controller._request is not None and controller._request.homing is not None)
        ticker.wrench = None
        assert ticker.until(call.done)
        message = call.result().message
        assert not call.result().success and message.startswith("homing stopped: no F/T wrench for"), message
        assert "/ft_sensor/wrench" in message and controller._request is None
        ticker.wrench = np.zeros(6)
        assert ticker.until(lambda: controller.wrench_watch.gap <= 1)
        again = home.call_async(Trigger.Request())
        assert ticker.until(lambda: controller._request is not None and controller._request.homing is not None)
        assert not again.done()


def test_an_ft_driver_that_publishes_best_effort_is_read_with_wrench_best_effort(critic_file):
    """ROS 2's sensor-data QoS (best effort) matches no reliable subscription: ``wrench_best_effort`` reads it."""
    from geometry_msgs.msg import WrenchStamped

    from bresa_msgs_py.qos import sensor_qos

    with controller_in_process(
        ros_domain(23), f"critic_path:={critic_file}", "max_state_age:=0.0", "wrench_best_effort:=true"
    ) as (controller, p, executor):
        p.wrench = p.node.create_publisher(WrenchStamped, "/ft_sensor/wrench", sensor_qos(best_effort=True))
        ticker = Ticker(controller, executor, p, wrench=np.array([1.5, 0.0, 0.0, 0.0, 0.0, 0.0]))
        assert ticker.until(lambda: controller.wrench_raw[0] == 1.5 and controller.ticks > 3)
        assert controller.wrench_topic == "/ft_sensor/wrench" and "/ft_sensor/wrench" in controller._wrench_lost_why()


def test_a_wrench_in_the_robots_base_frame_is_read_in_world_axes_and_a_sensor_frame_one_rotated(critic_file):
    """``world_frames`` (world, panda_link0, fr3_link0): franka_robot_state_broadcaster's external wrench is in
    the base frame; a frame_id of the sensor's own is rotated into the world by the tip's orientation."""
    with controller_in_process(ros_domain(25), f"critic_path:={critic_file}", "max_state_age:=0.0") as (
        controller,
        p,
        executor,
    ):
        ticker = Ticker(controller, executor, p, wrench=np.array([0.0, 0.0, 5.0, 0.0, 0.0, 0.0]))
        for frame in ("world", "fr3_link0"):
            ticker.frame = frame
            assert ticker.until(lambda: controller.wrench_frame == frame and controller.ticks > 3)
            assert ticker.until(lambda: np.allclose(controller.controller.state[6:9], [0.0, 0.0, 5.0]), timeout=2.0)
        ticker.frame = "ft_sensor"
        assert ticker.until(lambda: controller.wrench_frame == "ft_sensor")
        ticker.until(lambda: False, timeout=0.2)
        R = controller.controller.impedance.rotation
        assert not np.allclose(R, np.eye(3))  # (the peg points down)
        np.testing.assert_allclose(controller.controller.state[6:9], R @ [0.0, 0.0, 5.0], atol=1e-9)
