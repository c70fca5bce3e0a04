"""Which executor a process spins: ``ahis_common.ros.executor_from_env``, the safety monitor's main and the loop nodes' mains.

No processes: the real run_node runs with its start (``ros._run``) replaced, so what is checked
is the choice it hands on. That each executor serves a node is tested elsewhere
(tests/bringup/test_run_node_shutdown.py, and every graph test through the installed monitor and
the real-time container).
"""
from __future__ import annotations

import pytest

ENV = "AHIS_TEST_EXECUTOR"


def _record_start(monkeypatch) -> list:
    """Replace the process start behind run_node; the executor factories it was handed."""
    from ahis_common import ros
    spun = []
    monkeypatch.setattr(ros, "_run", lambda factories, args, executor_factory, composed: spun.append(executor_factory) or 0)
    return spun


def _set(monkeypatch, name, value) -> None:
    if value is None:
        monkeypatch.delenv(name, raising=False)
    else:
        monkeypatch.setenv(name, value)


@pytest.mark.parametrize("value, expected", [(None, "events_executor"), ("", "events_executor"),
                                             ("events", "events_executor"), ("single", "SingleThreadedExecutor")])
def test_the_variable_names_the_executor_and_unset_means_the_default(value, expected, monkeypatch):
    from ahis_common.ros import executor_from_env
    _set(monkeypatch, ENV, value)
    assert executor_from_env(ENV).__name__ == expected
    assert executor_from_env(ENV, default="single").__name__ == (
        "SingleThreadedExecutor" if not value else expected)


def test_a_value_that_names_no_executor_is_refused_with_the_variable_and_the_value(monkeypatch):
    from ahis_common.ros import executor_from_env
    monkeypatch.setenv(ENV, "Events")
    with pytest.raises(ValueError, match=r"AHIS_TEST_EXECUTOR must be 'events' or 'single', got 'Events'"):
        executor_from_env(ENV)


@pytest.mark.parametrize("value, status, executor", [(None, 0, "events_executor"), ("single", 0, "SingleThreadedExecutor"),
                                                     ("multi", 2, None)])
def test_the_safety_monitor_process_spins_the_chosen_executor(value, status, executor, monkeypatch, capsys):
    pytest.importorskip("rclpy")
    from ahis_safety.nodes import safety_monitor
    _set(monkeypatch, safety_monitor.EXECUTOR_ENV, value)
    monkeypatch.delenv("AHIS_LOOP_TRANSPORT", raising=False)
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")   # the loopback profile leaves this process's env alone
    spun = _record_start(monkeypatch)
    assert safety_monitor.main([]) == status
    assert [e.__name__ for e in spun] == ([executor] if executor else [])
    if executor is None:
        assert ("configuration error: AHIS_MONITOR_EXECUTOR must be 'events' or 'single', got 'multi'"
                in capsys.readouterr().err)


LOOP_NODE_MAINS = ("ahis_plant_sim.nodes.plant", "ahis_plant_sim.nodes.lvdt_sensor", "ahis_plant_sim.nodes.pressure_sensor",
                   "ahis_plant_sim.nodes.roll_actuator", "ahis_lqg.nodes.compensator")


@pytest.mark.parametrize("module", LOOP_NODE_MAINS)
@pytest.mark.parametrize("value, status, executor", [(None, 0, "events_executor"), ("single", 0, "SingleThreadedExecutor"),
                                                     ("fast", 2, None)])
def test_a_loop_node_in_its_own_process_spins_the_chosen_executor(module, value, status, executor, monkeypatch, capsys):
    pytest.importorskip("rclpy")
    import importlib

    from ahis_common import ros
    main = importlib.import_module(module).main
    _set(monkeypatch, ros.NODE_EXECUTOR_ENV, value)
    spun = _record_start(monkeypatch)
    assert main([]) == status     # the installed plant.yaml: real time
    assert [e.__name__ for e in spun] == ([executor] if executor else [])
    if executor is None:
        assert ("configuration error: AHIS_NODE_EXECUTOR must be 'events' or 'single', got 'fast'"
                in capsys.readouterr().err)


@pytest.mark.parametrize("value", [None, "events"])
def test_a_lockstep_plant_always_spins_the_single_threaded_executor(value, monkeypatch):
    """Its zero-period timers drive the ticks; under the EventsExecutor they starve its services."""
    pytest.importorskip("rclpy")
    from ahis_common import ros
    from ahis_plant_sim.nodes import plant
    _set(monkeypatch, ros.NODE_EXECUTOR_ENV, value)
    heartbeats = []
    monkeypatch.setattr(plant, "use_fast_heartbeats", lambda: heartbeats.append(True))
    spun = _record_start(monkeypatch)
    assert plant.main(["plant", "--ros-args", "-p", "clock_mode:=lockstep"]) == 0
    assert [e.__name__ for e in spun] == ["SingleThreadedExecutor"] and heartbeats == [True]
