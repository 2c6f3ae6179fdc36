"""The layered requirements: every package module imports with the runtime set alone (an extra that
leaks into one fails here), every direct import is pinned, and requirements.lock holds the pins."""

import importlib.metadata as md
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parents[4]
SRC = ROOT / "ros2_ws" / "src"
PACKAGES = ("bresa_msgs_py", "bresa_controller", "bresa_sim", "bresa_agent")
RUNTIME, EXTRAS, DEV = (ROOT / name for name in ("requirements.txt", "requirements-extras.txt", "requirements-dev.txt"))
BUILD = ROOT / "requirements-build.txt"
FROM_APT = ROOT / "docker" / "ros-from-apt.txt"
LOCKED = (RUNTIME, BUILD, EXTRAS, DEV)
"""The files whose pins requirements.lock holds: those `make lock` compiles and the ones they include."""


def pins(path: Path) -> dict[str, str]:
    """{canonical name: version} of a requirements file's ``name==version`` lines (``-r`` lines left out)."""
    out = {}
    for line in path.read_text().splitlines():
        line = line.split("#")[0].strip()
        if line and not line.startswith("-"):
            req = Requirement(line)
            (spec,) = req.specifier
            assert spec.operator == "==", f"{path.name}: {line} is not pinned"
            out[canonicalize_name(req.name)] = spec.version
    return out


def closure(names) -> set[str]:
    """The installed distributions ``names`` need, themselves included (markers evaluated, extras not taken)."""
    seen, todo = set(), [canonicalize_name(n) for n in names]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        try:
            requires = md.distribution(name).requires or []
        except md.PackageNotFoundError:
            continue
        for text in requires:
            req = Requirement(text)
            if req.marker is None or req.marker.evaluate({"extra": ""}):
                todo.append(canonicalize_name(req.name))
    return seen


def extra_modules() -> set[str]:
    """Top-level import names that only the extras and dev tools bring (not the runtime's closure)."""
    runtime = closure(pins(RUNTIME))
    only_extra = closure([*pins(EXTRAS), *pins(DEV)]) - runtime
    provided: dict[str, set[str]] = {}
    for module, dists in md.packages_distributions().items():
        for dist in dists:
            provided.setdefault(canonicalize_name(dist), set()).add(module)
    runtime_modules = set().union(*(provided.get(d, set()) for d in runtime))
    return set().union(*(provided.get(d, set()) for d in only_extra)) - runtime_modules


BLOCK_AND_IMPORT = r'''
import importlib, importlib.abc, json, os, pkgutil, sys
blocked, packages = set(json.loads(sys.argv[1])), json.loads(sys.argv[2])
sys.path[:0] = [os.path.dirname(path) for path in packages.values()]  # (where the editable installs point)

class Block(importlib.abc.MetaPathFinder):
    """As if the extras were not installed."""
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in blocked:
            raise ModuleNotFoundError(f"No module named {name!r} (an extra)", name=name)
        return None

sys.meta_path.insert(0, Block())
try:
    import optuna  # noqa: F401
    sys.exit("the blocker let optuna through")
except ModuleNotFoundError:
    pass
failed, count = {}, 0
for package, path in packages.items():
    for info in pkgutil.walk_packages([path], prefix=package + "."):
        count += 1
        try:
            importlib.import_module(info.name)
        except Exception as exc:
            failed[info.name] = f"{type(exc).__name__}: {exc}"
print(json.dumps({"modules": count, "failed": failed}))
'''


def _import_all(blocked: set[str], paths: dict[str, str]) -> dict:
    """{"modules": how many, "failed": {module: error}} of importing every module under ``paths`` in a
    process where the ``blocked`` top-level names do not import."""
    proc = subprocess.run(
        [sys.executable, "-c", BLOCK_AND_IMPORT, json.dumps(sorted(blocked)), json.dumps(paths)],
        capture_output=True,
        text=True,
        timeout=900,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_every_package_module_imports_with_the_runtime_set_alone():
    blocked = extra_modules()
    assert {"ray", "optuna", "sqlalchemy", "stable_baselines3", "ruff"} <= blocked  # (pytest: colcon needs it)
    assert not blocked & {"numpy", "torch", "gymnasium", "matplotlib", "mujoco", "rclpy", "yaml", "mcap"}
    result = _import_all(blocked, {p: str(SRC / p / p) for p in PACKAGES})
    assert result["modules"] > 50 and result["failed"] == {}


def test_the_check_finds_an_extra_imported_at_module_level(tmp_path):
    package = tmp_path / "leaky"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "fine.py").write_text("import numpy\n")
    (package / "tuner.py").write_text("import numpy\nfrom optuna.samplers import TPESampler\n")
    (package / "lazy.py").write_text("def tune():\n    import optuna\n")
    result = _import_all(extra_modules(), {"leaky": str(package)})
    assert result["modules"] == 3 and list(result["failed"]) == ["leaky.tuner"]
    assert "No module named 'optuna" in result["failed"]["leaky.tuner"]


IMPORT = re.compile(r"^\s*(?:import|from)\s+([A-Za-z_][A-Za-z0-9_]*)", re.M)


def test_every_third_party_import_is_pinned():
    """Each distribution a package module or test imports from is pinned in one of the three files, at the
    version installed (the ROS messages come with the pinned rclpy and common_interfaces wheels). In the Docker
    image ROS and Pinocchio are apt's, not wheels, and numpy is at docker/ros-from-apt.txt's version."""
    pinned = {**pins(RUNTIME), **pins(EXTRAS), **pins(DEV)}
    dists = md.packages_distributions()
    from_apt = pins(FROM_APT) if os.environ.get("BRESA_ROS_FROM_APT") else None  # (set in docker/Dockerfile)

    def apt(owners: set[str]) -> bool:  # the image's own: every owner installed under /opt/ros or /usr
        return all(str(md.distribution(o).locate_file("")).startswith(("/opt/ros/", "/usr/")) for o in owners)

    ros_wheels = closure([n for n in pinned if n.startswith("ros-jazzy-")])
    first_party = set(PACKAGES) | {p.stem for p in SRC.glob("*/test/*.py")}
    missing = {}
    for path in SRC.glob("*/**/*.py"):
        if "egg-info" in str(path) or "/build/" in str(path):
            continue
        for module in set(IMPORT.findall(path.read_text())):
            if module in sys.stdlib_module_names or module in first_party or module.startswith("bresa_"):
                continue
            owners = {canonicalize_name(d) for d in dists.get(module, [])}
            if not owners:
                continue  # (a module that this machine lacks: a test skips without it)
            if not owners & set(pinned) and not owners & ros_wheels and not (from_apt is not None and apt(owners)):
                missing[module] = sorted(owners)
    assert missing == {}
    for name, pin in pinned.items():
        if from_apt is not None and name == "pin":
            continue  # the image's Pinocchio: apt's ros-jazzy-pinocchio
        if from_apt is not None and name.startswith("ros-jazzy-"):
            with pytest.raises(md.PackageNotFoundError):  # one ROS stack in the image: apt's, no wheel beside it
                md.version(name)
            continue
        installed, pin = md.version(name), (from_apt or {}).get(name, pin)
        assert installed.split("+")[0] == pin, f"{name}: pinned {pin}, installed {installed}"


def _imports(tests: bool) -> set[str]:
    """Top-level names the packages' modules (or, with ``tests``, their tests) import."""
    names: set[str] = set()
    for path in SRC.glob("*/**/*.py"):
        if "egg-info" in str(path) or "/build/" in str(path) or ("/test/" in str(path)) != tests:
            continue
        names.update(IMPORT.findall(path.read_text()))
    return names


def test_what_only_the_tests_import_is_not_in_the_runtime():
    """A distribution that no package module imports, only a test, belongs in requirements-dev.txt."""
    dists, runtime = md.packages_distributions(), set(pins(RUNTIME))
    only_tests = _imports(tests=True) - _imports(tests=False)
    assert {m for m in only_tests if {canonicalize_name(d) for d in dists.get(m, [])} & runtime} == set()


def _lock_inputs() -> set[str]:
    """The requirement files the Makefile's ``lock`` recipe compiles, with those they include (``-r``)."""
    recipe = re.search(r"^lock:.*\n((?:\t.*\n)+)", (ROOT / "Makefile").read_text(), re.M).group(1)
    names = set(re.findall(r"(requirements[\w-]*\.txt)", recipe.split(" -o ")[0]))
    todo = list(names)
    while todo:
        for line in (ROOT / todo.pop()).read_text().splitlines():
            if line.startswith("-r ") and (included := line.split()[1]) not in names:
                names.add(included)
                todo.append(included)
    return names


def test_the_lock_check_covers_every_file_make_lock_compiles():
    assert _lock_inputs() == {p.name for p in LOCKED}
    assert {"requirements.txt", "requirements-build.txt", "requirements-dev.txt"} <= _lock_inputs()


def test_the_lock_holds_every_pin_with_hashes():
    lock = ROOT / "requirements.lock"
    if not lock.is_file():
        pytest.fail("requirements.lock is missing: `make lock` writes it")
    text = lock.read_text()
    locked = {canonicalize_name(m[0]): m[1] for m in re.findall(r"^([A-Za-z0-9_.\-]+)==([^\s;\\]+)", text, re.M)}
    for path in LOCKED:
        for name, pin in pins(path).items():
            assert locked.get(name) == pin, f"{path.name} pins {name}=={pin}, requirements.lock has {locked.get(name)}"
    entries = re.split(r"\n(?=[A-Za-z0-9])", text.split("\n", 2)[2])
    assert all("--hash=sha256:" in entry for entry in entries if "==" in entry.split("\n")[0])
