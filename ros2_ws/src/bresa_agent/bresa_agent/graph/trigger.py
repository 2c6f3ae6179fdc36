"""``ros2 run bresa_agent trigger SERVICE`` (``bresa trigger SERVICE``): call a std_srvs/Trigger service and
print its answer, where no ``ros2 service call SERVICE std_srvs/srv/Trigger`` is at hand (the PyPI wheels
have no ros2 CLI): the operator's ``/bresa_agent/start``, the controller's ``/bresa_controller/home`` and
``/bresa_controller/rehold``, the sim's ``/sim/reset``.

Exit code 0 when the service answers success, 1 when it answers failure (its message says why), 2 when
no such service appears within ``--wait`` or its answer does not come within ``--timeout``, or the name
is not a ROS service name.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Sequence

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_srvs.srv import Trigger

from bresa_msgs_py.shutdown import shutdown_rclpy


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="bresa trigger", description=__doc__.split("\n\n")[0])
    p.add_argument("service", help="the service's name, e.g. /bresa_controller/home")
    p.add_argument("--wait", type=float, default=10.0, help="seconds to wait for the service to appear (10)")
    p.add_argument(
        "--timeout",
        type=float,
        default=60.0,
        help="seconds to wait for its answer (60; a homing answers when the peg is at the start)",
    )
    args = p.parse_args(argv)
    if not (args.wait >= 0 and args.timeout > 0):
        p.error("--wait must be >= 0 and --timeout > 0")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args = argv[argv.index("--ros-args") :] if "--ros-args" in argv else []
    args = parse_args(argv[: len(argv) - len(ros_args)])
    rclpy.init(args=["bresa trigger", *ros_args])
    node = Node(f"bresa_trigger_{os.getpid()}")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        try:
            client = node.create_client(Trigger, args.service)
        except Exception as exc:  # rclpy's InvalidServiceNameException and its kin
            print(f"bresa trigger: error: {args.service!r} is not a service name: {exc}", file=sys.stderr)
            return 2
        if not client.wait_for_service(timeout_sec=args.wait):
            print(
                f"bresa trigger: error: no service {client.srv_name} within {args.wait:g} s "
                f"(is its node running, in this ROS_DOMAIN_ID?)",
                file=sys.stderr,
            )
            return 2
        started = time.monotonic()
        future = client.call_async(Trigger.Request())
        executor.spin_until_future_complete(future, timeout_sec=args.timeout)
        if not future.done():
            print(f"bresa trigger: error: {client.srv_name} did not answer within {args.timeout:g} s", file=sys.stderr)
            return 2
        response = future.result()
        print(
            f"{client.srv_name}: {'success' if response.success else 'failed'}: {response.message} "
            f"({time.monotonic() - started:.1f} s)"
        )
        return 0 if response.success else 1
    except KeyboardInterrupt:
        return 130
    finally:
        executor.shutdown()
        node.destroy_node()
        shutdown_rclpy()


if __name__ == "__main__":
    raise SystemExit(main())
