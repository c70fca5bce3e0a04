"""Counts ↔ volts ↔ SI through the signal-conditioning amplifiers (RIG.md §1, §9).

The microcontroller's converters are 12-bit over 0..Vref (0–5 V, RIG.md §1, §9).
Analog amplifiers sit between them and the rig:

- inputs:  pin_V = offset_V + gain · signal_V   (LVDT ±6 V → 0–5 V: gain 5/12, offset 2.5;
  pressure transducers 1–5 V straight through: gain 1, offset 0)
- outputs: the same relation read backwards by the output amplifier
  (DAC pin 0–5 V → drive ±10 V speed command: gain 0.25, offset 2.5)

ADC: counts = round(pin_V / Vref · 4095), clipped to 0..4095 (a clipped channel
is flagged saturated). DAC: the inverse. The drive takes a ±10 V speed command
(RIG.md §1) scaled by its own setting, ``rad_s_per_volt``; the roll-disturbance
servo takes a ±10 V roll-moment command scaled by ``nm_per_volt``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ahis_common.paramfile import Field

COUNTS_FULL_SCALE = 4095
"""12-bit converters (RIG.md §1, §9)."""


class ScalingError(ValueError):
    """A value cannot be converted (not finite)."""


@dataclass(frozen=True)
class Conditioning:
    """One amplifier: pin_V = offset_V + gain · signal_V, converter over 0..vref_v."""

    gain: float
    offset_v: float
    vref_v: float = 5.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.gain) and self.gain != 0.0):
            raise ScalingError(f"amplifier gain must be finite and non-zero, got {self.gain}")
        if not (math.isfinite(self.vref_v) and self.vref_v > 0):
            raise ScalingError(f"converter reference must be > 0 V, got {self.vref_v}")

    @property
    def volts_per_count(self) -> float:
        """Signal volts per converter count (the quantisation step at the transducer)."""
        return self.vref_v / COUNTS_FULL_SCALE / abs(self.gain)

    def signal_range_v(self) -> tuple[float, float]:
        """Signal volts at counts 0 and 4095, sorted.

        Returns
        -------
        tuple of float
            (lowest, highest) signal voltage the converter spans [V].
        """
        a, b = self.counts_to_volts(0), self.counts_to_volts(COUNTS_FULL_SCALE)
        return (min(a, b), max(a, b))

    def counts_to_volts(self, counts: int) -> float:
        """Signal volts of an ADC reading: (counts·Vref/4095 − offset)/gain.

        Parameters
        ----------
        counts : int
            Converter reading [ADC counts] (not range-checked).

        Returns
        -------
        float
            Signal voltage [V].
        """
        return (counts * self.vref_v / COUNTS_FULL_SCALE - self.offset_v) / self.gain

    def volts_to_counts(self, volts: float) -> tuple[int, bool]:
        """Converter counts of a signal voltage, and whether it was clipped to 0..4095.

        Parameters
        ----------
        volts : float
            Signal voltage [V].

        Returns
        -------
        tuple of (int, bool)
            Converter counts (0..4095, rounded), and True when the value was clipped to that range.

        Raises
        ------
        ScalingError
            When ``volts`` is not finite.
        """
        if not math.isfinite(volts):
            raise ScalingError(f"cannot convert {volts!r} V to converter counts")
        raw = round((self.offset_v + self.gain * volts) / self.vref_v * COUNTS_FULL_SCALE)
        clipped = min(max(raw, 0), COUNTS_FULL_SCALE)
        return int(clipped), clipped != raw


@dataclass(frozen=True)
class AnalogInputs:
    """The four AdcFrame channels, in message order."""

    lvdt_left: Conditioning
    lvdt_right: Conditioning
    pressure_left: Conditioning
    pressure_right: Conditioning

    NAMES = ("lvdt_left", "lvdt_right", "pressure_left", "pressure_right")

    def channels(self) -> tuple[Conditioning, ...]:
        """The four amplifiers in message order (:attr:`NAMES`).

        Returns
        -------
        tuple of Conditioning
            lvdt_left, lvdt_right, pressure_left, pressure_right.
        """
        return tuple(getattr(self, n) for n in self.NAMES)

    def to_volts(self, counts) -> tuple[list[float], int]:
        """Signal volts of the first four channels and the saturated-channel bit mask
        (bit i: channel i at 0 or 4095 counts, i.e. at the ADC range).

        Parameters
        ----------
        counts : sequence of int
            ADC readings [ADC counts] in message order; channels past the fourth are ignored.

        Returns
        -------
        tuple of (list of float, int)
            Signal voltages [V] and the saturated-channel bit mask.
        """
        volts, sat = [], 0
        for i, (ch, c) in enumerate(zip(self.channels(), counts)):
            volts.append(ch.counts_to_volts(c))
            if c <= 0 or c >= COUNTS_FULL_SCALE:
                sat |= 1 << i
        return volts, sat

    def to_counts(self, volts) -> tuple[list[int], int]:
        """Converter counts of the four channels' signal volts and the saturated-channel bit mask.

        Parameters
        ----------
        volts : sequence of float
            Signal voltages [V] in message order; values past the fourth are ignored.

        Returns
        -------
        tuple of (list of int, int)
            Counts [ADC counts] and the bit mask (bit i: channel i clipped, or at 0 or 4095 counts).

        Raises
        ------
        ScalingError
            When a voltage is not finite.
        """
        out, sat = [], 0
        for i, (ch, v) in enumerate(zip(self.channels(), volts)):
            c, clipped = ch.volts_to_counts(v)
            out.append(c)
            if clipped or c in (0, COUNTS_FULL_SCALE):
                sat |= 1 << i
        return out, sat


@dataclass(frozen=True)
class ScaledOutput:
    """A DAC channel driving a ±10 V command input: SI quantity ↔ volts ↔ counts."""

    amp: Conditioning
    si_per_volt: float      # e.g. rad/s per drive volt, N·m per servo volt

    def to_counts(self, value_si: float) -> tuple[int, bool]:
        """DAC counts for an SI command, and whether the DAC range clipped it.

        Parameters
        ----------
        value_si : float
            The command in SI units (rad/s for the motor drive, N·m for the disturbance servo).

        Returns
        -------
        tuple of (int, bool)
            DAC counts (0..4095), and True when the value was clipped to that range.

        Raises
        ------
        ScalingError
            When the value is not finite.
        """
        return self.amp.volts_to_counts(value_si / self.si_per_volt)

    def to_si(self, counts: int) -> float:
        """SI command that a DAC word drives (the inverse of :meth:`to_counts`).

        Parameters
        ----------
        counts : int
            DAC word [DAC counts].

        Returns
        -------
        float
            The command in SI units (rad/s for the motor drive, N·m for the disturbance servo).
        """
        return self.amp.counts_to_volts(counts) * self.si_per_volt

    def zero_counts(self) -> int:
        """Counts of a zero command (the amplifier's offset).

        Returns
        -------
        int
            DAC counts of a zero SI command.
        """
        return self.to_counts(0.0)[0]

    @property
    def si_per_count(self) -> float:
        return self.amp.volts_per_count * abs(self.si_per_volt)


@dataclass(frozen=True)
class RigScaling:
    inputs: AnalogInputs
    motor_drive: ScaledOutput
    disturbance: ScaledOutput


def _nonzero(v: float) -> str | None:
    return None if v != 0 else "must be non-zero"


_AMP = {"gain": Field("float", check=_nonzero, doc="pin volts per signal volt"),
        "offset_v": Field("float", doc="pin volts at zero signal")}

SCALING_SCHEMA = {
    "adc_vref_v": Field("float", check="positive", doc="ADC reference (full scale) [V]"),
    "dac_vref_v": Field("float", check="positive", doc="DAC full scale [V]"),
    "channels": {name: dict(_AMP) for name in AnalogInputs.NAMES},
    "motor_drive": {**_AMP, "rad_s_per_volt": Field("float", check=_nonzero,
                                                     doc="motor speed per drive command volt [rad/s/V]")},
    "disturbance": {**_AMP, "nm_per_volt": Field("float", check=_nonzero,
                                                  doc="roll moment per servo command volt [N·m/V]")},
}
"""paramfile schema of the scaling part of rig_bridge.yaml (also read by the fake device)."""


def scaling_from_config(cfg: dict) -> RigScaling:
    """RigScaling from a config validated against :data:`SCALING_SCHEMA`.

    Parameters
    ----------
    cfg : dict
        The scaling part of rig_bridge.yaml: ``adc_vref_v`` and ``dac_vref_v`` [V], the amplifier of
        each of ``channels``, ``motor_drive`` (with ``rad_s_per_volt``) and ``disturbance`` (``nm_per_volt``).

    Returns
    -------
    RigScaling
        The four input channels and the two DAC outputs.

    Raises
    ------
    ScalingError
        When a gain is zero or not finite, or a reference voltage is not > 0 V.
    """
    adc, dac = cfg["adc_vref_v"], cfg["dac_vref_v"]
    ch = cfg["channels"]
    inputs = AnalogInputs(*(Conditioning(ch[n]["gain"], ch[n]["offset_v"], adc) for n in AnalogInputs.NAMES))
    md, dist = cfg["motor_drive"], cfg["disturbance"]
    return RigScaling(
        inputs=inputs,
        motor_drive=ScaledOutput(Conditioning(md["gain"], md["offset_v"], dac), md["rad_s_per_volt"]),
        disturbance=ScaledOutput(Conditioning(dist["gain"], dist["offset_v"], dac), dist["nm_per_volt"]),
    )
