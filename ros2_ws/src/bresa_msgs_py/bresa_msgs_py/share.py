"""Where a package's installed data (``share/<pkg>/config``, ``launch``) lives.

After ``colcon build`` the data is in the install tree and found through the ament index; in a pip
editable install it is the package's source folder. Both are tried, in that order.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path


def share_dir(package: str) -> Path:
    """The ``share/<package>`` folder of an installed ROS 2 package, or its source folder."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            return Path(get_package_share_directory(package))
        except (PackageNotFoundError, ValueError, LookupError, OSError):
            pass
    except ImportError:
        pass
    spec = importlib.util.find_spec(package)
    if spec is None or spec.origin is None:
        raise FileNotFoundError(f"package {package!r} is not installed")
    source = Path(spec.origin).resolve().parent.parent
    if not (source / "package.xml").is_file():
        raise FileNotFoundError(f"no share directory for {package!r} (looked in the ament index and {source})")
    return source


def config_file(package: str, name: str) -> Path:
    """``share/<package>/config/<name>``; raises FileNotFoundError naming the path when missing."""
    path = share_dir(package) / "config" / name
    if not path.is_file():
        raise FileNotFoundError(f"config file {path} does not exist")
    return path
