"""A node's configuration is its declared ROS parameters (ahis_common.ros_parameters, issue 16).

Real rclpy nodes in this process on an isolated context; parameter sets go through rclpy's
own SetParameters path (``Node.set_parameters``, what the ``/node/set_parameters`` service
that ``ros2 param set`` calls runs).
"""
from __future__ import annotations

import math
import os

import pytest

pytestmark = pytest.mark.ros


@pytest.fixture
def make_node(ros_env, monkeypatch):
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    for key in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE"):
        if key in ros_env:
            monkeypatch.setenv(key, ros_env[key])
    ctx = Context()
    rclpy.init(context=ctx)
    nodes = []

    def make(name: str, *params: str, cls=Node, params_file=None):
        args = ["--ros-args"] + [a for p in params for a in ("-p", p)]
        args += ["--params-file", str(params_file)] if params_file else []
        node = cls(name, context=ctx, cli_args=args, use_global_arguments=False) if cls is Node else \
            cls(context=ctx, cli_args=args, use_global_arguments=False)
        nodes.append(node)
        return node
    yield make
    for n in nodes:
        if callable(getattr(n, "close", None)):   # a node's own threads end before it goes
            n.close()
        n.destroy_node()
    rclpy.try_shutdown(context=ctx)


SCHEMA_TEXT = """\
demo:
  seed: 3
  gain: 0.5
  mode: slow
  rate_hz: 100.0
"""


def _schema():
    from ahis_common.paramfile import Field
    return {"seed": Field("int", check="nonnegative", doc="random seed"),
            "gain": Field("float", check="positive", doc="gain [1]"),
            "mode": Field("str", choices=("slow", "fast"), doc="mode"),
            "rate_hz": Field("float", check=lambda v: None if 1 <= v <= 1000 else "must be in [1, 1000] Hz",
                             doc="rate [Hz]")}


def _declared(node, tmp_path, writable=None):
    from ahis_common.ros_parameters import load_node_configuration
    f = tmp_path / "demo.yaml"
    f.write_text(SCHEMA_TEXT)
    return load_node_configuration(node, _schema(), f, "demo", writable=writable)


def test_every_key_is_a_typed_described_parameter_with_its_own_descriptor(make_node, tmp_path):
    from rcl_interfaces.msg import ParameterType
    node = make_node("demo")
    conf = _declared(node, tmp_path)
    assert conf.values == {"seed": 3, "gain": 0.5, "mode": "slow", "rate_hz": 100.0}
    descs = {d.name: d for d in node.describe_parameters(["seed", "gain", "mode", "rate_hz"])}
    # each its own object: a shared descriptor made every name read back as the last declared
    assert set(descs) == {"seed", "gain", "mode", "rate_hz"}
    assert descs["seed"].type == ParameterType.PARAMETER_INTEGER and descs["seed"].description == "random seed"
    assert descs["gain"].type == ParameterType.PARAMETER_DOUBLE and ">" in descs["gain"].additional_constraints
    assert "slow, fast" in descs["mode"].additional_constraints
    assert all(d.read_only for d in descs.values())
    assert node.get_parameter("seed").value == 3


def test_overrides_apply_and_bad_ones_stop_the_start_with_the_key(make_node, tmp_path):
    from ahis_common.paramfile import ParameterFileError
    node = make_node("demo", "seed:=7", "gain:=2")      # an integer for a float key is that number
    conf = _declared(node, tmp_path)
    assert conf.values["seed"] == 7 and conf.values["gain"] == 2.0 and isinstance(conf.values["gain"], float)
    for bad, words in (("seed:=abc", ("seed", "INTEGER")), ("seed:=-5", ("seed", ">= 0")),
                       ("mode:=bogus_mode", ("mode", "slow")), ("rate_hz:=5000.0", ("rate_hz", "1000")),
                       ("gain:=.nan", ("gain", "finite"))):
        with pytest.raises(ParameterFileError) as err:
            _declared(make_node("demo_bad", bad), tmp_path)
        assert all(w in str(err.value) for w in words), (bad, str(err.value))


def _with_params_file(make_node, tmp_path, text: str):
    from ahis_common.ros_parameters import node_arguments
    f = tmp_path / "params.yaml"
    f.write_text(text)
    node = make_node("demo", params_file=f)
    with node_arguments(["--ros-args", "--params-file", str(f)]):   # as the container builds a node
        return f, node, _declared(node, tmp_path)


def test_a_params_file_sets_the_declared_parameters(make_node, tmp_path):
    _f, node, conf = _with_params_file(make_node, tmp_path, "demo:\n  ros__parameters:\n    seed: 11\n    mode: fast\n    use_sim_time: false\n"
                                                            "/**:\n  ros__parameters:\n    use_sim_time: false\n")
    assert conf.values["seed"] == 11 and conf.values["mode"] == "fast" and conf.values["gain"] == 0.5
    assert node.get_parameter("seed").value == 11


@pytest.mark.parametrize("body, line, words", [
    ("    seed: 11\n    gain: -2.0\n", 4, ["gain", "must be > 0"]),
    ("    mode: sideways\n", 3, ["mode", "must be one of slow, fast"]),
    ("    seeed: 4\n", 3, ["seeed", "not a parameter of demo"]),
])
def test_a_bad_params_file_stops_the_start_naming_file_line_and_key(make_node, tmp_path, body, line, words):
    from ahis_common.paramfile import ParameterFileError
    with pytest.raises(ParameterFileError) as err:
        _with_params_file(make_node, tmp_path, "demo:\n  ros__parameters:\n" + body)
    assert str(err.value).startswith(f"{tmp_path / 'params.yaml'}:{line}: "), str(err.value)
    assert all(w in str(err.value) for w in words), str(err.value)


def test_read_only_keys_refuse_a_set_and_keep_their_value(make_node, tmp_path):
    from rclpy.parameter import Parameter
    node = make_node("demo")
    conf = _declared(node, tmp_path)
    [res] = node.set_parameters([Parameter("seed", value=9)])
    assert not res.successful and "read-only" in res.reason
    assert node.get_parameter("seed").value == 3 and conf.values["seed"] == 3
    from rclpy.exceptions import ParameterNotDeclaredException
    with pytest.raises(ParameterNotDeclaredException):              # undeclared: refused (rclpy default)
        node.set_parameters([Parameter("not_a_key", value=1.0)])


def test_writable_keys_are_validated_by_the_schema_and_applied(make_node, tmp_path):
    from rclpy.parameter import Parameter
    node = make_node("demo")
    applied = []
    conf = _declared(node, tmp_path, writable={"rate_hz": applied.append, "gain": None})
    for value, words in ((math.nan, "finite"), (5000.0, "[1, 1000]"), (-1.0, None)):
        name = "gain" if words is None else "rate_hz"
        [res] = node.set_parameters([Parameter(name, value=value)])
        assert not res.successful, (name, value)
        assert words is None or words in res.reason, res.reason
    [res] = node.set_parameters([Parameter("rate_hz", value="fast")])
    assert not res.successful                                        # wrong type: rclpy refuses
    assert applied == [] and conf.values["rate_hz"] == 100.0
    [res] = node.set_parameters([Parameter("rate_hz", value=250.0)])
    assert res.successful, res.reason
    assert applied == [250.0] and conf.values["rate_hz"] == 250.0 and node.get_parameter("rate_hz").value == 250.0


def test_compensator_watchdog_and_safety_trip_fraction_change_at_run_time(make_node, ros_env):
    """The real nodes: a good value takes effect, a bad one is refused with the core's reason."""
    from ahis_lqg.nodes.compensator import CompensatorNode
    from ahis_safety.nodes.safety_monitor import SafetyMonitorNode
    from rclpy.parameter import Parameter
    comp = make_node("compensator", cls=CompensatorNode)     # its installed params file
    [res] = comp.set_parameters([Parameter("watchdog_s", value=0.2)])
    assert res.successful and comp.cfg["watchdog_s"] == 0.2
    [res] = comp.set_parameters([Parameter("watchdog_s", value=-0.2)])
    assert not res.successful and comp.cfg["watchdog_s"] == 0.2
    [res] = comp.set_parameters([Parameter("preset", value="aggressive")])
    assert not res.successful and "read-only" in res.reason         # /compensator/set_mode does that
    mon = make_node("safety_monitor", cls=SafetyMonitorNode)
    # built beside others in this process, the monitor leaves its scheduling alone (its
    # scheduling_priority applies to its own process only: here it would be every later test's
    # node process too)
    assert all(os.sched_getscheduler(int(t)) == os.SCHED_OTHER for t in os.listdir("/proc/self/task"))
    before = dict(mon.core.trip_level)
    [res] = mon.set_parameters([Parameter("trip_fraction", value=0.5)])
    assert not res.successful and "above the compensator's command clamp" in res.reason
    assert mon.core.trip_level == before
    [res] = mon.set_parameters([Parameter("trip_fraction", value=0.95)])
    assert res.successful, res.reason
    assert mon.core.config.trip_fraction == 0.95
    assert all(mon.core.trip_level[n] == pytest.approx(0.95 * mon.core.limits[n]) for n in before)


def test_a_bounded_key_is_a_ranged_parameter_and_values_outside_are_refused(make_node, tmp_path):
    from ahis_common.paramfile import Field, ParameterFileError
    from ahis_common.ros_parameters import load_node_configuration
    schema = {"rate_hz": Field("float", bounds=(1.0, 500.0), doc="rate [Hz]"), "depth": Field("int", bounds=(1, 10))}
    f = tmp_path / "b.yaml"
    f.write_text("bounded:\n  rate_hz: 100.0\n  depth: 4\n")
    node = make_node("bounded")
    conf = load_node_configuration(node, schema, f, "bounded")
    assert conf.values == {"rate_hz": 100.0, "depth": 4}
    rate, depth = node.describe_parameters(["rate_hz", "depth"])
    assert (rate.floating_point_range[0].from_value, rate.floating_point_range[0].to_value) == (1.0, 500.0)
    assert (depth.integer_range[0].from_value, depth.integer_range[0].to_value) == (1, 10)
    with pytest.raises(ParameterFileError, match=r"key 'depth': must be in \[1, 10\], got 11"):
        load_node_configuration(make_node("bounded", "depth:=11"), schema, f, "bounded")
    f.write_text("bounded:\n  rate_hz: 600.0\n  depth: 4\n")
    with pytest.raises(ParameterFileError, match=rf"{f}:2: key 'rate_hz': must be in \[1, 500\], got 600.0"):
        load_node_configuration(make_node("bounded2"), schema, f, "bounded")


NESTED_TEXT = """\
nest:
  ros__parameters:
    lvdt:
      gain: 0.5
      bits: 12
    noise: 3.0
"""


def _nested(node, tmp_path):
    from ahis_common.paramfile import Field
    from ahis_common.ros_parameters import load_node_configuration
    f = tmp_path / "nested.yaml"
    f.write_text(NESTED_TEXT)
    schema = {"lvdt": {"gain": Field("float", check="positive", doc="gain [1]"), "bits": Field("int", bounds=(2, 24))},
              "noise": Field("float")}
    return load_node_configuration(node, schema, f, "nest")


def test_a_nested_section_key_is_the_parameter_section_dot_key(make_node, tmp_path):
    node = make_node("nest", "lvdt.gain:=2.0")
    conf = _nested(node, tmp_path)
    assert conf.values == {"lvdt": {"gain": 2.0, "bits": 12}, "noise": 3.0}
    assert node.get_parameter("lvdt.bits").value == 12 and node.get_parameter("lvdt.gain").value == 2.0
    d = node.describe_parameters(["lvdt.gain"])[0]
    assert d.read_only and d.description == "gain [1]"
    from ahis_common.paramfile import ParameterFileError
    with pytest.raises(ParameterFileError, match="lvdt.gain"):
        _nested(make_node("nest_bad", "lvdt.gain:=-1.0"), tmp_path)


@pytest.mark.parametrize("body, line, words", [
    ("    lvdt:\n      bits: 30\n", 4, ["lvdt.bits", "[2, 24]"]),          # nested mapping
    ("    noise: 1.0\n    lvdt.gain: -2.0\n", 4, ["lvdt.gain", "> 0"]),    # dotted key
    ("    lvdt:\n      gian: 1.0\n", 4, ["lvdt.gian", "not a parameter of nest", "lvdt.gain"]),
])
def test_a_params_file_reaches_nested_keys_in_either_spelling_and_a_bad_one_names_its_line(
        make_node, tmp_path, body, line, words):
    from ahis_common.paramfile import ParameterFileError
    from ahis_common.ros_parameters import node_arguments
    f = tmp_path / "params.yaml"
    f.write_text("nest:\n  ros__parameters:\n" + body)
    with pytest.raises(ParameterFileError) as err, node_arguments(["--ros-args", "--params-file", str(f)]):
        _nested(make_node("nest", params_file=f), tmp_path)
    assert str(err.value).startswith(f"{f}:{line}: "), str(err.value)
    assert all(w in str(err.value) for w in words), str(err.value)


def test_a_params_file_sets_a_nested_key(make_node, tmp_path):
    from ahis_common.ros_parameters import node_arguments
    f = tmp_path / "params.yaml"
    f.write_text("nest:\n  ros__parameters:\n    lvdt:\n      bits: 10\n")
    with node_arguments(["--ros-args", "--params-file", str(f)]):
        conf = _nested(make_node("nest", params_file=f), tmp_path)
    assert conf.values["lvdt"] == {"gain": 0.5, "bits": 10}


@pytest.mark.parametrize("module, cls", [("ahis_plant_sim.nodes.lvdt_sensor", "LvdtSensorNode"),
                                         ("ahis_plant_sim.nodes.pressure_sensor", "PressureSensorNode")])
def test_the_sensor_nodes_declare_the_sensor_chain_calibration_read_only(make_node, module, cls):
    import importlib
    from ahis_common.ros_parameters import node_arguments
    from ahis_plant_sim.core.parameters import package_config_dir
    from ahis_plant_sim.core.sensors import load_sensor_config
    node_cls = getattr(importlib.import_module(module), cls)
    shipped = load_sensor_config(package_config_dir() / "sensors.yaml")
    with node_arguments(["--ros-args", "-p", "noise.snr_db:=20.0"]):
        node = make_node("", "noise.snr_db:=20.0", cls=node_cls)
    assert node.get_parameter("lvdt.half_spacing_m").value == shipped.lvdt_half_spacing_m
    assert node.get_parameter("pressure.offset_left_v").value == shipped.pressure_offset_left_v
    assert node.config.snr_db == 20.0 and node.get_parameter("noise.snr_db").value == 20.0
    assert node.describe_parameters(["adc_bits"])[0].read_only
    from rclpy.parameter import Parameter
    assert not node.set_parameters([Parameter("adc_bits", value=10)])[0].successful    # read-only
