"""bin/setup stops with a message naming what the machine lacks."""
from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SETUP = REPO / "bin" / "setup"


def _bin_with(tmp_path: Path, tools: list[str]) -> Path:
    d = tmp_path / "bin"
    d.mkdir()
    for tool in tools:
        real = shutil.which(tool)
        if real:
            (d / tool).symlink_to(real)
    return d


BASE_TOOLS = ["bash", "dirname", "cat", "sha256sum", "cut", "env", "readlink", "mkdir", "ln", "date", "rm",
              "find", "sort", "xargs", "head", "ls", "paste", "tail"]


def test_setup_without_python311_says_so(tmp_path):
    path = _bin_with(tmp_path, BASE_TOOLS + ["cmake", "cc", "c++", "make"])
    res = subprocess.run(["bash", str(SETUP)], capture_output=True, text=True,
                         env={"PATH": str(path), "HOME": str(tmp_path), "AHIS_PYTHON_SEARCH": "python3.11"}, timeout=60)
    assert res.returncode != 0
    assert "Python 3.11 not found" in res.stderr


def test_setup_with_wrong_python_says_so(tmp_path):
    path = _bin_with(tmp_path, BASE_TOOLS)
    res = subprocess.run(["bash", str(SETUP)], capture_output=True, text=True,
                         env={"PATH": str(path), "HOME": str(tmp_path), "AHIS_PYTHON": "/bin/false"}, timeout=60)
    assert res.returncode != 0 and "is not Python 3.11" in res.stderr


def test_setup_without_cmake_says_so(tmp_path):
    py = subprocess.run(["python3.11", "-c", "import sys; print(sys.executable)"], capture_output=True, text=True).stdout.strip()
    path = _bin_with(tmp_path, BASE_TOOLS + ["cc", "c++", "make"])
    res = subprocess.run(["bash", str(SETUP)], capture_output=True, text=True,
                         env={"PATH": str(path), "HOME": str(tmp_path), "AHIS_PYTHON": py}, timeout=60)
    assert res.returncode != 0
    assert "'cmake' not found" in res.stderr and "C/C++ compiler" in res.stderr
