"""Where the Panda URDF comes from: the example-robot-data wheel's share directory, found without asking Pinocchio
where it lives (the Docker image takes Pinocchio from ROS's apt and example-robot-data from PyPI), else a ROS
prefix on AMENT_PREFIX_PATH."""

import importlib.metadata
import os
from pathlib import Path

import pytest

from bresa_core.robot_model import example_robot_data_dir, panda_urdf_path

NOT_INSTALLED = "bresa-no-such-distribution"


def _ros_prefix(root: Path) -> Path:
    """A prefix laid out as a ROS install of example-robot-data: ``share/example-robot-data/robots/...``."""
    urdf = root / "share" / "example-robot-data" / "robots" / "panda_description" / "urdf" / "panda.urdf"
    urdf.parent.mkdir(parents=True)
    urdf.write_text("<robot name='panda'/>")
    return root


def test_the_wheel_s_share_directory_holds_the_panda_the_wheel_installed():
    wheel = importlib.metadata.distribution("example-robot-data")
    path = example_robot_data_dir()
    assert path == Path(wheel.locate_file("cmeel.prefix/share/example-robot-data"))
    recorded = {str(file) for file in wheel.files}
    assert "cmeel.prefix/share/example-robot-data/robots/panda_description/urdf/panda.urdf" in recorded
    assert panda_urdf_path() == path / "robots" / "panda_description" / "urdf" / "panda.urdf"
    assert panda_urdf_path().is_file()


def test_the_wheel_comes_before_a_ros_prefix(tmp_path):
    ros = _ros_prefix(tmp_path / "ros")
    assert example_robot_data_dir(str(ros)) == example_robot_data_dir("")
    assert example_robot_data_dir(str(ros)) != ros / "share" / "example-robot-data"


def test_without_the_wheel_the_first_ros_prefix_that_has_it_serves(tmp_path):
    empty, first, second = tmp_path / "empty", _ros_prefix(tmp_path / "first"), _ros_prefix(tmp_path / "second")
    empty.mkdir()
    prefixes = os.pathsep.join(["", str(empty), str(first), str(second)])
    assert example_robot_data_dir(prefixes, NOT_INSTALLED) == first / "share" / "example-robot-data"


def test_the_default_prefixes_are_ament_prefix_path(tmp_path, monkeypatch):
    ros = _ros_prefix(tmp_path / "ros")
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(ros))
    assert example_robot_data_dir(distribution=NOT_INSTALLED) == ros / "share" / "example-robot-data"


def test_nowhere_names_where_it_looked(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"example-robot-data not found \(looked in .*empty.*\)"):
        example_robot_data_dir(str(tmp_path / "empty"), NOT_INSTALLED)
    with pytest.raises(FileNotFoundError, match=r"looked in \[\]"):
        example_robot_data_dir("", NOT_INSTALLED)
