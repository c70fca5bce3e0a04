"""Every numeric field of every service of the graph, given NaN, ±inf, negative, zero and huge values.

Table-driven over ahis_common.topics.SERVICES: every node of the emulated graph
that is installed is started; each service that has a server gets, per numeric
field, each bad value (other fields at their defaults). Expected:

- NaN, ±inf and huge (1e300) are refused (success/accepted false) with a message;
- negative and zero get an answer (zero often means "default"; negative may be
  legal, e.g. an offset) — either way a well-formed one;
- the serving node stays alive after every call.

The table of inputs and answers is printed (run with ``-s``) and written to
``$AHIS_FUZZ_TABLE`` if set. Services without a server in this graph are
listed as not tested.
"""
from __future__ import annotations

import math
import os

import pytest
import rclpy

from ahis_bringup.graph import available, graph
from ahis_bringup.graphcheck import wait_for_nodes
from ahis_common.ros import call_service
from ahis_common.topics import SERVICES, service as service_of

pytestmark = pytest.mark.ros

NUMERIC = {"double": float, "float": float, "int8": int, "int16": int, "int32": int, "int64": int,
           "uint8": int, "uint16": int, "uint32": int, "uint64": int}
BAD_FLOATS = {"nan": math.nan, "+inf": math.inf, "-inf": -math.inf, "negative": -1.0, "zero": 0.0, "huge": 1e300}
BAD_INTS = {"negative": -1, "zero": 0, "huge": None}   # huge: the type's maximum
MUST_REFUSE = ("nan", "+inf", "-inf", "huge")
INT_MAX = {"int8": 2**7 - 1, "int16": 2**15 - 1, "int32": 2**31 - 1, "int64": 2**63 - 1,
           "uint8": 2**8 - 1, "uint16": 2**16 - 1, "uint32": 2**32 - 1, "uint64": 2**64 - 1}


def numeric_fields(request_class) -> list[tuple[str, str, bool]]:
    """(field, element type, is_sequence) of every numeric field of a request."""
    out = []
    for name, typ in request_class.get_fields_and_field_types().items():
        seq = typ.startswith("sequence<")
        base = typ[len("sequence<"):-1] if seq else typ
        if base in NUMERIC:
            out.append((name, base, seq))
    return out


def cases(request_class):
    for name, base, seq in numeric_fields(request_class):
        values = BAD_FLOATS if NUMERIC[base] is float else BAD_INTS
        for label, value in values.items():
            if value is None:
                value = INT_MAX[base]
            yield name, base, seq, label, value


def answer_of(response) -> tuple[bool | None, str]:
    for key in ("success", "accepted"):
        if hasattr(response, key):
            return bool(getattr(response, key)), str(getattr(response, "message", ""))
    return None, str(getattr(response, "message", ""))


def served(node, name: str) -> bool:
    return any(n == name for n, _t in node.get_service_names_and_types())


def test_every_numeric_service_field_refuses_bad_values_and_nodes_stay_alive(launcher, ros_node):
    specs = available(graph("emulated"))
    procs = {s.name: launcher.node(s) for s in specs}
    assert not wait_for_nodes(ros_node, procs, timeout_s=90), launcher.logs()
    for _ in range(40):   # let service discovery settle
        rclpy.spin_once(ros_node, timeout_sec=0.05)
    rows, untested, failures = [], [], []
    for key, (srv_name, _type_name) in SERVICES.items():
        if not served(ros_node, srv_name):
            untested.append(f"{key} ({srv_name})")
            continue
        _name, srv = service_of(key)
        request_cases = list(cases(srv.Request)) or [("(no numeric field)", "", False, "-", None)]
        for field, base, seq, label, value in request_cases:
            req = srv.Request()
            try:
                if value is not None:
                    setattr(req, field, [value] if seq else value)
            except (AssertionError, ValueError, TypeError) as exc:
                rows.append((srv_name, field, label, "not representable", f"message type rejects it: {exc}"[:80]))
                continue
            try:
                resp = call_service(ros_node, key, req, timeout_s=20)
            except TimeoutError as exc:
                rows.append((srv_name, field, label, "NO ANSWER", str(exc)))
                failures.append(f"{srv_name} {field}={label}: no answer")
                continue
            ok, message = answer_of(resp)
            rows.append((srv_name, field, label, {True: "accepted", False: "refused", None: "answered"}[ok], message))
            if label in MUST_REFUSE and ok:
                failures.append(f"{srv_name} {field}={label} was accepted")
            if ok is False and not message.strip():
                failures.append(f"{srv_name} {field}={label} refused without a message")
            if ok and key in ("sweep_start", "drop_test", "record_start"):
                stop = {"sweep_start": "sweep_stop", "drop_test": "sweep_stop", "record_start": "record_stop"}[key]
                call_service(ros_node, stop, service_of(stop)[1].Request(), timeout_s=20)
            dead = [n for n, p in procs.items() if not p.alive()]
            if dead:
                failures.append(f"{srv_name} {field}={label}: node(s) died: {dead}")
                break
    table = format_table(rows, untested)
    print("\n" + table)
    if os.environ.get("AHIS_FUZZ_TABLE"):
        with open(os.environ["AHIS_FUZZ_TABLE"], "w") as f:
            f.write(table + "\n")
    assert rows, "no service was served by the installed graph"
    assert not failures, "\n".join(failures) + "\n" + table + "\n" + launcher.logs()


def format_table(rows, untested) -> str:
    head = ("service", "field", "input", "answer", "message")
    widths = [max(len(str(r[i])) for r in rows + [head]) for i in range(4)]
    lines = ["| " + " | ".join(h.ljust(widths[i]) if i < 4 else h for i, h in enumerate(head)) + " |"]
    lines.append("|" + "|".join("-" * (w + 2) for w in widths) + "|---|")
    for r in rows:
        msg = " ".join(str(r[4]).split())[:110]
        lines.append("| " + " | ".join(str(c).ljust(widths[i]) for i, c in enumerate(r[:4])) + f" | {msg} |")
    if untested:
        lines.append("\nnot served by the installed graph (not tested): " + ", ".join(untested))
    return "\n".join(lines)
