"""The fast test tier (``make test-fast``, ``pytest -m fast``): the test modules of pure modules, which
start no process of the project, ROS node, training run or study (the disk-full tests mount a tmpfs).
``make test`` runs every test, these included; a new test module is in the full suite only until it is
named here.

The session's DDS domains (``ros_domains.py``): a block of ``ROS_DOMAIN_ID`` values that no other test session
on this machine holds at the same time; its domain 0 is the session's default, in ``os.environ``."""

import os
from pathlib import Path

import pytest

import ros_domains

FAST = {
    "bresa_msgs_py": (
        "test_archive",
        "test_atomic_write",
        "test_cdr",
        "test_contract",
        "test_events",
        "test_parameter_table",
        "test_realtime",
        "test_robot",
        "test_throttle",
        "test_topics_qos",
    ),
    "bresa_core": ("test_critic_file", "test_impedance", "test_robot_model", "test_small_linalg", "test_trajectory"),
    "bresa_controller": (
        "test_critic",
        "test_critic_updates",
        "test_ft_tare",
        "test_ft_watch",
        "test_preflight",
        "test_state_gap",
        "test_torque_guard",
    ),
    "bresa_sim": ("test_control_loop", "test_nav_env"),
    "bresa_agent": (
        "test_config",
        "test_critic_export",
        "test_faults",
        "test_flops",
        "test_homing",
        "test_host_load",
        "test_decision_loop",
        "test_decision_loop_wrapped",
        "test_nav_arena_study",
        "test_node_parameter_tables",
        "test_package_manifests",
        "test_sac_explicit",
        "test_safety_critic",
        "test_safety_explicit",
        "test_seed_stats",
        "test_study_config",
        "test_tick_request",
        "test_violation_trace",
    ),
}
FAST_FILES = {(package, f"{module}.py") for package, modules in FAST.items() for module in modules}


def pytest_configure(config: pytest.Config) -> None:
    try:
        os.environ["ROS_DOMAIN_ID"] = ros_domains.ros_domain(0)
    except RuntimeError as e:
        raise pytest.UsageError(str(e)) from None


def pytest_report_header(config: pytest.Config) -> str:
    domains = ros_domains.block()
    where = ros_domains.lock_dir() / f"slot-{ros_domains.session_slot()}.lock"
    return f"ROS domains: {domains.start}-{domains.stop - 1} ({where})"


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    src = Path(__file__).resolve().parent / "ros2_ws" / "src"
    if missing := sorted(f"{p}/test/{f}" for p, f in FAST_FILES if not (src / p / "test" / f).is_file()):
        raise pytest.UsageError(f"conftest.py's fast tier names test modules that do not exist: {', '.join(missing)}")
    for item in items:
        path = Path(str(item.fspath))
        if (path.parents[1].name, path.name) in FAST_FILES:
            item.add_marker(pytest.mark.fast)
