"""After `colcon build`, the executables run from the install tree exactly as `ros2 run` runs them:
the ament index names the package's prefix, and `<prefix>/lib/<pkg>/<exe>` is executed."""
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

WS = Path(__file__).resolve().parents[3]  # ros2_ws
ROS2_RUN = r'''
pkg=$1; exe=$2; shift 2
for prefix in ${AMENT_PREFIX_PATH//:/ }; do
  if [ -f "$prefix/share/ament_index/resource_index/packages/$pkg" ]; then exec "$prefix/lib/$pkg/$exe" "$@"; fi
done
echo "package $pkg not found" >&2; exit 1
'''


@pytest.fixture(scope="module")
def install(tmp_path_factory):
    base = tmp_path_factory.mktemp("colcon")
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}:{os.environ['PATH']}")
    proc = subprocess.run(
        ["colcon", "build", "--base-paths", str(WS / "src"), "--build-base", str(base / "build"),
         "--install-base", str(base / "install"), "--event-handlers", "console_cohesion-"],
        cwd=base, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return base / "install"


def ros2_run(install, *args, timeout=300):
    script = f". {install}/setup.sh && bash -c '{ROS2_RUN}' ros2_run " + " ".join(args)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH")}
    return subprocess.run(["bash", "-c", script], capture_output=True, text=True, timeout=timeout, env=env)


def test_every_package_is_in_the_ament_index(install):
    for pkg in ("bresa_msgs_py", "bresa_controller", "bresa_sim", "bresa_agent"):
        assert (install / pkg / "share/ament_index/resource_index/packages" / pkg).is_file()
        assert (install / pkg / "share" / pkg / "package.xml").is_file()
    assert (install / "bresa_agent/share/bresa_agent/config/nav.yaml").is_file()
    assert (install / "bresa_sim/share/bresa_sim/config/nav_layout.yaml").is_file()
    for exe in ("train", "compare", "bench"):
        assert os.access(install / "bresa_agent/lib/bresa_agent" / exe, os.X_OK)


def test_train_runs_from_the_install_tree(install, tmp_path):
    proc = ros2_run(install, "bresa_agent", "train", "--help")
    assert proc.returncode == 0 and "--method" in proc.stdout, proc.stderr
    out = tmp_path / "run"
    sets = " ".join(f"--set {s}" for s in ("offline.n_tuples=300", "agent.pretrain_steps=5", "agent.batch_size=16",
                                             "agent.hidden=[16,16]", "agent.learning_starts=8", "env.horizon=10",
                                             "agent.buffer_size=5000"))
    proc = ros2_run(install, "bresa_agent", "train", "--task nav --method bresa --episodes 1 --no-plots",
                    f"--out {out}", sets)
    assert proc.returncode == 0, proc.stderr
    assert json.loads((out / "summary.json").read_text())["runs"][0]["episodes"] == 1
    # the code that ran is the install tree's, not the source tree's
    where = subprocess.run(["bash", "-c", f". {install}/setup.sh && {sys.executable} -c "
                            "'import bresa_agent, bresa_sim.nav.layout as l; print(bresa_agent.__file__)'"],
                           capture_output=True, text=True, timeout=60)
    assert str(install) in where.stdout, where.stdout + where.stderr


def test_bad_input_from_the_install_tree_exits_2(install, tmp_path):
    proc = ros2_run(install, "bresa_agent", "train", f"--task nav --method nope --out {tmp_path / 'x'}")
    assert proc.returncode == 2 and "--method: invalid choice: 'nope'" in proc.stderr
    assert shutil.which("bash")


def _docker_excluded(path: str, patterns: list[str]) -> bool:
    """Whether the build context leaves ``path`` out, as Docker's .dockerignore matching does: a pattern
    matches the path or one of its parent folders, ``**`` any number of folders, ``*`` within one."""
    import re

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
    assert "RUN make install" in dockerfile and "make build" in dockerfile  # the Makefile's own steps
    # the shells import the venv's rclpy, messages and numpy 2 (the tested set), not /opt/ros/jazzy's
    # (built against Ubuntu's numpy 1.x), though its setup script puts them first: the image's python is 3.12
    # (in /etc/profile.d, which login shells read, and from .bashrc, which interactive ones do)
    profile = dockerfile[dockerfile.index("RUN printf"):dockerfile.index("> /etc/profile.d/bresa.sh")]
    assert profile.index("/opt/ros/jazzy/setup.bash") < profile.index("export PYTHONPATH=/bresa/.venv/lib/python3.12/site-packages:")
    assert "echo 'source /etc/profile.d/bresa.sh' >> /root/.bashrc" in dockerfile
    patterns = [line.strip() for line in (root / ".dockerignore").read_text().splitlines()
                if line.strip() and not line.startswith("#")]
    # what a checkout builds or runs stays out of the context: `COPY . .` must not overlay the image's venv
    for built in (".venv", ".venv/bin/python", "ros2_ws/build", "ros2_ws/install/setup.sh", "ros2_ws/log",
                  "runs/demo/bresa/summary.json", ".git", "ros2_ws/src/bresa_agent/bresa_agent/__pycache__/cli.pyc",
                  "ros2_ws/src/bresa_agent/bresa_agent.egg-info"):
        assert _docker_excluded(built, patterns), built
    for source in ("requirements.txt", "Makefile", "ros2_ws/src/bresa_agent/setup.py",
                   "ros2_ws/src/bresa_agent/bresa_agent/cli.py", "ros2_ws/src/bresa_sim/config/maze_layout.yaml",
                   "docker/Dockerfile", "README.md"):
        assert not _docker_excluded(source, patterns), source
