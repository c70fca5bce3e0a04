"""ahis_bringup.graph layouts and the rig_loop container's command line (no ROS graph started)."""
from __future__ import annotations

import pytest

from ahis_bringup import graph as G
from ahis_bringup.rig_loop import ContainerUsageError, split_sections


def _installed() -> bool:
    try:
        G.executable_path("ahis_bringup", G.CONTAINER_NAME)
        return True
    except FileNotFoundError:
        return False


pytestmark = pytest.mark.skipif(not _installed(), reason="workspace not built (bin/setup)")


@pytest.mark.parametrize("graph_name, owner", [("emulated", "plant"), ("real", "rig_bridge")])
def test_composed_layout_puts_the_loop_in_one_process_with_the_tick_owner_last(graph_name, owner):
    specs = G.graph(graph_name)
    procs = G.processes(specs, "composed", {owner: {"seed": 3}} if owner == "plant" else {})
    container = procs[0]
    assert container.name == G.CONTAINER_NAME
    assert set(container.nodes) == {owner, "lvdt_sensor", "pressure_sensor", "roll_actuator", "compensator"}
    assert container.nodes[-1] == owner
    assert [p.nodes for p in procs[1:]] == [("safety_monitor",), ("recorder",), ("sweep_manager",)]
    own, sections = split_sections(list(container.argv[1:]))
    assert own == []
    by_name = {}
    for component, args in sections:
        assert args[:3] == ["--ros-args", "-r", args[2]]
        by_name[args[2].split(":=")[1]] = (component, args)
    assert set(by_name) == set(container.nodes)
    # each node keeps exactly the arguments its own process would get
    for spec in specs:
        if spec.name in by_name:
            assert by_name[spec.name][1] == spec.ros_args({"seed": 3} if spec.name == "plant" else None)


def test_separate_layout_is_a_process_per_node_with_the_console_scripts():
    specs = G.graph("emulated")
    procs = G.processes(specs, "separate")
    assert [p.nodes for p in procs] == [(s.name,) for s in specs]
    assert [list(p.argv) for p in procs] == [s.argv() for s in specs]


def test_a_loop_node_named_own_process_runs_alone_beside_the_container():
    specs = G.graph("emulated")
    procs = G.processes(specs, "composed", own_process=("compensator",))
    container = next(p for p in procs if p.name == G.CONTAINER_NAME)
    assert "compensator" not in container.nodes and "plant" in container.nodes
    alone = next(p for p in procs if p.nodes == ("compensator",))
    assert list(alone.argv) == next(s for s in specs if s.name == "compensator").argv()


@pytest.mark.parametrize("layout", G.LAYOUTS)
def test_a_lockstep_graph_runs_on_shared_memory_and_its_observers_batch_scheduled(layout):
    from ahis_common import ros
    assert f"{ros.LOOP_TRANSPORT_ENV}=shm" in G.LOCKSTEP_PREFIX
    assert f"{ros.NODE_EXECUTOR_ENV}=single" in G.LOCKSTEP_PREFIX   # deterministic: no machine-timed replies
    specs = G.graph("emulated")
    lockstep = G.processes(specs, layout, {"plant": {"clock_mode": "lockstep"}})
    realtime = G.processes(specs, layout, {"plant": {"clock_mode": "realtime"}})
    env, batch = G.LOCKSTEP_PREFIX, G.OBSERVER_SCHEDULING
    for ps, rt in zip(lockstep, realtime):
        assert ps.argv[:len(env)] == env, ps.name
        rest = ps.argv[len(env):]
        in_loop = set(ps.nodes) & set(G.LOOP_NODES)
        assert (rest[:len(batch)] == batch) == (not in_loop), ps.name
        if not in_loop:
            assert rest[len(batch):] == rt.argv, ps.name    # the same command otherwise
    assert {ps.name for ps in lockstep if batch[0] in ps.argv[:len(env) + 1]} == \
        {"safety_monitor", "recorder", "sweep_manager"}
    # the installed plant.yaml runs in real time: nothing is prefixed then
    assert all(ps.argv[0] not in (env[0], batch[0]) for ps in G.processes(specs, layout))


def test_the_observer_prefix_gives_the_process_and_the_threads_it_starts_sched_batch():
    """The prefix is a real command (util-linux's chrt) whose policy the node process inherits, DDS's
    threads included (they start after it). Fails where chrt is missing: then the lockstep graph would
    run its readers at normal scheduling."""
    import os
    import subprocess
    import sys
    probe = ("import os, threading\n"
             "seen = [os.sched_getscheduler(0)]\n"
             "t = threading.Thread(target=lambda: seen.append(os.sched_getscheduler(0))); t.start(); t.join()\n"
             "print(*seen)")
    out = subprocess.run([*G.OBSERVER_SCHEDULING, sys.executable, "-c", probe], capture_output=True, text=True,
                         timeout=30, check=True).stdout.split()
    assert out == [str(os.SCHED_BATCH)] * 2


def test_unknown_layout_and_bad_container_arguments_are_refused():
    with pytest.raises(KeyError, match="composed, separate"):
        G.processes(G.graph("emulated"), "merged")
    with pytest.raises(ContainerUsageError, match="no nodes"):
        split_sections(["--ros-args", "--log-level", "debug"])
    with pytest.raises(ContainerUsageError, match="module:Class"):
        split_sections(["--node", "plant"])


def test_the_plant_knows_its_clock_mode_from_its_arguments_before_rclpy_starts(tmp_path):
    from ahis_plant_sim.nodes.plant import lockstep_requested
    assert lockstep_requested(["--ros-args", "-p", "clock_mode:=lockstep"])
    assert not lockstep_requested(["--ros-args", "-p", "clock_mode:=realtime"])
    assert not lockstep_requested(["--ros-args"])                      # the installed plant.yaml: realtime
    cfg = tmp_path / "plant.yaml"
    cfg.write_text("plant:\n  ros__parameters:\n    clock_mode: lockstep   # test\n")
    assert lockstep_requested(["--ros-args", "--params-file", str(cfg)])
    assert not lockstep_requested(["--ros-args", "--params-file", str(cfg), "-p", "clock_mode:=realtime"])


@pytest.mark.parametrize("layout", G.LAYOUTS)
def test_a_graph_params_file_reaches_every_node_after_its_installed_one(tmp_path, layout):
    """``ahis up --params-file FILE``: each node gets FILE after its installed params file (a later
    file wins), and before its -p overrides (which win over both)."""
    f = tmp_path / "rig.yaml"
    f.write_text("plant:\n  ros__parameters:\n    seed: 4\n")
    specs = {s.name: s for s in G.graph("emulated")}
    procs = G.processes(tuple(specs.values()), layout, {"plant": {"seed": 5}}, params_files=(f,))
    sections = []
    for ps in procs:
        argv = list(ps.argv[1:])
        if ps.name == G.CONTAINER_NAME:
            _own, parts = split_sections(argv)
            sections += [args for _component, args in parts]
        else:
            sections.append(argv)
    assert len(sections) == len(specs)
    for args in sections:
        name = args[args.index("-r") + 1].split(":=")[1]
        files = [args[i + 1] for i, a in enumerate(args) if a == "--params-file"]
        assert files == [str(specs[name].config_path()), str(f)], name
        if name == "plant":
            assert args.index("seed:=5") > args.index(str(f))


def test_a_graph_params_file_whose_section_names_no_node_is_refused_with_its_line(tmp_path, monkeypatch, capsys):
    ok = tmp_path / "ok.yaml"
    ok.write_text("/**:\n  ros__parameters:\n    use_sim_time: false\n/rig_a/compensator:\n  ros__parameters:\n"
                  "    watchdog_s: 0.1\nrig_a/plant:\n  ros__parameters:\n    seed: 2\n")
    G.check_params_file_sections(ok, G.graph("emulated"), "/rig_a")
    # rclpy applies a section to the node of that full name only: 'plant' is the root namespace's
    root_only = tmp_path / "root.yaml"
    root_only.write_text("plant:\n  ros__parameters:\n    seed: 2\n")
    G.check_params_file_sections(root_only, G.graph("emulated"))
    from ahis_common.paramfile import ParameterFileError
    with pytest.raises(ParameterFileError, match="section 'plant' names no node of the graph"):
        G.check_params_file_sections(root_only, G.graph("emulated"), "/rig_a")
    bad = tmp_path / "bad.yaml"
    bad.write_text("plant:\n  ros__parameters:\n    seed: 2\nplnt:\n  ros__parameters:\n    seed: 3\n")
    with pytest.raises(ParameterFileError, match=rf"{bad}:4: section 'plnt' names no node of the graph"):
        G.check_params_file_sections(bad, G.graph("emulated"))
    # the command refuses it before starting anything
    from ahis_bringup.cli.main import main
    monkeypatch.setenv("AHIS_RUN_DIR", str(tmp_path / "run"))
    assert main(["up", "--params-file", str(bad)]) == 2
    assert f"{bad}:4: section 'plnt'" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


class _Recorded:
    """Stands in for one launch / launch_ros class (neither is installed from the package index):
    records what the launch file builds, so the test checks ahis_bringup.graph's glue, not ROS launch."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


@pytest.mark.parametrize("launch_file, graph_name, argument, node, parameter", [
    ("emulated.launch.py", "emulated", "clock_mode", "plant", "clock_mode"),
    ("real.launch.py", "real", "device", "rig_bridge", "device"),
])
def test_the_launch_files_start_every_node_of_the_graph_with_the_parameters_ahis_up_gives(
        monkeypatch, launch_file, graph_name, argument, node, parameter):
    import importlib.util
    import sys
    import types
    kinds = {"launch": ["LaunchDescription"], "launch.actions": ["DeclareLaunchArgument"],
             "launch.substitutions": ["LaunchConfiguration"], "launch_ros": [], "launch_ros.actions": ["Node"]}
    for module, names in kinds.items():
        fake = types.ModuleType(module)
        for n in names:
            setattr(fake, n, type(n, (_Recorded,), {}))
        monkeypatch.setitem(sys.modules, module, fake)
    path = G.share_dir("ahis_bringup") / "launch" / launch_file
    spec = importlib.util.spec_from_file_location(launch_file.replace(".", "_"), path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    actions = description.args[0]
    declared = [a.args[0] for a in actions if type(a).__name__ == "DeclareLaunchArgument"]
    assert declared == ["namespace", argument]
    nodes = {a.kwargs["name"]: a.kwargs for a in actions if type(a).__name__ == "Node"}
    specs = {s.name: s for s in G.graph(graph_name)}
    assert set(nodes) == set(specs)
    for name, kw in nodes.items():
        *files, params = kw["parameters"]
        assert files == [str(specs[name].config_path())], name    # the node's installed params file
        expected = specs[name].parameter_values()
        if name == node:
            assert params.pop(parameter).args == (argument,)    # the launch argument's LaunchConfiguration
        assert params == expected, name
        assert (kw["package"], kw["executable"]) == (specs[name].package, specs[name].executable)
        assert kw["namespace"].args == ("namespace",) and kw["remappings"][0][0] == "/clock"


@pytest.mark.parametrize("clock_mode, publication, heartbeats, executor", [
    ("realtime", "ASYNCHRONOUS", False, "events_executor"), ("lockstep", "SYNCHRONOUS", True, "SingleThreadedExecutor")])
def test_the_container_writes_asynchronously_and_dispatches_events_in_real_time_only(
        clock_mode, publication, heartbeats, executor, monkeypatch):
    """Real time: the tick thread must not send to the outside readers itself, and its executor
    does not rebuild wait sets in Python under the tick's GIL. Lockstep keeps the graph's
    synchronous writes, takes the fast heartbeats its back-pressure waits on, and the
    SingleThreadedExecutor whose timers drive its ticks."""
    import os

    from ahis_bringup import rig_loop
    from ahis_common import ros
    monkeypatch.setenv("RMW_FASTRTPS_PUBLICATION_MODE", "SYNCHRONOUS")    # bin/env.sh's, restored after
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("FASTDDS_DEFAULT_PROFILES_FILE", "")
    monkeypatch.setenv("FASTRTPS_DEFAULT_PROFILES_FILE", "")
    monkeypatch.delenv(ros.LOOP_PUBLICATION_MODE_ENV, raising=False)
    monkeypatch.delenv(rig_loop.EXECUTOR_ENV, raising=False)
    took, executors = [], []
    monkeypatch.setattr(ros, "use_fast_heartbeats", lambda: took.append("heartbeats"))
    monkeypatch.setattr(ros, "run_container",
                        lambda factories, args, executor_factory: executors.append(executor_factory) or len(factories))
    argv = ["rig_loop", "--node", "ahis_plant_sim.nodes.plant:PlantNode", "--ros-args", "-p", f"clock_mode:={clock_mode}"]
    assert rig_loop.main(argv) == 1
    assert os.environ["RMW_FASTRTPS_PUBLICATION_MODE"] == publication
    assert (took == ["heartbeats"]) is heartbeats
    assert [e.__name__ for e in executors] == [executor]


@pytest.mark.parametrize("value, status, executor", [("single", 1, "SingleThreadedExecutor"), ("events", 1, "events_executor"),
                                                     ("fast please", 2, None)])
def test_the_real_time_container_executor_can_be_chosen_and_a_bad_choice_is_refused(value, status, executor,
                                                                                    monkeypatch, capsys):
    from ahis_bringup import rig_loop
    from ahis_common import ros
    monkeypatch.setenv(rig_loop.EXECUTOR_ENV, value)
    monkeypatch.setenv("RMW_FASTRTPS_PUBLICATION_MODE", "SYNCHRONOUS")
    monkeypatch.delenv(ros.LOOP_PUBLICATION_MODE_ENV, raising=False)
    executors = []
    monkeypatch.setattr(ros, "run_container",
                        lambda factories, args, executor_factory: executors.append(executor_factory) or len(factories))
    monkeypatch.setattr(ros, "use_loopback_udp", lambda: None)
    argv = ["rig_loop", "--node", "ahis_plant_sim.nodes.plant:PlantNode", "--ros-args", "-p", "clock_mode:=realtime"]
    assert rig_loop.main(argv) == status
    assert [e.__name__ for e in executors] == ([executor] if executor else [])
    if executor is None:
        assert "AHIS_LOOP_EXECUTOR must be 'events' or 'single', got 'fast please'" in capsys.readouterr().err


def test_a_bad_loop_publication_mode_is_refused_with_the_value(monkeypatch, capsys):
    from ahis_bringup import rig_loop
    from ahis_common import ros
    monkeypatch.setenv(ros.LOOP_PUBLICATION_MODE_ENV, "asynchronous please")
    monkeypatch.setenv("RMW_FASTRTPS_PUBLICATION_MODE", "SYNCHRONOUS")
    monkeypatch.setattr(ros, "run_container", lambda factories, args, **kw: pytest.fail("started with a bad mode"))
    argv = ["rig_loop", "--node", "ahis_plant_sim.nodes.plant:PlantNode", "--ros-args", "-p", "clock_mode:=realtime"]
    assert rig_loop.main(argv) == 2
    assert "AHIS_LOOP_PUBLICATION_MODE='asynchronous please'" in capsys.readouterr().err
