"""``ahis up`` / ``down`` / ``status``: the local stand-in for ``ros2 launch`` and ``ros2 node list``."""
from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

from ahis_bringup.procs import kill_group, project_root, start_process


def run_dir() -> Path:
    return Path(os.environ.get("AHIS_RUN_DIR", project_root() / ".run"))


def _namespace_tag(namespace: str) -> str:
    """What a graph's files are named after beside their own name: nothing in the root namespace,
    ``-rig_a`` for /rig_a (two rigs side by side keep apart state files and logs)."""
    return "" if namespace == "/" else "-" + namespace.strip("/").replace("/", "-")


def _state_path(namespace: str) -> Path:
    """The state file of the graph 'up' started in ``namespace``."""
    return run_dir() / f"graph{_namespace_tag(namespace)}.json"


def register(sub) -> None:
    from ahis_common.cli import add_namespace_argument
    p = sub.add_parser("up", help="start the rig graph (default: the emulated rig)")
    p.add_argument("--graph", default="emulated", help="graph configuration (default: emulated)")
    p.add_argument("--layout", choices=("composed", "separate"), default="composed",
                   help="composed: the loop's nodes in one rig_loop process (default); separate: a process per node")
    p.add_argument("--clock", choices=("realtime", "lockstep"), default=None,
                   help="plant clock mode (default: the plant's installed plant.yaml)")
    p.add_argument("-p", "--param", action="append", default=[], metavar="NODE.NAME=VALUE",
                   help="override a node parameter, e.g. plant.seed=3 (repeatable)")
    p.add_argument("--params-file", action="append", default=[], metavar="FILE",
                   help="a ROS 2 params file for the graph's nodes (a section per node name, or /**), over "
                        "their installed ones and under -p (repeatable; a later file wins)")
    p.add_argument("--timeout", type=float, default=60.0, help="seconds to wait for every node [60]")
    p.add_argument("--live", action="store_true",
                   help="also start the live view (browser scope + Foxglove WebSocket, 127.0.0.1:8765; "
                        "-p live_view.port=N to change) and print its URLs")
    add_namespace_argument(p)
    p.set_defaults(func=cmd_up)
    d = sub.add_parser("down", help="stop the graph started by 'up'")
    d.add_argument("--grace", type=float, default=5.0, help="seconds between SIGINT and SIGKILL [5]")
    add_namespace_argument(d)
    d.set_defaults(func=cmd_down)
    s = sub.add_parser("status", help="list running nodes, topics and services")
    s.add_argument("--json", action="store_true", help="machine-readable output")
    s.add_argument("--settle", type=float, default=1.5, help="seconds of discovery before listing [1.5]")
    add_namespace_argument(s)
    s.set_defaults(func=cmd_status)


def _read_state(namespace: str = "/") -> dict | None:
    path = _state_path(namespace)
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    # a zombie counts as gone
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split()[2] != "Z"
    except OSError:
        return False


def parse_overrides(items: list[str]) -> dict[str, dict[str, str]]:
    from ahis_common.errors import UsageError
    out: dict[str, dict[str, str]] = {}
    for item in items:
        key, sep, value = item.partition("=")
        node, dot, name = key.partition(".")
        if not sep or not dot or not node or not name:
            raise UsageError(f"bad --param {item!r}: expected NODE.NAME=VALUE")
        out.setdefault(node, {})[name] = value
    return out


def cmd_up(args) -> int:
    import rclpy

    from ahis_bringup.graph import available, check_params_file_sections, graph, processes
    from ahis_bringup.graphcheck import wait_for_nodes
    from ahis_common.cli import namespace_of
    from ahis_common.errors import UsageError
    from ahis_common.paramfile import ParameterFileError
    from ahis_common.ros import client_node

    namespace = namespace_of(args)
    state = _read_state(namespace)
    if state and any(_alive(p["pid"]) for p in state["processes"]):
        print(f"a graph is already up in namespace {namespace} (domain {state['domain_id']}); 'bin/ahis down' first")
        return 1
    try:
        specs = graph(args.graph)
    except KeyError as exc:
        raise UsageError(str(exc)) from None
    if getattr(args, "live", False):
        from ahis_bringup.graph import LIVE_VIEW
        specs = tuple(specs) + (LIVE_VIEW,)
    overrides = parse_overrides(args.param)
    unknown = set(overrides) - {s.name for s in specs}
    if unknown:
        raise UsageError(f"--param names unknown node(s): {', '.join(sorted(unknown))}")
    params_files = tuple(Path(f).resolve() for f in args.params_file)
    for path in params_files:
        try:
            check_params_file_sections(path, specs, namespace)
        except ParameterFileError as exc:
            raise UsageError(f"--params-file {exc}") from None
    ready = available(specs)
    missing = [s.name for s in specs if s not in ready]
    if missing:
        print(f"warning: not installed yet, not started: {', '.join(missing)}")
    log_dir = run_dir() / "logs" / (time.strftime("%Y%m%d-%H%M%S") + _namespace_tag(namespace))
    if args.clock:
        overrides.setdefault("plant", {}).setdefault("clock_mode", args.clock)
    if any(spec.name == "live_view" for spec in ready):
        (run_dir() / "live_view.json").unlink(missing_ok=True)   # a killed earlier one's
        overrides.setdefault("live_view", {}).setdefault("url_file", str(run_dir() / "live_view.json"))
    layout = processes(ready, args.layout, overrides, namespace=namespace, params_files=params_files)
    procs = [start_process(ps.name, ps.argv, log_dir) for ps in layout]
    state = {"graph": args.graph, "layout": args.layout, "namespace": namespace,
             "domain_id": int(os.environ.get("ROS_DOMAIN_ID", "0")),
             "log_dir": str(log_dir), "started": time.time(),
             "processes": [{"name": p.name, "pid": p.pid, "log": str(p.log_path), "nodes": list(ps.nodes)}
                           for p, ps in zip(procs, layout)]}
    run_dir().mkdir(parents=True, exist_ok=True)
    _state_path(namespace).write_text(json.dumps(state, indent=2))

    rclpy.init(args=[])
    node = client_node("ahis_cli_up", namespace)
    started_s = time.monotonic()
    guarded = {"compensator", "safety_monitor"} <= {s.name for s in ready}
    monitor_age_s = None
    try:
        missing_nodes = wait_for_nodes(node, [n for ps in layout for n in ps.nodes], timeout_s=args.timeout,
                                       give_up=lambda: any(not p.alive() for p in procs))
        if guarded and not missing_nodes:
            monitor_age_s = _compensator_hears_monitor(node, max(5.0, args.timeout - (time.monotonic() - started_s)))
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    dead = [p for p in procs if not p.alive()]
    for p, ps in zip(procs, layout):
        mark = "up" if p.alive() and not set(ps.nodes) & set(missing_nodes) else "FAILED"
        nodes = f" (nodes {', '.join(ps.nodes)})" if len(ps.nodes) > 1 else ""
        print(f"  {p.name:<16} pid {p.pid:<8} {mark:<7} log {p.log_path}{nodes}")
    if dead or missing_nodes:
        for p in dead:
            tail = "\n    ".join(p.output().strip().splitlines()[-8:])
            print(f"{p.name} exited with {p.popen.returncode}:\n    {tail}")
        print("graph did not come up completely; stopping it")
        stop_graph(namespace, grace_s=3.0)
        return 1
    if guarded and monitor_age_s is None:
        print("warning: the compensator has not heard the safety monitor yet: it refuses to arm or excite "
              "until it does (see the safety_monitor log)")
    elif guarded:
        print(f"  compensator hears the safety monitor (its last status {monitor_age_s * 1e3:.0f} ms old)")
    if any(p.name == "live_view" for p in procs):
        from ahis_bringup.cli.live import print_urls, wait_for_urls
        urls = wait_for_urls(run_dir() / "live_view.json", None, 30.0)
        if urls:
            print_urls(urls, prefix="  ")
    where = "" if namespace == "/" else f" in namespace {namespace}"
    print(f"graph '{args.graph}' ({args.layout} layout){where} up on ROS domain {state['domain_id']} "
          f"(discovery {os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', 'default')}); "
          f"'bin/ahis down{'' if namespace == '/' else ' --namespace ' + namespace.strip('/')}' stops it")
    return 0


def _compensator_hears_monitor(node, timeout_s: float) -> float | None:
    """The compensator's ``safety_status_age_s`` [s] from its first status that says it has heard the
    safety monitor, within ``timeout_s``; None if none did. Until then the compensator refuses to arm
    (``safety_timeout_s``), and an operator arming at once would be refused."""
    import rclpy

    from ahis_common.ros import subscription
    heard: list[float] = []

    def on_status(msg) -> None:
        if msg.safety_status_age_s >= 0.0:
            heard.append(msg.safety_status_age_s)
    sub = subscription(node, "controller_status", on_status)
    deadline = time.monotonic() + timeout_s
    try:
        while not heard and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        node.destroy_subscription(sub)
    return heard[0] if heard else None


def cmd_down(args) -> int:
    from ahis_common.cli import namespace_of
    return stop_graph(namespace_of(args), args.grace)


def stop_graph(namespace: str, grace_s: float) -> int:
    """Stop the graph ``bin/ahis up`` started in ``namespace``: SIGINT, SIGKILL after ``grace_s``."""
    state = _read_state(namespace)
    if not state:
        print("no graph is up")
        return 0
    procs = [p for p in state["processes"] if _alive(p["pid"])]
    for p in procs:
        try:
            os.kill(p["pid"], signal.SIGINT)
        except ProcessLookupError:
            pass
    deadline = time.monotonic() + grace_s
    while time.monotonic() < deadline and any(_alive(p["pid"]) for p in procs):
        time.sleep(0.05)
    killed = []
    for p in procs:
        if _alive(p["pid"]):
            kill_group(p["pid"])
            killed.append(p["name"])
    _state_path(namespace).unlink(missing_ok=True)
    print(f"stopped {len(procs)} node(s)" + (f" (SIGKILL: {', '.join(killed)})" if killed else ""))
    return 0


def cmd_status(args) -> int:
    import rclpy

    from ahis_bringup.graphcheck import snapshot

    from ahis_bringup.graphcheck import wait_for_nodes
    from ahis_common.cli import namespace_of
    from ahis_common.ros import client_node

    namespace = namespace_of(args)
    state = _read_state(namespace)
    procs = []
    if state:
        procs = [{"name": p["name"], "pid": p["pid"], "alive": _alive(p["pid"]), "log": p["log"],
                  "nodes": p.get("nodes", [p["name"]])}
                 for p in state["processes"]]
    rclpy.init(args=[])
    node = client_node("ahis_cli_status", namespace)
    try:
        # discovery takes a moment: give the nodes 'up' started (and still running) up to 15 s to appear
        wait_for_nodes(node, [n for p in procs if p["alive"] for n in p["nodes"]], timeout_s=max(args.settle, 15.0))
        snap = snapshot(node, settle_s=args.settle)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    if args.json:
        print(json.dumps({"domain_id": int(os.environ.get("ROS_DOMAIN_ID", "0")), "processes": procs, **snap}, indent=2))
        return 0
    print(f"ROS domain {os.environ.get('ROS_DOMAIN_ID')}, discovery {os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')}")
    if procs:
        print("processes started by 'ahis up':")
        for p in procs:
            print(f"  {p['name']:<16} pid {p['pid']:<8} {'running' if p['alive'] else 'EXITED'}")
    print(f"nodes ({len(snap['nodes'])}):")
    for n in snap["nodes"]:
        print(f"  /{n}")
    print(f"topics ({len(snap['topics'])}):")
    for name, types in snap["topics"]:
        print(f"  {name:<32} {types}")
    print(f"services ({len(snap['services'])}):")
    for name in snap["services"]:
        print(f"  {name}")
    return 0
