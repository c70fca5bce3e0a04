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


def test_nodes_create_the_rig_names_relative_and_the_graph_wide_ones_absolute():
    from ahis_common.topics import ACTIONS, SERVICES, TOPICS, relative
    graph_wide = {t.name for t in TOPICS.values() if t.graph_wide}
    assert graph_wide == {"/clock", "/diagnostics", "/ahis/node_ready"}
    for t in TOPICS.values():
        assert t.name.startswith("/")                       # the root-namespace name, as bags record it
        assert t.ros_name == (t.name if t.graph_wide else t.name[1:])
    assert all(not relative(name).startswith("/") for name, _type in [*SERVICES.values(), *ACTIONS.values()])


@pytest.mark.parametrize("given, env, expected", [
    (None, "", "/"), ("", "rig_a", "/"), (None, "rig_a", "/rig_a"), ("/lab/rig_b/", "", "/lab/rig_b"),
    ("rig_a", "other", "/rig_a"),
])
def test_the_graph_namespace_comes_from_the_option_then_the_environment(monkeypatch, given, env, expected):
    from ahis_common.topics import NAMESPACE_ENV, graph_namespace, namespace_remaps
    monkeypatch.setenv(NAMESPACE_ENV, env)
    assert graph_namespace(given) == expected
    remaps = namespace_remaps(expected)
    assert remaps == ([] if expected == "/" else ["-r", f"__ns:={expected}", "-r", f"/clock:={expected}/clock"])


@pytest.mark.parametrize("bad", ["9rig", "rig-a", "rig a", "a//b", "ä"])
def test_a_namespace_ros_refuses_is_refused_naming_the_segment(bad):
    from ahis_common.topics import graph_namespace
    with pytest.raises(ValueError, match="must start with a letter"):
        graph_namespace(bad)
