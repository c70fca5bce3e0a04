"""Every node of the running emulated graph through rclpy's parameter client (what ``ros2 param``
uses underneath): ``list`` gives the declared keys of the README table, ``describe`` their types
and read-only flags, ``get`` the installed params files' values under a graph params file's
(``ahis up --params-file``); a read-only key and an undeclared name refuse a set; a writable key
refuses NaN and out-of-range values with the reason, and a good value is applied and read back
(issue 16); the safety monitor's new trip fraction shows in the trip levels its status publishes."""
from __future__ import annotations

import array
import ast
import math

import pytest
import rclpy

from ahis_bringup import parameter_table
from ahis_common.ros import subscription
from harness import wait_until
from timeouts import DISCOVERY_S, SERVICE_CALL_S

pytestmark = [pytest.mark.ros, pytest.mark.solo]

NODES = ("plant", "lvdt_sensor", "pressure_sensor", "roll_actuator", "compensator", "safety_monitor",
         "recorder", "sweep_manager")
ROS_OWN = {"use_sim_time", "start_type_description_service"}
"""Parameters rclpy declares on every node itself."""
WRITABLE = {("compensator", "watchdog_s"): (0.08, (math.nan, -0.1)),
            ("safety_monitor", "trip_fraction"): (0.92, (math.nan, 1.5, 0.5))}
"""(node, key) → (a good value, bad values) of every key writable at run time; the table must list
exactly these as writable, so a new writable key is tested here too."""


def _python(value):
    from rclpy.parameter import parameter_value_to_python
    v = parameter_value_to_python(value)
    return list(v) if isinstance(v, (array.array, tuple, list)) else v


GRAPH_PARAMS = """\
plant:
  ros__parameters:
    seed: 9
compensator:
  ros__parameters:
    status_rate_hz: 40.0
/**:
  ros__parameters:
    use_sim_time: false
"""
"""A graph params file: what it sets, every node's get must show (the rest: the installed files')."""
SET_BY_GRAPH_FILE = {("plant", "seed"): 9, ("compensator", "status_rate_hz"): 40.0}


def test_every_node_lists_describes_and_gets_its_declared_parameters(launcher, ros_node, tmp_path):
    from rcl_interfaces.msg import ParameterType as T
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    graph_file = tmp_path / "rig.yaml"
    graph_file.write_text(GRAPH_PARAMS)
    launcher.graph(NODES, "composed", params_files=(graph_file,))
    launcher.wait_ready(NODES)
    node = ros_node
    safety: list = []
    subscription(node, "safety_status", safety.append)
    types = {"float": T.PARAMETER_DOUBLE, "int": T.PARAMETER_INTEGER, "bool": T.PARAMETER_BOOL,
             "string": T.PARAMETER_STRING, "float[]": T.PARAMETER_DOUBLE_ARRAY}

    def answer(future):
        wait_until(future.done, SERVICE_CALL_S, lambda: rclpy.spin_once(node, timeout_sec=0.05),
                   "a parameter service answer")
        return future.result()

    rows = parameter_table.rows()
    assert {(r.node, r.name) for r in rows if not r.read_only} == set(WRITABLE)
    for name in NODES:
        table = {r.name: r for r in rows if r.node == name}
        client = AsyncParameterClient(node, name)
        assert client.wait_for_services(timeout_sec=DISCOVERY_S), f"{name}'s parameter services"
        listed = set(answer(client.list_parameters([], 0)).result.names)
        assert listed - ROS_OWN == set(table), name
        keys = sorted(table)
        for key, d in zip(keys, answer(client.describe_parameters(keys)).descriptors):
            row = table[key]
            assert d.read_only == row.read_only, (name, key)
            if row.type in types:
                assert d.type == types[row.type], (name, key, d.type)
        for key, value in zip(keys, answer(client.get_parameters(keys)).values):
            expected = SET_BY_GRAPH_FILE.get((name, key), ast.literal_eval(table[key].value))
            assert _python(value) == expected, (name, key)
        read_only = next(k for k in keys if table[k].read_only)
        current = ast.literal_eval(table[read_only].value)
        [res] = answer(client.set_parameters([Parameter(read_only, value=current)])).results
        assert not res.successful and "read-only" in res.reason, (name, read_only, res.reason)
        [res] = answer(client.set_parameters([Parameter("no_such_parameter", value=1.0)])).results
        assert not res.successful, name
        for key in keys:
            if (name, key) not in WRITABLE:
                continue
            good, bad = WRITABLE[(name, key)]
            for value in bad:
                [res] = answer(client.set_parameters([Parameter(key, value=value)])).results
                assert not res.successful and key in res.reason, (name, key, value, res.reason)
            [value] = answer(client.get_parameters([key])).values
            assert _python(value) == ast.literal_eval(table[key].value), (name, key)   # unchanged
            [res] = answer(client.set_parameters([Parameter(key, value=good)])).results
            assert res.successful, (name, key, res.reason)
            [value] = answer(client.get_parameters([key])).values
            assert _python(value) == good, (name, key)
    good = WRITABLE[("safety_monitor", "trip_fraction")][0]
    wait_until(lambda: safety and safety[-1].trip_levels[0] == pytest.approx(good * safety[-1].limits[0]),
               DISCOVERY_S, lambda: rclpy.spin_once(node, timeout_sec=0.05), "SafetyStatus with the new trip levels")
    s = safety[-1]
    assert list(s.trip_levels) == pytest.approx([good * lim for lim in s.limits], rel=1e-12), s.trip_levels
