"""Each package's package.xml declares what its code imports (rosdep keys and ROS packages), and what has
no rosdep key is pinned in requirements.txt or, for an extra, requirements-extras.txt, which pip installs
(the Makefile and the Dockerfile)."""

import ast
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2]
REQUIREMENTS = SRC.parents[1] / "requirements.txt"
EXTRAS = SRC.parents[1] / "requirements-extras.txt"
PACKAGES = ("bresa_agent", "bresa_controller", "bresa_sim", "bresa_core", "bresa_msgs_py")
ROSDEP = {
    "numpy": "python3-numpy",
    "yaml": "python3-yaml",
    "torch": "python3-torch",
    "numba": "python3-numba",
    "scipy": "python3-scipy",
    "matplotlib": "python3-matplotlib",
    "tqdm": "python3-tqdm",
    "sqlalchemy": "python3-sqlalchemy",
    "pinocchio": "pinocchio",
    "argcomplete": "python3-argcomplete",
}
"""Imported module -> its rosdep key, where it is not a ROS package of the same name."""
PIP_ONLY = {
    "mujoco": "mujoco",
    "gymnasium": "gymnasium",
    "tensorboardX": "tensorboardX",
    "optuna": "optuna",
    "ray": "ray",
    "stable_baselines3": "stable-baselines3",
    "mcap": "mcap",
    "imageio": "imageio",
}
"""Imported module -> its pip requirement, for those with no rosdep key."""
ROS = {
    "rclpy",
    "std_msgs",
    "std_srvs",
    "sensor_msgs",
    "geometry_msgs",
    "rosgraph_msgs",
    "rcl_interfaces",
    "builtin_interfaces",
    "ament_index_python",
    "launch",
    "launch_ros",
    "rosidl_parser",
    "bresa_interfaces",
    *PACKAGES,
}


def imports(package: str) -> set[str]:
    root = SRC / package
    files = [*(root / package).rglob("*.py"), *(root / "launch").glob("*.py")]
    names = set()
    for path in files:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names.update(alias.name.split(".")[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
    return {name for name in names if name not in sys.stdlib_module_names and name != package}


BELOW = {
    "bresa_msgs_py": {"bresa_interfaces"},
    "bresa_core": {"bresa_msgs_py", "bresa_interfaces"},
    "bresa_controller": {"bresa_core", "bresa_msgs_py", "bresa_interfaces"},
    "bresa_sim": {"bresa_core", "bresa_msgs_py", "bresa_interfaces"},
    "bresa_agent": {"bresa_controller", "bresa_sim", "bresa_core", "bresa_msgs_py", "bresa_interfaces"},
}
"""Each package's packages below it, the only ones its code and its tests may import (docs/architecture.md's
drawing): no import points up or across."""


@pytest.mark.parametrize("package", PACKAGES)
def test_the_packages_import_one_way_in_their_code_and_their_tests(package):
    root = SRC / package
    for path in sorted([*(root / package).rglob("*.py"), *(root / "test").rglob("*.py")]):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
            if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            for name in (n.split(".")[0] for n in names):
                assert not name.startswith("bresa_") or name == package or name in BELOW[package], (
                    f"{path.relative_to(SRC)}:{node.lineno} imports {name}, which is not below {package}"
                )


@pytest.mark.parametrize("package", PACKAGES)
def test_package_xml_declares_what_the_code_imports(package):
    declared = {e.text for e in ET.parse(SRC / package / "package.xml").getroot() if e.tag in ("depend", "exec_depend")}
    pinned = {
        re.split(r"[=<>\[ ]", line)[0].lower()
        for path in (REQUIREMENTS, EXTRAS)
        for line in path.read_text().splitlines()
        if line.strip() and not line.startswith(("#", "-"))
    }
    for name in sorted(imports(package)):
        if name in PIP_ONLY:
            assert PIP_ONLY[name].lower() in pinned, (
                f"{package} imports {name}: pin {PIP_ONLY[name]} in requirements.txt or requirements-extras.txt"
            )
        else:
            assert name in ROS or name in ROSDEP, f"{package} imports {name}: give it a rosdep key or a pip pin here"
            assert ROSDEP.get(name, name) in declared, f"{package} imports {name}: declare {ROSDEP.get(name, name)}"


def test_the_agent_declares_the_blas_that_its_compiled_products_call():
    declared = {e.text for e in ET.parse(SRC / "bresa_agent" / "package.xml").getroot()}
    pinned = REQUIREMENTS.read_text()
    assert "python3-scipy" in declared and "\nscipy==" in pinned  # numba's np.dot needs scipy (not imported)


def test_the_core_declares_the_robot_model_it_loads():
    declared = {e.text for e in ET.parse(SRC / "bresa_core" / "package.xml").getroot()}
    assert "example-robot-data" in declared  # the Panda URDF and meshes (found by path, not imported)
