"""ROS domain leases (ahis_bringup.domain): exclusive, and a just-released id rests (pure, no ROS)."""
from __future__ import annotations

import tempfile

import pytest

from ahis_bringup.domain import lease_domain


@pytest.fixture(autouse=True)
def private_lock_dir(tmp_path, monkeypatch):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))   # not the machine's real leases


def test_a_held_id_is_never_leased_twice():
    held = [lease_domain(low=1, high=3) for _ in range(3)]
    assert sorted(h.domain_id for h in held) == [1, 2, 3]
    with pytest.raises(RuntimeError, match="every ROS domain id 1-3 is held"):
        lease_domain(low=1, high=3)
    for h in held:
        h.release()


def test_a_just_released_id_is_taken_again_only_when_no_rested_one_is_free():
    first = lease_domain(low=1, high=2)
    first.release()
    second = lease_domain(low=1, high=2)          # the other id has rested (never used)
    assert second.domain_id != first.domain_id
    third = lease_domain(low=1, high=2)           # neither rested, one free: still leased
    assert third.domain_id == first.domain_id
    second.release()
    third.release()
