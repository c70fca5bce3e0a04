"""The one definition of limits, units and topics is self-consistent."""
from __future__ import annotations

import math

import pytest

from ahis_common import limits, model_units
from ahis_common.topics import SERVICES, TOPICS, by_name, recorded_topics, service, topic


def test_limits_are_the_rig_table_in_si():
    # RIG.md §6 in SI; tolerance: exact unit conversions, float rounding only.
    lim = limits.LIMIT_BY_NAME
    assert lim["actuator_displacement"].limit == pytest.approx(0.1)
    assert lim["motor_speed"].limit == pytest.approx(4000 * 2 * math.pi / 60)
    assert lim["volumetric_flow"].limit == pytest.approx(20e-3 / 60)
    assert lim["differential_pressure"].limit == pytest.approx(28e5)
    assert all(0 < x.warn < x.limit for x in limits.LIMITS)


def test_flow_limit_binds_the_motor_speed():
    flow_speed = limits.LIMIT_BY_NAME["volumetric_flow"].limit / limits.ACTUATOR_AREA_M2
    assert limits.MAX_MOTOR_SPEED_RAD_S == pytest.approx(limits.motor_speed_from_actuator_speed(flow_speed))
    assert limits.MAX_MOTOR_SPEED_RAD_S < limits.LIMIT_BY_NAME["motor_speed"].limit


def test_monitored_quantities_follow_rig_section_5():
    q = limits.monitored_quantities(0.01, 0.1, 10e5)
    assert q["axial_load"] == pytest.approx(10e5 * 1.2e-3)
    assert q["mechanical_power"] == pytest.approx(10e5 * 1.2e-3 * 0.1)
    assert q["motor_speed"] == pytest.approx(0.1 / 5e-3 * 2 * math.pi)
    assert q["motor_torque"] == pytest.approx(1200 * 5e-3 / (2 * math.pi * 0.9))


def test_command_unit_reproduces_identified_velocity_gain():
    # one research command unit in steady state moves the actuator at 5.95/10.96 mm/s, retracting
    speed_m_s = limits.actuator_speed_from_motor_speed(model_units.motor_speed_from_command_units(1.0))
    assert speed_m_s == pytest.approx(-5.95 / 10.96 * 1e-3, rel=1e-12)
    assert model_units.command_units_from_motor_speed(model_units.motor_speed_from_command_units(2.5)) == pytest.approx(2.5)


def test_topics_are_unique_and_typed():
    names = [t.name for t in TOPICS.values()]
    assert len(names) == len(set(names))
    assert by_name("/sensors/lvdt").key == "lvdt"
    assert topic("clock") not in recorded_topics()
    for t in TOPICS.values():
        assert t.msg_class.__name__ == t.type_name.rsplit("/", 1)[-1]
        assert t.qos.as_rosbag2()["depth"] == t.qos.depth
    for key in SERVICES:
        name, cls = service(key)
        assert name.startswith("/") and hasattr(cls, "Request")
    with pytest.raises(KeyError, match="known"):
        topic("nope")
