"""Which executor a process spins: ``ahis_common.ros.executor_from_env``, the safety monitor's main and the loop nodes' mains.

No processes: run_node is replaced, so what is checked is the choice handed to it. That each
executor serves a node is tested elsewhere (tests/bringup/test_run_node_shutdown.py, and every
graph test through the installed monitor and the real-time container).
"""
from __future__ import annotations

import pytest

ENV = "AHIS_TEST_EXECUTOR"


@pytest.mark.parametrize("value, expected", [(None, "events_executor"), ("", "events_executor"),
                                             ("events", "events_executor"), ("single", "SingleThreadedExecutor")])
def test_the_variable_names_the_executor_and_unset_means_the_default(value, expected, monkeypatch):
    from ahis_common.ros import executor_from_env
    if value is None:
        monkeypatch.delenv(ENV, raising=False)
    else:
        monkeypatch.setenv(ENV, value)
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
    if value is None:
        monkeypatch.delenv(safety_monitor.EXECUTOR_ENV, raising=False)
    else:
        monkeypatch.setenv(safety_monitor.EXECUTOR_ENV, value)
    spun = []
    monkeypatch.setattr(safety_monitor, "run_node",
                        lambda factory, args, executor_factory, loopback_udp: spun.append(executor_factory) or 0)
    assert safety_monitor.main([]) == status
    assert [e.__name__ for e in spun] == ([executor] if executor else [])
    if executor is None:
        assert "AHIS_MONITOR_EXECUTOR must be 'events' or 'single', got 'multi'" in capsys.readouterr().err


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
    if value is None:
        monkeypatch.delenv(ros.NODE_EXECUTOR_ENV, raising=False)
    else:
        monkeypatch.setenv(ros.NODE_EXECUTOR_ENV, value)
    spun = []
    monkeypatch.setattr(ros, "run_node", lambda factory, args, executor_factory: spun.append(executor_factory) or 0)
    assert main([]) == status     # the installed plant.yaml: real time
    assert [e.__name__ for e in spun] == ([executor] if executor else [])
    if executor is None:
        err = capsys.readouterr().err
        assert "AHIS_NODE_EXECUTOR must be 'events' or 'single', got 'fast'" in err and "Node:" in err


@pytest.mark.parametrize("value", [None, "events"])
def test_a_lockstep_plant_always_spins_the_single_threaded_executor(value, monkeypatch):
    """Its zero-period timers drive the ticks; under the EventsExecutor they starve its services."""
    pytest.importorskip("rclpy")
    from ahis_common import ros
    from ahis_plant_sim.nodes import plant
    if value is None:
        monkeypatch.delenv(ros.NODE_EXECUTOR_ENV, raising=False)
    else:
        monkeypatch.setenv(ros.NODE_EXECUTOR_ENV, value)
    spun, heartbeats = [], []
    monkeypatch.setattr(plant, "use_fast_heartbeats", lambda: heartbeats.append(True))
    monkeypatch.setattr(plant, "run_node", lambda factory, args, executor_factory=None: spun.append(executor_factory) or 0)
    monkeypatch.setattr(ros, "run_node", lambda factory, args, executor_factory: spun.append(executor_factory) or 0)
    assert plant.main(["plant", "--ros-args", "-p", "clock_mode:=lockstep"]) == 0
    assert spun == [None] and heartbeats == [True]    # run_node's default: the SingleThreadedExecutor
