"""Security defaults of bin/env.sh: discovery on localhost only, an explicit domain id."""
from __future__ import annotations

import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def env_after_sourcing(**extra: str) -> dict[str, str]:
    """The environment a project command sees, starting from a clean one plus ``extra``."""
    script = f". '{REPO}/bin/env.sh' && env"
    out = subprocess.run(["env", "-i", "PATH=/usr/bin:/bin", *(f"{k}={v}" for k, v in extra.items()),
                          "bash", "-c", script], capture_output=True, text=True, check=True).stdout
    return dict(line.split("=", 1) for line in out.splitlines() if "=" in line)


def test_discovery_is_localhost_only_by_default():
    assert env_after_sourcing()["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"


def test_domain_id_is_explicit_even_when_nothing_is_configured():
    env = env_after_sourcing()
    assert env["ROS_DOMAIN_ID"].isdigit() and env["ROS_DOMAIN_ID"] != "0", "ROS' default domain 0 must not be used"


def test_wider_discovery_and_another_domain_only_when_asked_for():
    env = env_after_sourcing(AHIS_DISCOVERY_RANGE="SUBNET", AHIS_DOMAIN_ID="15")
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET" and env["ROS_DOMAIN_ID"] == "15"


def test_rmw_is_fixed_so_the_discovery_setting_applies():
    assert env_after_sourcing()["RMW_IMPLEMENTATION"] == "rmw_fastrtps_cpp"
