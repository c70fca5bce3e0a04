"""Builds the firmware's host build (CMake + the system C++ compiler) once per test session.

Into firmware/build/host (git-ignored), from the project's own files only; an
up-to-date build costs a second. The build's output is shown when it fails.
"""
from __future__ import annotations

import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
FIRMWARE = REPO / "firmware"
BUILD = FIRMWARE / "build" / "host"


@dataclass(frozen=True)
class FirmwareBuild:
    build_dir: Path
    core_tests: Path
    codec: Path
    host: Path
    core_library: Path


def build_firmware() -> FirmwareBuild:
    cmake = shutil.which("cmake")
    if cmake is None:
        pytest.fail("cmake not found: the firmware's host build needs CMake and a C++17 compiler "
                    "(apt-get install cmake g++)")
    for step in ([cmake, "-S", str(FIRMWARE), "-B", str(BUILD), "-DCMAKE_BUILD_TYPE=Release"],
                 [cmake, "--build", str(BUILD), "-j2"]):
        res = subprocess.run(step, capture_output=True, text=True)
        if res.returncode != 0:
            pytest.fail(f"firmware build step failed: {' '.join(step)}\n{res.stdout[-4000:]}\n{res.stderr[-4000:]}")
    return FirmwareBuild(BUILD, BUILD / "fw_core_tests", BUILD / "fw_codec", BUILD / "ahis_fw_host",
                         BUILD / "libahis_fw_core.a")


@pytest.fixture(scope="session")
def firmware_build() -> FirmwareBuild:
    return build_firmware()


class Codec:
    """The firmware's framing, driven line by line (firmware/host/fw_codec.cpp)."""

    def __init__(self, path: Path):
        self.proc = subprocess.Popen([str(path)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1)

    def ask(self, line: str) -> str:
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()
        return self.proc.stdout.readline().strip()

    def feed(self, data: bytes) -> list[tuple]:
        """Frames the current decoder completes from ``data``, as tuples of ints."""
        self.proc.stdin.write(f"feed {data.hex()}\n")
        self.proc.stdin.flush()
        frames = []
        while True:
            line = self.proc.stdout.readline().strip()
            if line == "end":
                return frames
            kind, *nums = line.split()[1:]
            frames.append((kind, *map(int, nums)))

    def stats(self) -> dict[str, int]:
        words = self.ask("stats").split()[1:]
        return {k: int(v) for k, v in (w.split("=") for w in words)}

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=5)


@pytest.fixture
def codec(firmware_build):
    c = Codec(firmware_build.codec)
    yield c
    c.close()
