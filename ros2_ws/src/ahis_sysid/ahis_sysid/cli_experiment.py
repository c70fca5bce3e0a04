"""``ahis sweep start|status|stop`` and ``ahis drop-test``: talk to the sweep manager.

Without ``--wait`` the run is started through the service (/experiment/start,
/experiment/drop_test) and the bag path printed at once. ``--wait`` runs it as the action
(/experiment/sweep, /experiment/drop): its progress as a bar on stderr, then the bag path on
stdout; the exit status is 0 when the run completed, 1 when it was refused, aborted or failed
(the reason on stderr). Ctrl-C while waiting cancels the run; its bag is closed with what
was recorded, and the exit status is 130.
"""
from __future__ import annotations

import math
import sys
import time


def register(sub) -> None:
    from ahis_common.cli import add_namespace_argument
    sw = sub.add_parser("sweep", help="run a forced-vibration sweep (start/status/stop)")
    ssub = sw.add_subparsers(dest="sweep_command", metavar="ACTION")
    st = ssub.add_parser("start", help="start a stepped-sine or multisine run (defaults: StartSweep.srv)")
    st.add_argument("--kind", choices=("stepped_sine", "multisine"), default="")
    st.add_argument("--channel", choices=("disturbance", "motor_speed"), default="",
                    help="disturbance: roll moment w [N·m] (default); motor_speed: u̇ [rad/s]")
    st.add_argument("--freqs", type=_float_list, default=[], metavar="F1,F2,...",
                    help="explicit frequency list [Hz] (overrides start/stop/step)")
    st.add_argument("--start", type=float, default=0.0, help="first frequency [Hz] (0.1)")
    st.add_argument("--stop", type=float, default=0.0, help="last frequency [Hz] (10)")
    st.add_argument("--step", type=float, default=0.0, help="frequency step [Hz] (0.1)")
    st.add_argument("--amplitude", type=float, default=0.0, help="N·m or rad/s (channel default)")
    st.add_argument("--settle-time", type=float, default=0.0, help="minimum settle time per step [s] (2)")
    st.add_argument("--settle-cycles", type=int, default=0, help="minimum settle periods per step (3)")
    st.add_argument("--periods", type=int, default=0, help="whole periods recorded per step (5)")
    st.add_argument("--controller-mode", default="", help="passive | lqg | pid | integral ('' = leave as is)")
    st.add_argument("--preset", default="", help="lqg preset or compensator parameter file")
    st.add_argument("--name", default="", help="run (and bag) name (default: generated)")
    _wait_args(st)
    st.set_defaults(func=cmd_sweep_start)
    ss = ssub.add_parser("status", help="the running (or last) experiment's progress")
    ss.add_argument("--timeout", type=float, default=15.0)
    add_namespace_argument(ss)
    ss.set_defaults(func=cmd_sweep_status)
    sp = ssub.add_parser("stop", help="stop the running experiment (excitation to zero, bag finalised)")
    sp.add_argument("--reason", default="stopped from the command line")
    sp.add_argument("--timeout", type=float, default=30.0)
    add_namespace_argument(sp)
    sp.set_defaults(func=cmd_sweep_stop)
    sw.set_defaults(func=lambda _a: (sw.print_help(sys.stderr), 2)[1])

    dt = sub.add_parser("drop-test", help="run a drop test (hold a roll moment, release, record the free response)")
    dt.add_argument("--hold-moment", type=float, default=0.0, help="roll moment held [N·m] (disturbance default)")
    dt.add_argument("--hold-time", type=float, default=0.0, help="[s] (3)")
    dt.add_argument("--record-time", type=float, default=0.0, help="after release [s] (5)")
    dt.add_argument("--controller-mode", default="")
    dt.add_argument("--preset", default="")
    dt.add_argument("--name", default="")
    _wait_args(dt)
    dt.set_defaults(func=cmd_drop_test)


def _wait_args(p) -> None:
    from ahis_common.cli import add_namespace_argument
    p.add_argument("--wait", action="store_true",
                   help="run it as the action: follow its progress, then print the bag path (Ctrl-C cancels)")
    p.add_argument("--timeout", type=float, default=15.0, help="seconds to wait for the sweep manager [15]")
    add_namespace_argument(p)


def _float_list(text: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        from argparse import ArgumentTypeError
        raise ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def _node(args):
    import rclpy
    from ahis_common.cli import namespace_of
    from ahis_common.ros import client_node
    namespace = namespace_of(args)
    rclpy.init(args=[])
    return client_node("ahis_cli_experiment", namespace)


def _close(node) -> None:
    import rclpy
    node.destroy_node()
    rclpy.try_shutdown()


def _call(node, key, request, timeout):
    from ahis_common.ros import call_service
    return call_service(node, key, request, timeout_s=timeout)


def _service_class(key):
    from ahis_common.topics import service
    return service(key)[1]


def _request_fields(args, sweep: bool) -> dict:
    if sweep:
        return dict(kind=args.kind, channel=args.channel, frequencies_hz=list(args.freqs), start_hz=args.start,
                    stop_hz=args.stop, step_hz=args.step, amplitude=args.amplitude, settle_time_s=args.settle_time,
                    settle_cycles=max(0, args.settle_cycles), record_periods=max(0, args.periods),
                    controller_mode=args.controller_mode, controller_preset=args.preset, run_name=args.name)
    return dict(hold_moment_nm=args.hold_moment, hold_time_s=args.hold_time, record_time_s=args.record_time,
                controller_mode=args.controller_mode, controller_preset=args.preset, run_name=args.name)


def cmd_sweep_start(args) -> int:
    if args.settle_cycles < 0 or args.periods < 0:
        print("ahis sweep start: --settle-cycles and --periods must be >= 0", file=sys.stderr)
        return 2
    return _start(_request_fields(args, sweep=True), "sweep_start", "sweep", args)


def cmd_drop_test(args) -> int:
    return _start(_request_fields(args, sweep=False), "drop_test", "drop_test", args)


def _start(fields: dict, service_key: str, action_key: str, args) -> int:
    node = _node(args)
    try:
        if args.wait:
            return _run_action(node, action_key, fields, args.timeout)
        try:
            resp = _call(node, service_key, _service_class(service_key).Request(**fields), args.timeout)
        except TimeoutError as exc:
            print(f"ahis: {exc}", file=sys.stderr)
            return 1
        if not resp.accepted:
            print(f"ahis: {resp.message}", file=sys.stderr)
            return 1
        print(resp.message, file=sys.stderr)
        print(resp.bag_path)
        return 0
    finally:
        _close(node)


def _run_action(node, key: str, fields: dict, timeout: float) -> int:
    from ahis_common.topics import action
    from ahis_sysid.experiment_client import ExperimentError, run_experiment
    tty = sys.stderr.isatty()
    shown = {"at": 0.0, "bag": ""}

    def show(p) -> None:
        shown["bag"] = p.bag_path or shown["bag"]
        now = time.monotonic()
        if tty or now - shown["at"] > 5.0 or p.state in ("done", "aborted", "failed"):
            sys.stderr.write(_bar(p) + ("" if tty else "\n"))
            sys.stderr.flush()
            shown["at"] = now
    try:
        result = run_experiment(node, key, action(key)[1].Goal(**fields), on_feedback=show, server_timeout_s=timeout)
    except ExperimentError as exc:
        print(f"\nahis: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"\ninterrupted: the run was cancelled; its bag {shown['bag'] or '(none)'} holds what was recorded",
              file=sys.stderr)
        return 130
    sys.stderr.write("\n")
    if result.state != "done":
        print(f"ahis: run {result.run_name or '(not started)'} {result.state}: {result.message}", file=sys.stderr)
        if result.bag_path:
            print(result.bag_path)
        return 1
    print(f"run {result.run_name}: {result.message} ({result.steps_recorded} of {result.step_count} steps, "
          f"{result.elapsed_s:.1f} s experiment time)", file=sys.stderr)
    print(result.bag_path)
    return 0


def _bar(p, width: int = 30) -> str:
    filled = int(round(width * min(100.0, max(0.0, p.percent)) / 100.0))
    what = f"{p.frequency_hz:7.3f} Hz" if p.frequency_hz else p.kind
    return (f"\r[{'#' * filled}{'.' * (width - filled)}] {p.percent:5.1f}%  step {p.step_index + 1}/{max(1, p.step_count)}"
            f"  {what}  {p.state:<9} ETA {_fmt(p.eta_s)}  ")


def _fmt(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    m, s = divmod(int(round(seconds)), 60)
    return f"{m:d}:{s:02d}"


def cmd_sweep_status(args) -> int:
    node = _node(args)
    try:
        p = _call(node, "sweep_status", _service_class("sweep_status").Request(), args.timeout).progress
    except TimeoutError as exc:
        print(f"ahis: {exc}", file=sys.stderr)
        return 1
    finally:
        _close(node)
    if p.state == "idle" and not p.run_name:
        print("idle: no experiment has run")
        return 0
    print(f"run:      {p.run_name} ({p.kind} on {p.channel})")
    print(f"state:    {p.state}" + (f" - {p.message}" if p.message else ""))
    print(f"step:     {p.step_index + 1} of {p.step_count}   {p.frequency_hz:.4g} Hz   amplitude {p.amplitude:.4g}")
    print(f"progress: {p.percent:.1f} %   elapsed {_fmt(p.elapsed_s)}   ETA {_fmt(p.eta_s)} (experiment time)")
    print(f"bag:      {p.bag_path}")
    return 0


def cmd_sweep_stop(args) -> int:
    node = _node(args)
    try:
        resp = _call(node, "sweep_stop", _service_class("sweep_stop").Request(reason=args.reason), args.timeout)
    except TimeoutError as exc:
        print(f"ahis: {exc}", file=sys.stderr)
        return 1
    finally:
        _close(node)
    print(resp.message, file=sys.stdout if resp.success else sys.stderr)
    return 0 if resp.success else 1
