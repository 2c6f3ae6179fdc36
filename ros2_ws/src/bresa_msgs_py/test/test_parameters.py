"""A parameter given to a node (``-p``, a params file) that the node does not declare is named, so that
a misspelt one is an error and not a silent default (real rclpy, a node of its own domain)."""

import os

import pytest

from ros_domains import ros_domain

DOMAIN_ID = ros_domain(4)


def test_undeclared_parameters_are_named_from_the_command_line_and_a_params_file(tmp_path):
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = DOMAIN_ID
    import rclpy
    from rclpy.node import Node

    from bresa_msgs_py.parameters import require_declared, undeclared_overrides

    params = tmp_path / "params.yaml"
    params.write_text(
        "/probe:\n  ros__parameters:\n    speed: 0.05\n    actoin_time: 1.5\n"
        "/other_node:\n  ros__parameters:\n    not_for_the_probe: 1\n"
    )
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
        require_declared(node, argv=[])  # every given name declared: no error
        # then the values are fixed: a later set is refused, saying why (a late declaration still works)
        from rclpy.parameter import Parameter

        (result,) = node.set_parameters([Parameter("speed", value=0.2)])
        assert not result.successful and "reads its parameters at start-up (speed)" in result.reason
        assert node.get_parameter("speed").value == 0.05
        assert node.declare_parameter("late", 1).value == 1
        # a params file section for a misspelling of the node's name (another node's is left alone)
        misspelt = tmp_path / "misspelt.yaml"
        misspelt.write_text(
            "/prboe:\n  ros__parameters:\n    speed: 0.5\n/bresa_sim:\n  ros__parameters: {}\n"
            "/probe_dry:\n  ros__parameters: {}\n/robot2/probe:\n  ros__parameters: {}\n"
        )
        with pytest.raises(ValueError, match=r"section .*misspelt.yaml: /prboe is not /probe.*misspelt\?"):
            require_declared(node, argv=["probe", "--ros-args", "--params-file", str(misspelt)])
        misspelt.write_text(misspelt.read_text().replace("/prboe:", "/probe:"))  # the rest: other nodes' sections
        require_declared(node, argv=["probe", "--ros-args", "--params-file", str(misspelt)])
        node.destroy_node()
    finally:
        rclpy.shutdown()
