"""Where the project's files are: repository root, colcon install tree, package share dirs.

Pure Python (no rclpy). Every package that needs another package's installed
files (config/, launch/) asks here, so no package imports ``ahis_bringup`` for it.
"""
from __future__ import annotations

import os
from pathlib import Path


def project_root() -> Path:
    """The repository root (AHIS_ROOT from bin/env.sh, else found from this file)."""
    env = os.environ.get("AHIS_ROOT")
    if env:
        return Path(env)
    here = Path(__file__).resolve()
    for parent in here.parents:
        if (parent / "bin" / "env.sh").exists():
            return parent
    raise RuntimeError("cannot find the project root; run through bin/ahis")


def install_dir() -> Path:
    """The colcon install tree of ``ros2_ws``."""
    return project_root() / "ros2_ws" / "install"


def executable_path(package: str, executable: str) -> Path:
    """The installed console script ``install/<pkg>/lib/<pkg>/<exe>`` (what ``ros2 run`` runs)."""
    path = install_dir() / package / "lib" / package / executable
    if not path.exists():
        raise FileNotFoundError(f"{package}/{executable} is not installed at {path} (run bin/setup)")
    return path


def share_dir(package: str) -> Path:
    """The package's share directory (installed config/ and launch/), via the ament index."""
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory(package))
    except Exception:  # noqa: BLE001 - not on the index: the workspace's install tree
        return install_dir() / package / "share" / package


def config_dir(package: str) -> Path:
    """The package's installed ``share/<pkg>/config``, else its source ``ros2_ws/src/<pkg>/config``."""
    installed = share_dir(package) / "config"
    if installed.is_dir():
        return installed
    return project_root() / "ros2_ws" / "src" / package / "config"
