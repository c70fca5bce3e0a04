"""Sensor signal chain (RIG.md §1, §9).

Emulation direction (plant): physical quantity → transducer voltage (inverse of the
calibrations) → additive white noise at a configured SNR → 12-bit quantisation and
saturation over the conditioning amplifier's range. Measurement direction (sensor
nodes): the calibrations applied to the (quantised) voltages.

- LVDT (table 6.1): D[mm] = −6.0037·V + 133.61. A body displacement x [m] about the
  static position reads D = D(V_static) + 1000·x, so V falls as the body rises.
  Each LVDT sits ``half_spacing_m`` left/right of the roll centre: x_left = x_s − s·φ_s,
  x_right = x_s + s·φ_s, hence φ_s = (x_right − x_left)/(2s), x_s = mean.
- Pressure (AST4100): P_left[bar] = 25·(V − 1.036), P_right[bar] = 25·(V − 0.940).
- Noise: σ_V = reference_rms_v · 10^(−snr_db/20) per channel, i.e. the SNR is that of
  a signal of the reference RMS (a typical test signal; RIG.md: ≈ 30 dB measured).
- ADC: 12 bits over the amplifier range in transducer volts (LVDT ±6 V per RIG.md §1,
  pressure 0–5 V), code = round((V − low)/LSB) clipped to [0, 2^bits − 1].
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ahis_common.paramfile import Field, load_parameters

LVDT_MM_PER_V = -6.0037
LVDT_OFFSET_MM = 133.61
PRESSURE_BAR_PER_V = 25.0
PA_PER_BAR = 1e5

CHANNELS = ("lvdt_left", "lvdt_right", "pressure_left", "pressure_right")
"""ADC channel order (AdcFrame fields and saturated_channels bits)."""


@dataclass(frozen=True)
class AdcRange:
    """One ADC channel behind its conditioning amplifier, in transducer volts."""

    low_v: float
    high_v: float
    bits: int = 12

    @property
    def lsb_v(self) -> float:
        return (self.high_v - self.low_v) / (2**self.bits - 1)

    def quantise(self, voltage_v: float) -> tuple[float, bool]:
        """(quantised voltage, saturated). Non-finite input reads as saturated low.

        Parameters
        ----------
        voltage_v : float
            Transducer voltage [V].

        Returns
        -------
        voltage : float
            The voltage of the nearest ADC code, clipped to [low_v, high_v] [V].
        saturated : bool
            True when clipped (or the input was not finite).
        """
        if not math.isfinite(voltage_v):
            return self.low_v, True
        top = 2**self.bits - 1
        code = round((voltage_v - self.low_v) / self.lsb_v)
        if code < 0:
            return self.low_v, True
        if code > top:
            return self.high_v, True
        return self.low_v + code * self.lsb_v, False


@dataclass(frozen=True)
class SensorConfig:
    """The sensor chain's configuration (config/sensors.yaml)."""

    lvdt_static_voltage_v: float = 0.0
    lvdt_half_spacing_m: float = 0.7
    lvdt_range: AdcRange = AdcRange(-6.0, 6.0)
    pressure_offset_left_v: float = 1.036
    pressure_offset_right_v: float = 0.940
    pressure_range: AdcRange = AdcRange(0.0, 5.0)
    noise_enabled: bool = True
    snr_db: float = 30.0
    lvdt_reference_rms_v: float = 1.0
    pressure_reference_rms_v: float = 0.2

    # -- calibrations (RIG.md §9) ------------------------------------------------
    def lvdt_voltage(self, displacement_m: float) -> float:
        """Inverse LVDT calibration: body displacement about static [m] → volts.

        Parameters
        ----------
        displacement_m : float
            Body displacement at the LVDT about the static position [m] (up positive).

        Returns
        -------
        float
            LVDT voltage [V] (the static voltage at 0; it falls as the body rises).
        """
        d_mm = LVDT_MM_PER_V * self.lvdt_static_voltage_v + LVDT_OFFSET_MM + 1e3 * displacement_m
        return (d_mm - LVDT_OFFSET_MM) / LVDT_MM_PER_V

    def lvdt_displacement(self, voltage_v: float) -> float:
        """LVDT calibration (table 6.1): volts → body displacement about static [m].

        Parameters
        ----------
        voltage_v : float
            LVDT voltage [V].

        Returns
        -------
        float
            Body displacement about the static position [m].
        """
        return (LVDT_MM_PER_V * voltage_v - LVDT_MM_PER_V * self.lvdt_static_voltage_v) * 1e-3

    def pressure_voltage(self, pressure_pa: float, side: str) -> float:
        """Inverse AST4100 calibration: gauge pressure [Pa] → volts.

        Parameters
        ----------
        pressure_pa : float
            Gauge pressure [Pa].
        side : str
            ``"left"`` or ``"right"`` (selects the transducer's offset voltage).

        Returns
        -------
        float
            Transducer voltage [V].

        Raises
        ------
        ValueError
            If ``side`` is neither ``"left"`` nor ``"right"``.
        """
        return pressure_pa / PA_PER_BAR / PRESSURE_BAR_PER_V + self._offset(side)

    def pressure(self, voltage_v: float, side: str) -> float:
        """AST4100 calibration: volts → gauge pressure [Pa].

        Parameters
        ----------
        voltage_v : float
            Transducer voltage [V].
        side : str
            ``"left"`` or ``"right"`` (selects the transducer's offset voltage).

        Returns
        -------
        float
            Gauge pressure [Pa].

        Raises
        ------
        ValueError
            If ``side`` is neither ``"left"`` nor ``"right"``.
        """
        return PRESSURE_BAR_PER_V * (voltage_v - self._offset(side)) * PA_PER_BAR

    def _offset(self, side: str) -> float:
        if side == "left":
            return self.pressure_offset_left_v
        if side == "right":
            return self.pressure_offset_right_v
        raise ValueError(f"side must be 'left' or 'right', got {side!r}")

    def roll_and_bounce(self, left_m: float, right_m: float) -> tuple[float, float]:
        """(φ_s [rad], x_s [m]) from the two LVDT displacements.

        Parameters
        ----------
        left_m : float
            Left LVDT displacement x_left [m].
        right_m : float
            Right LVDT displacement x_right [m].

        Returns
        -------
        roll_rad : float
            φ_s = (x_right − x_left)/(2·lvdt_half_spacing_m) [rad].
        bounce_m : float
            x_s = (x_left + x_right)/2 [m].
        """
        return (right_m - left_m) / (2.0 * self.lvdt_half_spacing_m), 0.5 * (left_m + right_m)

    def noise_sigmas_v(self) -> np.ndarray:
        """Noise standard deviation σ_V = reference_rms_v·10^(−snr_db/20) of each channel.

        Returns
        -------
        numpy.ndarray
            σ_V [V], shape (4,), in :data:`CHANNELS` order; zeros when noise is disabled.
        """
        if not self.noise_enabled:
            return np.zeros(4)
        f = 10.0 ** (-self.snr_db / 20.0)
        return np.array([self.lvdt_reference_rms_v * f] * 2 + [self.pressure_reference_rms_v * f] * 2)


SENSORS_SCHEMA = {
    "lvdt": {
        "static_voltage_v": Field("float", doc="LVDT output at the static body position [V]"),
        "half_spacing_m": Field("float", check="positive", doc="lateral distance of each LVDT from the roll centre [m]"),
        "range_low_v": Field("float", doc="conditioning amplifier input range, low end [V]"),
        "range_high_v": Field("float", doc="conditioning amplifier input range, high end [V]"),
    },
    "pressure": {
        "offset_left_v": Field("float", doc="measured offset voltage, left transducer [V]"),
        "offset_right_v": Field("float", doc="measured offset voltage, right transducer [V]"),
        "range_low_v": Field("float", doc="transducer output range into the ADC, low end [V]"),
        "range_high_v": Field("float", doc="transducer output range into the ADC, high end [V]"),
    },
    "adc_bits": Field("int", bounds=(2, 24), doc="ADC resolution of every channel [bits]"),
    "noise": {
        "enabled": Field("bool", doc="add the measured sensor noise (emulation)"),
        "snr_db": Field("float", check="positive", doc="signal-to-noise ratio of every channel [dB] (RIG.md §1)"),
        "lvdt_reference_rms_v": Field("float", check="positive", doc="LVDT signal RMS the SNR refers to [V]"),
        "pressure_reference_rms_v": Field("float", check="positive", doc="pressure signal RMS the SNR refers to [V]"),
    },
}


SENSORS_SECTION = "/**"
"""The section of a sensors file: a ROS 2 params file for every node (``/**: {ros__parameters: ...}``),
so the one file is the sensor nodes' ``--params-file`` and the plant's ``sensors_file``."""


def load_sensor_config(path) -> SensorConfig:
    """Read config/sensors.yaml (ahis_common.paramfile errors name file:line:key).

    Parameters
    ----------
    path : str or pathlib.Path
        The sensor configuration file (a params file: SENSORS_SECTION, ros__parameters laid out
        as SENSORS_SCHEMA).

    Returns
    -------
    SensorConfig
        The validated configuration (see :func:`sensor_config`).
    """
    return sensor_config(load_parameters(path, SENSORS_SCHEMA, section=SENSORS_SECTION), path)


def sensor_config(d: dict, source) -> SensorConfig:
    """The SensorConfig of values validated against SENSORS_SCHEMA (``source`` names them in errors).

    Parameters
    ----------
    d : dict
        Nested values as SENSORS_SCHEMA lays them out (sections lvdt, pressure, noise; adc_bits).
    source : str or pathlib.Path
        Where the values came from (e.g. the file path), named in the error message.

    Returns
    -------
    SensorConfig
        The configuration; both ADC ranges use ``adc_bits``.

    Raises
    ------
    ahis_common.paramfile.ParameterFileError
        If a section's ``range_high_v`` is not above its ``range_low_v``.
    """
    from ahis_common.paramfile import ParameterFileError
    for sec in ("lvdt", "pressure"):
        if not d[sec]["range_high_v"] > d[sec]["range_low_v"]:
            raise ParameterFileError(source, None, f"key '{sec}.range_high_v' must be > '{sec}.range_low_v'")
    lv, pr, nz = d["lvdt"], d["pressure"], d["noise"]
    return SensorConfig(lv["static_voltage_v"], lv["half_spacing_m"],
                        AdcRange(lv["range_low_v"], lv["range_high_v"], d["adc_bits"]),
                        pr["offset_left_v"], pr["offset_right_v"],
                        AdcRange(pr["range_low_v"], pr["range_high_v"], d["adc_bits"]),
                        nz["enabled"], nz["snr_db"], nz["lvdt_reference_rms_v"], nz["pressure_reference_rms_v"])


class SensorChain:
    """Physical quantities → ADC voltages (transducer volts) with noise and quantisation.

    Deterministic for a given ``numpy.random.Generator``: noise is drawn in blocks of
    ``block`` ticks (4 channels each) in a fixed order. The per-tick path is scalar
    Python on precomputed linear maps (no array allocation).
    """

    def __init__(self, config: SensorConfig, rng: np.random.Generator, block: int = 4096):
        self.config = config
        self._rng = rng
        self._sigma = config.noise_sigmas_v()
        self._block = block
        self._noise: list[list[float]] = []
        self._i = block
        c = config
        # V = gain·quantity + bias per channel (the inverse calibrations are affine)
        self._gain = [1e3 / LVDT_MM_PER_V] * 2 + [1.0 / (PA_PER_BAR * PRESSURE_BAR_PER_V)] * 2
        self._bias = [c.lvdt_voltage(0.0)] * 2 + [c.pressure_voltage(0.0, "left"), c.pressure_voltage(0.0, "right")]
        rngs = (c.lvdt_range, c.lvdt_range, c.pressure_range, c.pressure_range)
        self._low = [r.low_v for r in rngs]
        self._high = [r.high_v for r in rngs]
        self._lsb = [r.lsb_v for r in rngs]
        self._top = [2**r.bits - 1 for r in rngs]
        self.voltages = [0.0, 0.0, 0.0, 0.0]
        self.saturated_channels = 0

    def _refill(self) -> None:
        self._noise = (self._rng.standard_normal((self._block, 4)) * self._sigma).tolist()
        self._i = 0

    def sample(self, lvdt_left_m: float, lvdt_right_m: float, pressure_left_pa: float,
               pressure_right_pa: float) -> list[float]:
        """One tick: fills and returns ``self.voltages`` and ``self.saturated_channels``.

        Parameters
        ----------
        lvdt_left_m : float
            Left LVDT body displacement about static [m].
        lvdt_right_m : float
            Right LVDT body displacement about static [m].
        pressure_left_pa : float
            Left circuit gauge pressure [Pa].
        pressure_right_pa : float
            Right circuit gauge pressure [Pa].

        Returns
        -------
        list of float
            ``self.voltages``: the four quantised voltages with noise [V], :data:`CHANNELS` order
            (the same list object every tick); bit i of ``self.saturated_channels`` marks a clipped
            (or non-finite) channel i.
        """
        if self._i >= self._block:
            self._refill()
        noise = self._noise[self._i]
        self._i += 1
        gain, bias, low, lsb, top, out = self._gain, self._bias, self._low, self._lsb, self._top, self.voltages
        bits = 0
        for i, q in enumerate((lvdt_left_m, lvdt_right_m, pressure_left_pa, pressure_right_pa)):
            v = gain[i] * q + bias[i] + noise[i]
            if v != v or v in (math.inf, -math.inf):
                out[i] = low[i]
                bits |= 1 << i
                continue
            code = round((v - low[i]) / lsb[i])
            if code < 0:
                out[i] = low[i]
                bits |= 1 << i
            elif code > top[i]:
                out[i] = self._high[i]
                bits |= 1 << i
            else:
                out[i] = low[i] + code * lsb[i]
        self.saturated_channels = bits
        return out
