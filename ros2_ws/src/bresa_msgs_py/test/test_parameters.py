"""A parameter given to a node (``-p``, a params file) that the node does not declare is named, so that
a misspelt one is an error and not a silent default (real rclpy, a node of its own domain)."""
import os

import pytest

DOMAIN_ID = "66"


def test_undeclared_parameters_are_named_from_the_command_line_and_a_params_file(tmp_path):
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = DOMAIN_ID
    import rclpy
    from rclpy.node import Node

    from bresa_msgs_py.parameters import require_declared, undeclared_overrides

    params = tmp_path / "params.yaml"
    params.write_text("/probe:\n  ros__parameters:\n    speed: 0.05\n    actoin_time: 1.5\n"
                      "/other_node:\n  ros__parameters:\n    not_for_the_probe: 1\n")
    rclpy.init(args=["--ros-args", "--params-file", str(params), "-p", "topics.wrench:=/ft", "-p", "mode:=lockstep"])
    try:
        node = Node("probe")
        assert undeclared_overrides(node) == ["actoin_time", "mode", "speed", "topics.wrench"]
        node.declare_parameter("speed", 0.1)
        node.declare_parameter("mode", "realtime")
        node.declare_parameter("topics.wrench", "/ft_sensor/wrench")
        assert node.get_parameter("speed").value == 0.05  # the file's value, once declared
        assert undeclared_overrides(node) == ["actoin_time"]  # another node's section is not the probe's
        with pytest.raises(ValueError, match=r"unknown parameter of probe: actoin_time \(its parameters: .*speed"):
            require_declared(node)
        node.declare_parameter("action_time", 0.75)
        node.declare_parameter("actoin_time", 0.0)
        require_declared(node)  # every given name declared: no error
        node.destroy_node()
    finally:
        rclpy.shutdown()
