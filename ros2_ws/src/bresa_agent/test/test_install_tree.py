"""After `colcon build`, the executables run from the install tree exactly as `ros2 run` runs them:
the ament index names the package's prefix, and `<prefix>/lib/<pkg>/<exe>` is executed."""

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from ros_domains import ros_domain

WS = Path(__file__).resolve().parents[3]  # ros2_ws
ROS2_RUN = r"""
pkg=$1; exe=$2; shift 2
for prefix in ${AMENT_PREFIX_PATH//:/ }; do
  if [ -f "$prefix/share/ament_index/resource_index/packages/$pkg" ]; then exec "$prefix/lib/$pkg/$exe" "$@"; fi
done
echo "package $pkg not found" >&2; exit 1
"""


@pytest.fixture(scope="module")
def install(tmp_path_factory):
    base = tmp_path_factory.mktemp("colcon")
    env = dict(
        os.environ,
        PATH=f"{Path(sys.executable).parent}:{os.environ['PATH']}",
        AMENT_PREFIX_PATH=sys.prefix,
        CMAKE_PREFIX_PATH=sys.prefix,
    )  # as the Makefile builds it
    proc = subprocess.run(
        [
            "colcon",
            "build",
            "--base-paths",
            str(WS / "src"),
            "--build-base",
            str(base / "build"),
            "--install-base",
            str(base / "install"),
            "--event-handlers",
            "console_cohesion-",
        ],
        cwd=base,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return base / "install"


def ros2_run(install, *args, timeout=300):
    script = f". {install}/setup.sh && bash -c '{ROS2_RUN}' ros2_run " + " ".join(args)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH")}
    return subprocess.run(["bash", "-c", script], capture_output=True, text=True, timeout=timeout, env=env)


def test_every_package_is_in_the_ament_index(install):
    for pkg in ("bresa_msgs_py", "bresa_core", "bresa_controller", "bresa_sim", "bresa_agent", "bresa_interfaces"):
        assert (install / pkg / "share/ament_index/resource_index/packages" / pkg).is_file()
        assert (install / pkg / "share" / pkg / "package.xml").is_file()
    assert (install / "bresa_agent/share/bresa_agent/config/nav.yaml").is_file()
    assert (install / "bresa_sim/share/bresa_sim/config/nav_layout.yaml").is_file()
    for exe in ("train", "compare", "bench"):
        assert os.access(install / "bresa_agent/lib/bresa_agent" / exe, os.X_OK)


ROUND_TRIP = r"""
import time
import rclpy
from rclpy.node import Node
from bresa_interfaces.msg import ActionResult, ReflexEvent
rclpy.init()
node = Node("interfaces_round_trip")
got = []
node.create_subscription(ReflexEvent, "/bresa/test_reflex", got.append, 10)
pub = node.create_publisher(ReflexEvent, "/bresa/test_reflex", 10)
sent = ReflexEvent(seq=7, risk=0.62, minor_action=[0.002, 0.0, 300.0, 650.0], executed_action=[0.01, 0.0, 300.0, 650.0])
sent.header.frame_id = "fr3_link0"
deadline = time.monotonic() + 60
while not got and time.monotonic() < deadline:
    pub.publish(sent)
    rclpy.spin_once(node, timeout_sec=0.1)
m = got[0]
print(m.seq, m.risk, m.minor_action.tolist(), m.header.frame_id, ActionResult.REFLEX)
"""


def test_the_typed_interfaces_build_and_travel_over_dds(install):
    """bresa_interfaces, built by colcon with ament_cmake and rosidl's generators from the PyPI wheels,
    loads from the install tree and a ReflexEvent round-trips over Fast DDS (loopback, its own domain)."""
    for name in ("ActionCommand", "ReflexEvent", "ActionResult", "CriticUpdate"):
        assert (install / "bresa_interfaces/share/bresa_interfaces/msg" / f"{name}.msg").is_file()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH")}
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=ros_domain(37))
    proc = subprocess.run(
        ["bash", "-c", f'. {install}/setup.sh && {sys.executable} -c "$0"', ROUND_TRIP],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["7", "0.62", "[0.002,", "0.0,", "300.0,", "650.0]", "fr3_link0", "2"]


def test_the_typed_interfaces_load_unsourced_from_the_python_path(install):
    """The venv's way (make build's .pth file): the generated package on the Python path and nothing
    sourced, so no LD_LIBRARY_PATH names the install tree. The libraries find each other by RUNPATH, and
    the type support dispatch finds the Fast DDS one already loaded (bresa_interfaces/CMakeLists.txt)."""
    site = install / "bresa_interfaces/lib" / f"python{sys.version_info[0]}.{sys.version_info[1]}" / "site-packages"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH", "LD_LIBRARY_PATH")}
    env = {k: v for k, v in env.items() if k != "_ROS_WHEELS_BOOTSTRAP_COMPLETE"}  # (the wheels' own path, afresh)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=ros_domain(37), PYTHONPATH=str(site))
    proc = subprocess.run([sys.executable, "-c", ROUND_TRIP], capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["7", "0.62", "[0.002,", "0.0,", "300.0,", "650.0]", "fr3_link0", "2"]


def test_train_runs_from_the_install_tree(install, tmp_path):
    proc = ros2_run(install, "bresa_agent", "train", "--help")
    assert proc.returncode == 0 and "--method" in proc.stdout, proc.stderr
    out = tmp_path / "run"
    sets = " ".join(
        f"--set {s}"
        for s in (
            "offline.n_tuples=300",
            "agent.pretrain_steps=5",
            "agent.batch_size=16",
            "agent.hidden=[16,16]",
            "agent.learning_starts=8",
            "env.horizon=10",
            "agent.buffer_size=5000",
        )
    )
    proc = ros2_run(
        install, "bresa_agent", "train", "--task nav --method bresa --episodes 1 --no-plots", f"--out {out}", sets
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads((out / "summary.json").read_text())["runs"][0]["episodes"] == 1
    # the code that ran is the install tree's, not the source tree's
    where = subprocess.run(
        [
            "bash",
            "-c",
            f". {install}/setup.sh && {sys.executable} -c "
            "'import bresa_agent, bresa_sim.nav.layout as l; print(bresa_agent.__file__)'",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert str(install) in where.stdout, where.stdout + where.stderr


def test_bad_input_from_the_install_tree_exits_2(install, tmp_path):
    proc = ros2_run(install, "bresa_agent", "train", f"--task nav --method nope --out {tmp_path / 'x'}")
    assert proc.returncode == 2 and "--method: invalid choice: 'nope'" in proc.stderr
    assert shutil.which("bash")


def _docker_excluded(path: str, patterns: list[str]) -> bool:
    """Whether the build context leaves ``path`` out, as Docker's .dockerignore matching does: a pattern
    matches the path or one of its parent folders, ``**`` any number of folders, ``*`` within one."""

    def regex(pattern):
        out = ""
        for part in re.split(r"(\*\*/?|\*|\?)", pattern.strip("/")):
            out += {"**/": "(?:.*/)?", "**": ".*", "*": "[^/]*", "?": "[^/]"}.get(part, re.escape(part))
        return re.compile(out + "(?:/.*)?")

    excluded = False
    for p in patterns:
        negate = p.startswith("!")
        if regex(p.lstrip("!")).fullmatch(path):
            excluded = not negate
    return excluded


def test_the_docker_image_builds_with_the_makefiles_steps_from_the_sources_only():
    root = WS.parent
    dockerfile = (root / "docker" / "Dockerfile").read_text()
    assert "FROM ros:jazzy-ros-base" in dockerfile
    # one ROS stack, the image's /opt/ros/jazzy with its Pinocchio (docker/README.md): the venv sees it through its
    # system site packages, gets none of requirements.txt's PyPI ROS wheels, numpy or pin, and holds numpy at what
    # the image's ROS built with; the rest (example-robot-data, robot models only, among it) from PyPI, torch's CPU
    assert "python3 -m venv --system-site-packages .venv" in dockerfile
    apt = dockerfile[dockerfile.index("apt-get install") : dockerfile.index("rm -rf /var/lib/apt/lists")]
    assert "ros-jazzy-pinocchio" in apt and "python3-numpy" in apt
    (dropped,) = re.findall(r"grep -v -E '([^']+)' requirements\.txt > /tmp/requirements-image\.txt", dockerfile)
    kept = [line for line in (root / "requirements.txt").read_text().splitlines() if not re.match(dropped, line)]
    names = {re.split(r"[\[=]", line)[0] for line in kept if line and not line.startswith("#")}
    assert not {"numpy", "pin"} & names and not [name for name in names if name.startswith("ros-jazzy-")]
    assert {"torch", "example-robot-data", "mujoco", "colcon-common-extensions"} <= names
    assert "-r /tmp/requirements-image.txt -r requirements-dev.txt" in dockerfile
    assert (
        "-c docker/ros-from-apt.txt" in dockerfile
        and "PIP_EXTRA_INDEX_URL=https://download.pytorch.org/whl/cpu" in dockerfile
    )
    assert "numpy==1.26.4" in (root / "docker/ros-from-apt.txt").read_text()
    # the Makefile's own build, its pip stamps touched first (their rules would install numpy 2, pin and the ROS
    # wheels); every stamp again after the last COPY, so that `make demo` / `make test` in the image build nothing
    stamps = re.findall(r"^(\$\(VENV\)/\.[\w-]+|ros2_ws/install/\.built):", (root / "Makefile").read_text(), re.M)
    stamps = [stamp.replace("$(VENV)", ".venv") for stamp in stamps]
    assert sorted(stamps) == [".venv/.installed", ".venv/.installed-dev", ".venv/.interfaces", "ros2_ws/install/.built"]
    build = dockerfile.index("source /opt/ros/jazzy/setup.bash && make build")
    assert dockerfile.index("touch .venv/.installed .venv/.installed-dev") < build
    last = dockerfile[dockerfile.rindex("COPY . .") :]
    touched = last[last.index("RUN touch") : last.index("\n", last.index("RUN touch"))].split()
    assert set(stamps) <= set(touched) and touched.index(".venv/.installed") < touched.index("ros2_ws/install/.built")
    profile = dockerfile[dockerfile.index("RUN printf") : dockerfile.index("> /etc/profile.d/bresa.sh")]
    assert (
        profile.index("/opt/ros/jazzy/setup.bash")
        < profile.index("/bresa/.venv/bin/activate")
        < profile.index("/bresa/ros2_ws/install/setup.bash")
    )
    assert "PYTHONPATH" not in profile  # nothing reordered by hand
    assert 'ENTRYPOINT ["/entrypoint.sh"]' in dockerfile
    assert "source /etc/profile.d/bresa.sh" in (root / "docker/entrypoint.sh").read_text()
    patterns = [
        line.strip()
        for line in (root / ".dockerignore").read_text().splitlines()
        if line.strip() and not line.startswith("#")
    ]
    # what a checkout builds or runs stays out of the context: `COPY . .` must not overlay the image's venv
    for built in (
        ".venv",
        ".venv/bin/python",
        "ros2_ws/build",
        "ros2_ws/install/setup.sh",
        "ros2_ws/log",
        "runs/demo/bresa/summary.json",
        ".git",
        "ros2_ws/src/bresa_agent/bresa_agent/__pycache__/cli.pyc",
        "ros2_ws/src/bresa_agent/bresa_agent.egg-info",
    ):
        assert _docker_excluded(built, patterns), built
    for source in (
        "requirements.txt",
        "Makefile",
        "ros2_ws/src/bresa_agent/setup.py",
        "ros2_ws/src/bresa_agent/bresa_agent/cli.py",
        "ros2_ws/src/bresa_sim/config/maze_layout.yaml",
        "docker/Dockerfile",
        "README.md",
    ):
        assert not _docker_excluded(source, patterns), source
