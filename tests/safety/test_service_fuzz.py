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
import sys
import time

import pytest

from ahis_bringup.graph import available, graph
from ahis_common.ros import call_service, service_client
from ahis_common.topics import SERVICES, service as service_of
from conftest import HELPERS
from timeouts import ABSENT_SERVICE_S, SERVICE_CALL_S

pytestmark = [pytest.mark.ros, pytest.mark.solo]

NUMERIC = {"double": float, "float": float, "int8": int, "int16": int, "int32": int, "int64": int,
           "uint8": int, "uint16": int, "uint32": int, "uint64": int}
BAD_FLOATS = {"nan": math.nan, "+inf": math.inf, "-inf": -math.inf, "negative": -1.0, "zero": 0.0, "huge": 1e300}
BAD_INTS = {"negative": -1, "zero": 0, "huge": None}   # huge: the type's maximum
MUST_REFUSE = ("nan", "+inf", "-inf", "huge")
BASE_REQUEST = {
    # otherwise-valid requests, so the numeric field under test is what gets judged
    "set_excitation": {"profile": "sine", "amplitude": 1.0, "frequency_hz": 1.0},
    "set_disturbance": {"profile": "sine", "amplitude": 1.0, "frequency_hz": 1.0},
    "set_mode": {"mode": "passive"},
    "sweep_start": {"run_name": "fuzz"},
    "drop_test": {"run_name": "fuzz_drop"},
}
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


def test_every_numeric_service_field_refuses_bad_values_and_nodes_stay_alive(launcher, ros_node, tmp_path):
    specs = available(graph("emulated"))
    overrides = {"recorder": {"bag_root": str(tmp_path / "bags")}}
    procs = launcher.graph([s.name for s in specs], "composed", overrides=overrides)   # the default layout
    stand_in = "plant" not in procs
    if stand_in:   # a clock source for the sweep manager, so its requests are judged on their values
        launcher.python("fake_roll_rig", HELPERS / "fake_roll_rig.py")
    launcher.wait_ready(procs)
    # one client per service for the whole test: each call then goes to a server that has long
    # discovered the client (a new client's first request can lose its reply under load)
    clients = {key: service_client(ros_node, key) for key in SERVICES}
    present: dict[str, bool] = {}

    def served(key: str) -> bool:
        """A server answers ``key`` (the graph also lists services that only have clients)."""
        if key not in present:
            present[key] = clients[key].wait_for_service(timeout_sec=ABSENT_SERVICE_S)
        return present[key]

    rows, untested, failures = [], [], []
    for key, (srv_name, _type_name) in SERVICES.items():
        if stand_in and key == "set_disturbance":
            untested.append(f"{key} ({srv_name}: only the test stand-in serves it until the plant's roll_actuator lands)")
            continue
        if not served(key):
            untested.append(f"{key} ({srv_name})")
            continue
        _name, srv = service_of(key)
        request_cases = list(cases(srv.Request)) or [("(no numeric field)", "", False, "-", None)]
        no_answer = 0
        for field, base, seq, label, value in request_cases:
            req = srv.Request(**BASE_REQUEST.get(key, {}))
            if key in ("sweep_start", "drop_test", "record_start"):
                attr = "name" if key == "record_start" else "run_name"
                setattr(req, attr, f"fuzz_{key}_{field}_{label}".replace("+", "p").replace("-", "m").replace("(", "")
                        .replace(")", "").replace(" ", "_"))
            if base.startswith("uint") and label == "negative":
                rows.append((srv_name, field, label, "not representable", f"{base}: no negative values on the wire"))
                continue
            try:
                if value is not None:
                    setattr(req, field, [value] if seq else value)
            except (AssertionError, ValueError, TypeError) as exc:
                rows.append((srv_name, field, label, "not representable", f"message type rejects it: {exc}"[:80]))
                continue
            t_call = time.monotonic()
            try:
                resp = call_service(ros_node, key, req, timeout_s=8, client=clients[key])
            except (SystemError, OverflowError) as exc:
                rows.append((srv_name, field, label, "not representable", f"serialisation refused it: {exc}"[:80]))
                continue
            except TimeoutError as exc:
                print(f"[fuzz] {srv_name} {field}={label}: NO ANSWER: {exc}", file=sys.stderr, flush=True)
                rows.append((srv_name, field, label, "NO ANSWER", str(exc)))
                failures.append(f"{srv_name} {field}={label}: no answer")
                no_answer += 1
                if no_answer >= 2:
                    rows.append((srv_name, "(rest)", "-", "SKIPPED", "two calls without an answer"))
                    break
                continue
            ok, message = answer_of(resp)
            print(f"[fuzz] {srv_name} {field}={label}: {ok} in {time.monotonic() - t_call:.2f} s: {message[:80]}",
                  file=sys.stderr, flush=True)
            rows.append((srv_name, field, label, {True: "accepted", False: "refused", None: "answered"}[ok], message))
            if label in MUST_REFUSE and ok:
                failures.append(f"{srv_name} {field}={label} was accepted")
            if ok is False and not message.strip():
                failures.append(f"{srv_name} {field}={label} refused without a message")
            if key in ("sweep_start", "drop_test", "record_start"):
                # end whatever the call started (also after a refusal: a refused start must not leave a recording)
                for stop in ("sweep_stop", "record_stop"):
                    if served(stop):
                        left = call_service(ros_node, stop, service_of(stop)[1].Request(), timeout_s=SERVICE_CALL_S,
                                            client=clients[stop])
                        if ok is False and stop == "record_stop" and left.success:
                            failures.append(f"{srv_name} {field}={label}: refused but left a recording running")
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
