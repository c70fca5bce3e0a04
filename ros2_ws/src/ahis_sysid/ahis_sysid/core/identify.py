"""A bag's recorded steps → FRF table (RIG.md §10), with units and step bookkeeping.

Each ``ahis_msgs/StepMarker`` on /experiment/step_marker names one recorded
window: ``first_sequence`` and ``sample_count`` (AdcFrame tick indices), with
``window_start``/``window_end`` stamps. The input, output and reference series
are sliced by the tick ``sequence`` every rig stream carries (by header stamp
in [window_start, window_end) for a topic without one), aligned sample by
sample, and each window gives its FRF point(s) (:func:`frf.extract_step`).

Units (``units="auto"``, the default): a channel whose field is one of the
research's quantities (roll moment, roll angle, motor speed / excitation,
actuator displacement, differential pressure — recognised by the field name)
is converted to the research unit of ``ahis_common.model_units.RESEARCH_UNITS``
(value_model = value_SI / UNIT_TO_SI[unit]), so identified models compare with
RIG.md §8 and feed ``ahis design lqg`` as the research's models do; any other
field stays in SI. ``units="si"`` keeps SI everywhere, ``units="research"``
requires both channels to be research quantities.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from ahis_common.model_units import RESEARCH_UNITS, UNIT_TO_SI
from ahis_common.topics import topic
from ahis_sysid.bag import STEP_MARKER_TOPIC, BagError, BagReader, StepMarker, TopicSeries
from ahis_sysid.core.errors import IdentificationError, StepDataError
from ahis_sysid.core.frf import FrfTable, StepPoint, extract_step, table_from_steps

PROGRESS_TOPIC = topic("sweep_progress").name
DEFAULT_TICK_S = 1e-3

DEFAULT_FIELDS = {
    "ahis_msgs/LvdtReading": "roll_angle_rad",
    "ahis_msgs/DisturbanceCommand": "roll_moment_nm",
    "ahis_msgs/MotorSpeedCommand": "motor_speed_rad_s",
    "ahis_msgs/PressureReading": "differential_pa",
    "ahis_msgs/PlantTruth": "roll_angle_rad",
}
"""Field taken when a channel names only the topic."""

REFERENCE_BY_CHANNEL = {
    "disturbance": "/rig/disturbance_command.roll_moment_nm",
    "motor_speed": "/rig/motor_speed_command.excitation_rad_s",
}
"""The FRF reference of each excitation channel (ARCHITECTURE.md, Experiments)."""

# field name → (research quantity, SI unit)
_QUANTITY_OF_FIELD = {
    "roll_moment_nm": ("roll_moment", "N·m"),
    "roll_angle_rad": ("roll_angle", "rad"),
    "motor_speed_rad_s": ("motor_speed", "rad/s"),
    "motor_speed_command_rad_s": ("motor_speed", "rad/s"),
    "excitation_rad_s": ("motor_speed", "rad/s"),
    "actuator_displacement_m": ("actuator_displacement", "m"),
    "differential_pa": ("differential_pressure", "Pa"),
    "differential_pressure_pa": ("differential_pressure", "Pa"),
}
_SI_SUFFIX = [("_rad_s", "rad/s"), ("_m_s", "m/s"), ("_rad", "rad"), ("_nm", "N·m"), ("_pa", "Pa"),
              ("_m", "m"), ("_v", "V"), ("_s", "s")]


@dataclass(frozen=True)
class ChannelSpec:
    topic: str
    field: str

    def __str__(self) -> str:
        return f"{self.topic}.{self.field}"


def parse_channel(text: str) -> tuple[str, Optional[str]]:
    """``TOPIC[.FIELD]`` → (topic, field or None). Topic names hold no dots, so the first dot splits.

    Parameters
    ----------
    text : str
        The channel, e.g. ``/sensors/lvdt.roll_angle_rad`` (surrounding blanks ignored).

    Returns
    -------
    tuple of (str, str or None)
        The topic name and the (possibly dotted) field name, or None when no field is given.

    Raises
    ------
    IdentificationError
        When the text does not start with ``/``.
    """
    text = text.strip()
    if not text.startswith("/"):
        raise IdentificationError(f"channel {text!r} must be an absolute topic name, e.g. /sensors/lvdt.roll_angle_rad")
    topic, dot, fld = text.partition(".")
    return topic, (fld if dot else None)


def si_unit_of(field_name: str) -> str:
    """The SI unit of a message field (``"/sensors/lvdt.roll_angle_rad"`` → ``"rad"``), from the
    known quantities or the field's unit suffix; ``"1"`` when it has none.

    Parameters
    ----------
    field_name : str
        The field (or ``TOPIC.FIELD``); only the part after the last dot is looked at.

    Returns
    -------
    str
        The unit, e.g. ``"rad"``, ``"rad/s"``, ``"N·m"``, ``"Pa"``, ``"m"``, ``"V"``, ``"s"``, or ``"1"``.
    """
    leaf = field_name.split(".")[-1]
    if leaf in _QUANTITY_OF_FIELD:
        return _QUANTITY_OF_FIELD[leaf][1]
    for suffix, unit in _SI_SUFFIX:
        if leaf.endswith(suffix):
            return unit
    return "1"


def model_unit_of(field_name: str, units: str) -> str:
    """The unit a channel is expressed in for the model (see module docstring).

    Parameters
    ----------
    field_name : str
        The field (or ``TOPIC.FIELD``).
    units : {'auto', 'research', 'si'}
        ``si``: the SI unit; ``auto``: the research unit of a research quantity, else SI;
        ``research``: the research unit, and an error for any other field.

    Returns
    -------
    str
        The unit name (as in ``ahis_common.model_units``, e.g. mrad, kN·m, or an SI unit).

    Raises
    ------
    IdentificationError
        With ``units="research"`` for a field that is not one of the research's quantities.
    """
    leaf = field_name.split(".")[-1]
    quantity = _QUANTITY_OF_FIELD.get(leaf)
    if units == "si":
        return si_unit_of(field_name)
    if quantity is None:
        if units == "research":
            raise IdentificationError(f"field {field_name!r} is not one of the research's quantities "
                                      f"({', '.join(sorted(_QUANTITY_OF_FIELD))}); use --units si")
        return si_unit_of(field_name)
    return RESEARCH_UNITS[quantity[0]]


def si_per_unit(unit: str) -> float:
    """SI value of one ``unit`` (1 for an SI unit not in UNIT_TO_SI, e.g. V or m/s).

    Parameters
    ----------
    unit : str
        A unit name, e.g. ``"mrad"``.

    Returns
    -------
    float
        The SI value of one ``unit`` (e.g. 1e-3 for mrad).
    """
    return UNIT_TO_SI.get(unit, 1.0)


@dataclass
class StepOutcome:
    step_index: int
    frequency_hz: float
    status: str                    # ok | missing | bad
    reason: str = ""
    point: Optional[StepPoint] = None


@dataclass
class BagIdentification:
    bag: Path
    input: ChannelSpec
    output: ChannelSpec
    reference: Optional[ChannelSpec]
    input_unit: str
    output_unit: str
    table: FrfTable
    steps: list[StepOutcome]
    truncated: bool
    message_count: int
    sample_period_s: float
    expected_steps: Optional[int] = None
    notes: list[str] = field(default_factory=list)

    @property
    def missing_steps(self) -> list[int]:
        return [s.step_index for s in self.steps if s.status == "missing"]

    @property
    def complete_steps(self) -> list[int]:
        return [s.step_index for s in self.steps if s.status == "ok"]


def _field_or_default(reader: BagReader, topic: str, fld: Optional[str]) -> str:
    if fld:
        return fld
    ch = reader.channel(topic)
    default = DEFAULT_FIELDS.get(ch.type_name.replace("/msg/", "/"))
    if default is None:
        raise BagError(f"{reader.path}: name the field of {topic} ({ch.type_name}), e.g. {topic}.FIELD")
    return default


def _markers(reader: BagReader) -> list[StepMarker]:
    markers = reader.step_markers(STEP_MARKER_TOPIC)
    if not markers:
        raise BagError(f"{reader.path}: no step markers on {STEP_MARKER_TOPIC} — was the bag recorded by a sweep "
                       "(bin/ahis sweep start)?")
    by_index = {m.step_index: m for m in markers}   # a repeated marker: the last one wins
    return [by_index[k] for k in sorted(by_index)]


def _window(series: TopicSeries, marker: StepMarker, label: str, what: str) -> tuple[Optional[np.ndarray], str]:
    """Samples of one field in the marker's window, or (None, reason)."""
    first = marker.first_sequence
    n = marker.sample_count
    values = series.fields[what]
    if "sequence" in series.fields:
        seq = series.fields["sequence"]
        order = None
        if seq.size > 1 and np.any(np.diff(seq.astype(np.int64)) <= 0):
            order = np.argsort(seq, kind="stable")
            seq = seq[order]
            values = values[order]
            if np.any(np.diff(seq.astype(np.int64)) == 0):
                # a tick published twice: the compensator's stale-stream watchdog re-sends a zero
                # command under the last reading's sequence when readings pause (wall clock). Keep
                # the first sample: the one computed for the reading, which a lockstep plant applied
                keep = np.r_[True, np.diff(seq.astype(np.int64)) != 0]
                seq, values = seq[keep], values[keep]
        lo = int(np.searchsorted(seq, first, side="left"))
        hi = int(np.searchsorted(seq, first + n, side="left"))
        got = hi - lo
        if got < n:
            return None, f"{label}: {series.topic} has {got} of the {n} samples of the window (ticks {first}…{first + n - 1})"
        window = values[lo:hi]
        return window, ""
    t0, t1 = marker.window_start_ns, marker.window_end_ns
    stamps = series.stamps_ns()
    sel = (stamps >= t0) & (stamps < t1)
    got = int(np.count_nonzero(sel))
    if got < n:
        return None, f"{label}: {series.topic} has {got} of the {n} samples in [{t0}, {t1}) ns"
    return values[sel][:n], ""


def identify_bag(bag_path: str | Path, input_channel: str, output_channel: str, *,
                 reference_channel: Optional[str] = None, units: str = "auto",
                 skip_bad_steps: bool = False) -> BagIdentification:
    """FRF table of every recorded step of a bag.

    Parameters
    ----------
    bag_path : str or pathlib.Path
        Bag directory (metadata.yaml + ``<name>_0.mcap``) or an .mcap file.
    input_channel : str
        ``TOPIC[.FIELD]`` of the input u, e.g. /rig/disturbance_command.roll_moment_nm
        (field defaulted from the message type when omitted).
    output_channel : str
        ``TOPIC[.FIELD]`` of the output y, e.g. /sensors/lvdt.roll_angle_rad.
    reference_channel : str, optional
        ``TOPIC.FIELD`` of the excitation; default from the markers' channel
        (disturbance → the roll-moment command, motor_speed → MotorSpeedCommand.excitation_rad_s).
    units : {'auto', 'research', 'si'}
        Units of the input and output (module docstring).
    skip_bad_steps : bool
        List a step that gives no point instead of raising.

    Returns
    -------
    BagIdentification
        The FRF table (W in output unit per input unit), the outcome of every step (ok, missing
        or bad), the units, the sample period [s] and truncation notes.

    Raises
    ------
    IdentificationError (a malformed channel or units argument), BagError (topic/field/markers
    absent), StepDataError (a step with too few samples, no whole period or a gap, unless
    ``skip_bad_steps``; in a truncated bag, the steps cut off are listed as missing instead).
    """
    path = Path(bag_path)
    if units not in ("auto", "research", "si"):
        raise IdentificationError(f"units must be auto, research or si, not {units!r}")
    in_topic, in_field = parse_channel(input_channel)
    out_topic, out_field = parse_channel(output_channel)
    # one pass over the bag keeps the candidate topics; fields are picked once the types are known
    candidates = {in_topic, out_topic, STEP_MARKER_TOPIC, PROGRESS_TOPIC}
    candidates |= {parse_channel(reference_channel)[0]} if reference_channel else \
        {parse_channel(r)[0] for r in REFERENCE_BY_CHANNEL.values()}
    with BagReader(path, candidates) as reader:
        in_field = _field_or_default(reader, in_topic, in_field)
        out_field = _field_or_default(reader, out_topic, out_field)
        markers = _markers(reader)
        if reference_channel is None:
            kinds = {m.channel for m in markers}
            ref_text = REFERENCE_BY_CHANNEL.get(kinds.pop()) if len(kinds) == 1 else None
            if ref_text is not None and parse_channel(ref_text)[0] not in reader.channels:
                ref_text = None
        else:
            ref_text = reference_channel
        ref = None
        if ref_text is not None:
            rt, rf = parse_channel(ref_text)
            ref = ChannelSpec(rt, _field_or_default(reader, rt, rf))

        wanted: dict[str, set[str]] = {}
        for spec in (ChannelSpec(in_topic, in_field), ChannelSpec(out_topic, out_field)) + ((ref,) if ref else ()):
            wanted.setdefault(spec.topic, set()).add(spec.field)
        for name in wanted:
            numeric = set(reader.numeric_fields(name))
            wanted[name] |= {"sequence"} if "sequence" in numeric else set()
            wanted[name] |= {"header.stamp.sec", "header.stamp.nanosec"} & numeric
        series = {t: reader.series(t, sorted(f)) for t, f in wanted.items()}
        expected = _expected_steps(reader)
        truncated, truncation_reason, message_count = reader.truncated, reader.truncation_reason, reader.message_count

    input_unit = model_unit_of(in_field, units)
    output_unit = model_unit_of(out_field, units)
    in_scale = 1.0 / si_per_unit(input_unit)
    out_scale = 1.0 / si_per_unit(output_unit)

    ts = _sample_period(series[out_topic])
    in_spec, out_spec = ChannelSpec(in_topic, in_field), ChannelSpec(out_topic, out_field)
    outcomes: list[StepOutcome] = []
    for m in markers:
        label = f"step {m.step_index} ({m.frequency_hz:g} Hz)"
        windows = {}
        problem = ""
        for spec in (in_spec, out_spec) + ((ref,) if ref else ()):
            w, why = _window(series[spec.topic], m, label, spec.field)
            if w is None:
                problem = why
                break
            windows[str(spec)] = w
        if problem:
            if truncated and _cut_off(series, m, ts):
                outcomes.append(StepOutcome(m.step_index, m.frequency_hz, "missing",
                                            "the bag ends inside this step's window"))
                continue
            if skip_bad_steps:
                outcomes.append(StepOutcome(m.step_index, m.frequency_hz, "bad", problem))
                continue
            raise StepDataError(f"{path}: {problem}")
        freqs = list(m.frequencies_hz) or [m.frequency_hz]
        try:
            point = extract_step(windows[str(out_spec)] * out_scale, windows[str(in_spec)] * in_scale, ts,
                                 reference=None if ref is None else windows[str(ref)],
                                 frequencies_hz=freqs, periods=m.periods or None,
                                 step_index=m.step_index)
        except StepDataError as exc:
            if skip_bad_steps:
                outcomes.append(StepOutcome(m.step_index, m.frequency_hz, "bad", str(exc)))
                continue
            raise StepDataError(f"{path}: {exc}") from None
        outcomes.append(StepOutcome(m.step_index, m.frequency_hz, "ok", point=point))
    seen = {o.step_index for o in outcomes}
    if expected is not None:
        for k in range(expected):
            if k not in seen:
                outcomes.append(StepOutcome(k, float("nan"), "missing",
                                            "no step marker (the run or the bag ended before this step)"))
    outcomes.sort(key=lambda o: o.step_index)
    good = [o.point for o in outcomes if o.status == "ok"]
    if not good:
        reasons = "; ".join(f"step {o.step_index}: {o.reason}" for o in outcomes if o.reason)
        raise StepDataError(f"{path}: no complete step gave an FRF point ({reasons or 'no steps'})")
    table = table_from_steps(good)
    result = BagIdentification(path, in_spec, out_spec, ref, input_unit, output_unit, table, outcomes,
                               truncated, message_count, ts, expected)
    if truncated:
        result.notes.append(f"the bag is truncated ({truncation_reason}); complete steps: "
                            f"{result.complete_steps}; missing: {result.missing_steps}")
    return result


def _sample_period(series: TopicSeries) -> float:
    """Ts from the sample stamps (header.stamp = sample time, ARCHITECTURE.md) per tick of sequence;
    the log times only when there are no stamps (they carry the recorder's or a replay's timing)."""
    if "sequence" in series.fields and len(series) > 2:
        seq = series.fields["sequence"].astype(np.int64)
        if "header.stamp.sec" in series.fields:
            t = series.stamps_ns()
        else:
            t = series.log_time_ns
        dseq = np.diff(seq)
        ok = dseq > 0
        if np.any(ok):
            per_tick = np.diff(t)[ok] / dseq[ok]
            est = float(np.median(per_tick)) * 1e-9
            if est > 0 and math.isfinite(est):
                # snap to the rig tick when within 1 % (log times carry scheduling jitter)
                return DEFAULT_TICK_S if abs(est - DEFAULT_TICK_S) < 0.01 * DEFAULT_TICK_S else est
    return DEFAULT_TICK_S


def _expected_steps(reader: BagReader) -> Optional[int]:
    counts = [int(m.step_count) for _c, _t, m in reader.messages([PROGRESS_TOPIC], decode=True)
              if int(getattr(m, "step_count", 0)) > 0]
    return max(counts) if counts else None


def _cut_off(series: dict[str, TopicSeries], marker: StepMarker, ts: float) -> bool:
    """The window extends past the last recorded sample of some topic."""
    last = marker.first_sequence + marker.sample_count - 1
    for s in series.values():
        if "sequence" in s.fields and s.fields["sequence"].size and int(s.fields["sequence"].max()) < last:
            return True
        if "sequence" not in s.fields and s.log_time_ns.size and s.log_time_ns.max() < marker.window_end_ns - ts * 1e9:
            return True
    return False
