"""Frequency-response points from recorded steps, and FRF tables (RIG.md §10, §11).

One FRF point per excited frequency line (RIG.md §10, "forced vibration"):
take the FFT of the reference, input and output of a record that spans a whole
number of periods; the excitation bin k is the largest-magnitude bin of the
reference (else of the input), DC excluded; the point is

    W = Y(k) / U(k),   |W| in dB = 20·log10|W|,   ∠W in degrees,   f = k / (N·Ts).

Offsets, drift and broadband noise fall outside bin k. A multisine record gives
one point per excited line (every harmonic of the fundamental listed in the
step's ``frequencies_hz``).

**Uncertainty of a point.** σ_W² = E|Ŵ − W|² (complex), estimated two ways and
pooled by their degrees of freedom:

- *neighbouring bins*: with P ≥ 2 periods the bins between the multiples of the
  fundamental's bin P carry no excitation, only noise (and leakage of what has
  not settled). Their mean power near bin k, from the linearly detrended record,
  estimates the noise power of Y(k) (likewise of U(k)), so
  σ_W² ≈ (σ_Y² + |W|²·σ_U²)/|U(k)|² (first order, input and output noise
  uncorrelated); 2·2L real degrees of freedom from L bins a side.
- *spread over periods*: the record cut into its P single-period segments
  (boundaries rounded to samples; each segment demodulated at the exact line
  frequency) gives W_p; their spread over P is the standard error of the
  whole-record point, σ_W² ≈ Σ|W_p − W̄|²/((P − 1)·P); 2·(P − 1) degrees of freedom.
  The coherence is γ² = |Σ U_p* Y_p|² / (Σ|U_p|² · Σ|Y_p|²).

In magnitude and phase (a circular complex error, half its power in each of
the radial and tangential directions): σ_dB = (20/ln 10)·σ_W/(|W|·√2),
σ_φ = σ_W/(|W|·√2) rad — the inverse of :meth:`FrfTable.sigma_complex`. A
single-period record (P = 1) gives no uncertainty (None).

Tables are ``freq_hz, magnitude_db | magnitude, phase_deg`` CSV files like
../shared/spec/data, with optional ``std_magnitude_db, std_phase_deg,
coherence`` columns (the standard deviations of the points; the names
``magnitude_std_db, phase_std_deg`` are read too).
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from ahis_sysid.core.errors import FrfTableError, StepDataError

MIN_SAMPLES_PER_PERIOD = 4
"""Fewer samples per excitation period than this cannot resolve the sine (Nyquist plus margin)."""
MIN_STEP_SAMPLES = 16
"""A record shorter than this is rejected outright."""
WHOLE_PERIOD_TOLERANCE = 1e-3
"""|cycles − round(cycles)| below this counts as a whole number of periods."""
NOISE_BINS_PER_SIDE = 12
"""L: noise bins taken on each side of an excited line (near enough that the noise is flat there)."""
_STD_ALIASES = {"magnitude_std_db": "std_magnitude_db", "phase_std_deg": "std_phase_deg"}


@dataclass
class FrfTable:
    """Frequency-response points, sorted by frequency.

    Attributes
    ----------
    freq_hz : (N_f,) excitation frequencies [Hz]
    response : (N_f,) complex FRF W = Y/U (output unit per input unit)
    std_magnitude_db, std_phase_deg : (N_f,) standard deviation of each point [dB],
        [deg] (module docstring), or None when unknown (single period / table without them)
    coherence : (N_f,) γ² over periods, or None
    """

    freq_hz: np.ndarray
    response: np.ndarray
    std_magnitude_db: Optional[np.ndarray] = None
    std_phase_deg: Optional[np.ndarray] = None
    coherence: Optional[np.ndarray] = None
    notes: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.freq_hz = np.asarray(self.freq_hz, dtype=float)
        self.response = np.asarray(self.response, dtype=complex)
        if self.freq_hz.shape != self.response.shape or self.freq_hz.ndim != 1:
            raise FrfTableError(f"freq_hz {self.freq_hz.shape} and response {self.response.shape} "
                                "must be 1-D arrays of the same length")

    def __len__(self) -> int:
        return int(self.freq_hz.size)

    @property
    def omega_rad_s(self) -> np.ndarray:
        return 2.0 * math.pi * self.freq_hz

    @property
    def magnitude_db(self) -> np.ndarray:
        return 20.0 * np.log10(np.abs(self.response))

    @property
    def phase_deg(self) -> np.ndarray:
        """∠W in degrees, unwrapped along frequency (continuous, starting in (−180, 180])."""
        return np.degrees(np.unwrap(np.angle(self.response)))

    def sigma_complex(self) -> Optional[np.ndarray]:
        """Standard deviation of W as a complex number, from the dB and degree spreads.

        σ_W ≈ |W|·sqrt((ln10/20·σ_dB)² + σ_φ²) (first order: a relative magnitude
        error and a phase error are orthogonal perturbations of W).

        Returns
        -------
        numpy.ndarray or None
            (N_f,) σ_W per point (output unit per input unit), or None when either std column is absent.
        """
        if self.std_magnitude_db is None or self.std_phase_deg is None:
            return None
        rel = (math.log(10.0) / 20.0) * self.std_magnitude_db
        return np.abs(self.response) * np.hypot(rel, np.radians(self.std_phase_deg))

    def sorted(self) -> "FrfTable":
        """A copy of the table with its points (and std/coherence columns) in ascending frequency order.

        Returns
        -------
        FrfTable
            The reordered table (stable sort; ``notes`` copied).
        """
        order = np.argsort(self.freq_hz, kind="stable")
        pick = (lambda a: None if a is None else np.asarray(a)[order])
        return FrfTable(self.freq_hz[order], self.response[order], pick(self.std_magnitude_db),
                        pick(self.std_phase_deg), pick(self.coherence), list(self.notes))


@dataclass
class StepPoint:
    """FRF points of one recorded step (one line for a sine, several for a multisine)."""

    step_index: int
    freq_hz: np.ndarray
    response: np.ndarray
    std_magnitude_db: Optional[np.ndarray]
    std_phase_deg: Optional[np.ndarray]
    coherence: Optional[np.ndarray]
    periods: int
    samples: int


def _bins_for(n_samples: int, sample_period_s: float, freqs_hz: Sequence[float]) -> np.ndarray:
    return np.rint(np.asarray(freqs_hz, dtype=float) * n_samples * sample_period_s).astype(int)


def whole_period_length(n_samples: int, sample_period_s: float, fundamental_hz: float,
                        step_label: str = "step") -> tuple[int, int]:
    """Largest record ≤ n_samples holding a whole number of fundamental periods.

    Returns (samples, periods). Raises StepDataError if not even one period fits
    or the sampling cannot resolve the frequency.

    Parameters
    ----------
    n_samples : int
        Samples in the record.
    sample_period_s : float
        Sample period Ts [s].
    fundamental_hz : float
        Fundamental (excitation) frequency [Hz]; must be positive and finite.
    step_label : str
        Prefix of the error messages.

    Returns
    -------
    tuple of (int, int)
        (samples, periods): the record length to use and the whole periods it holds; the full
        ``n_samples`` when it already spans a whole number of periods (within ``WHOLE_PERIOD_TOLERANCE``).

    Raises
    ------
    StepDataError
        Non-positive or non-finite frequency, fewer than ``MIN_SAMPLES_PER_PERIOD`` samples per
        period, or less than one whole period in the record.
    """
    if not (fundamental_hz > 0 and math.isfinite(fundamental_hz)):
        raise StepDataError(f"{step_label}: excitation frequency {fundamental_hz!r} Hz is not a positive number")
    samples_per_period = 1.0 / (fundamental_hz * sample_period_s)
    if samples_per_period < MIN_SAMPLES_PER_PERIOD:
        raise StepDataError(
            f"{step_label}: {fundamental_hz:g} Hz has only {samples_per_period:.2f} samples per period at "
            f"Ts = {sample_period_s:g} s (need ≥ {MIN_SAMPLES_PER_PERIOD})")
    cycles = n_samples / samples_per_period
    whole = int(math.floor(cycles + WHOLE_PERIOD_TOLERANCE))
    if whole < 1:
        raise StepDataError(
            f"{step_label}: {n_samples} samples span {cycles:.3f} periods of {fundamental_hz:g} Hz — "
            "no whole period recorded (record longer or excite faster)")
    if abs(cycles - round(cycles)) <= WHOLE_PERIOD_TOLERANCE:
        return n_samples, int(round(cycles))
    return int(round(whole * samples_per_period)), whole


def extract_step(output: np.ndarray, input_: np.ndarray, sample_period_s: float, *,
                 reference: Optional[np.ndarray] = None,
                 frequencies_hz: Optional[Sequence[float]] = None,
                 periods: Optional[int] = None,
                 step_index: int = 0) -> StepPoint:
    """FRF point(s) of one step record (RIG.md §10).

    Parameters
    ----------
    output : numpy.ndarray
        (N,) output samples y at the tick, aligned with ``input_``.
    input_ : numpy.ndarray
        (N,) input samples u at the tick.
    sample_period_s : float
        Ts [s].
    reference : numpy.ndarray, optional
        (N,) reference command (the excitation); picks the bin when given.
    frequencies_hz : sequence of float, optional
        Excited lines [Hz] (a sine: one frequency; a multisine: every line);
        None: the single line found as the largest non-DC bin of the reference/input.
    periods : int, optional
        Whole periods of the fundamental in the record, if known (else derived).
    step_index : int
        For messages and bookkeeping.

    Returns
    -------
    StepPoint
        W = Y(k)/U(k) at each line, and per-period std/coherence when P ≥ 2.

    Raises
    ------
    StepDataError
        Mismatched lengths, fewer than ``MIN_STEP_SAMPLES`` samples, a non-finite sample, no
        whole period, no excitation, lines outside (0, Nyquist], a marker that disagrees with the
        reference or the record, or an input with no content at a line.
    """
    label = f"step {step_index}"
    y = np.asarray(output, dtype=float)
    u = np.asarray(input_, dtype=float)
    r = None if reference is None else np.asarray(reference, dtype=float)
    n = y.size
    if u.size != n or (r is not None and r.size != n):
        raise StepDataError(f"{label}: output, input and reference have different lengths "
                            f"({n}, {u.size}, {None if r is None else r.size})")
    if n < MIN_STEP_SAMPLES:
        raise StepDataError(f"{label}: only {n} samples (need ≥ {MIN_STEP_SAMPLES})")
    for name, arr in (("output", y), ("input", u), ("reference", r)):
        if arr is not None and not np.all(np.isfinite(arr)):
            bad = int(np.flatnonzero(~np.isfinite(arr))[0])
            raise StepDataError(f"{label}: non-finite {name} sample at index {bad}")

    if frequencies_hz is not None and len(frequencies_hz) > 0:
        lines_hz = np.asarray(frequencies_hz, dtype=float)
        fundamental = float(lines_hz.min()) if len(lines_hz) == 1 else _fundamental(lines_hz)
        n_used, n_periods = whole_period_length(n, sample_period_s, fundamental, label)
        if periods is not None and periods >= 1 and n_used == n and periods != n_periods:
            raise StepDataError(f"{label}: marker says {periods} periods but {n} samples at "
                                f"{fundamental:g} Hz hold {n_periods}")
        y, u = y[:n_used], u[:n_used]
        r = None if r is None else r[:n_used]
        bins = _bins_for(n_used, sample_period_s, lines_hz)
    else:
        n_used = n
        excitation = r if r is not None else u
        spectrum = np.abs(np.fft.rfft(excitation - excitation.mean()))
        spectrum[0] = 0.0
        k = int(np.argmax(spectrum))
        if k < 1 or spectrum[k] == 0.0:
            raise StepDataError(f"{label}: the {'reference' if r is not None else 'input'} has no excitation "
                                "(all non-DC bins are zero)")
        bins = np.array([k])
        n_periods = periods if periods else k
    if np.any(bins < 1) or np.any(bins > n_used // 2):
        raise StepDataError(f"{label}: excited lines {list(np.asarray(frequencies_hz))} Hz fall outside "
                            f"(0, Nyquist] for {n_used} samples at Ts = {sample_period_s:g} s")
    if frequencies_hz is not None and r is not None and len(bins) == 1:
        # the bin is the largest non-DC reference bin (RIG.md §10); a marker that disagrees is an error
        spectrum = np.abs(np.fft.rfft(r - r.mean()))
        spectrum[0] = 0.0
        k_ref = int(np.argmax(spectrum))
        if spectrum[k_ref] > 0 and k_ref != bins[0]:
            raise StepDataError(f"{label}: the reference's largest bin is {k_ref / (n_used * sample_period_s):g} Hz, "
                                f"the marker says {lines_hz[0]:g} Hz")

    Y = np.fft.rfft(y)[bins]
    U = np.fft.rfft(u)[bins]
    if np.any(U == 0):
        raise StepDataError(f"{label}: the input has no content at the excited line(s)")
    response = Y / U
    freq = bins / (n_used * sample_period_s)

    std_db = std_deg = coh = None
    if n_periods >= 2:
        var_w, coh = _point_variance(y, u, bins, response, U, n_periods, freq, sample_period_s)
        rel = np.sqrt(var_w / 2.0) / np.abs(response)
        std_db = (20.0 / math.log(10.0)) * rel
        std_deg = np.degrees(rel)
    return StepPoint(step_index, freq, response, std_db, std_deg, coh, int(n_periods), int(n_used))


def _noise_power(x: np.ndarray, bins: np.ndarray, k0: int) -> tuple[np.ndarray, int]:
    """Mean |X(j)|² over the L nearest non-excited bins each side of every bin (j not a multiple of k0).

    The excited lines (every multiple of k0) and DC are taken out and the rest is
    linearly detrended, so a slow drift does not read as noise (detrending the raw
    record would leak the sine itself into every bin). Returns (power per bin,
    real degrees of freedom per bin).
    """
    n = x.size
    X = np.fft.rfft(x)
    X[::k0] = 0.0
    rest = np.fft.irfft(X, n)
    t = np.arange(n)
    X = np.fft.rfft(rest - np.polyval(np.polyfit(t, rest, 1), t))
    top = n // 2 - (1 if n % 2 == 0 else 0)      # the Nyquist bin of an even record is real: left out
    power = np.empty(bins.size)
    dof = 0
    for i, k in enumerate(bins):
        picked: list[int] = []
        for side in (-1, 1):
            j, got = int(k), 0
            while got < NOISE_BINS_PER_SIDE:
                j += side
                if j < 1 or j > top:
                    break
                if j % k0:
                    picked.append(j)
                    got += 1
        power[i] = float(np.mean(np.abs(X[picked]) ** 2)) if picked else float("nan")
        dof = 2 * len(picked) if i == 0 else min(dof, 2 * len(picked))
    return power, dof


def _point_variance(y: np.ndarray, u: np.ndarray, bins: np.ndarray, response: np.ndarray, U: np.ndarray,
                    n_periods: int, lines_hz: np.ndarray, sample_period_s: float
                    ) -> tuple[np.ndarray, Optional[np.ndarray]]:
    """σ_W² of each line (neighbouring bins pooled with the spread over periods) and γ² (module docstring)."""
    n = y.size
    k0 = int(round(n_periods))
    estimates: list[tuple[np.ndarray, int]] = []
    if k0 >= 2:
        py, dof_y = _noise_power(y, bins, k0)
        pu, _ = _noise_power(u, bins, k0)
        if dof_y > 0 and np.all(np.isfinite(py)):
            estimates.append(((py + np.abs(response) ** 2 * pu) / np.abs(U) ** 2, dof_y))
    # single-period segments, demodulated at the exact line frequencies
    edges = np.rint(np.arange(n_periods + 1) * n / n_periods).astype(int)
    Yp = np.empty((n_periods, bins.size), dtype=complex)
    Up = np.empty_like(Yp)
    for p in range(n_periods):
        a, b = edges[p], edges[p + 1]
        phasor = np.exp(-2j * math.pi * np.outer(np.arange(a, b) * sample_period_s, lines_hz))
        Yp[p] = (y[a:b] - y[a:b].mean()) @ phasor
        Up[p] = (u[a:b] - u[a:b].mean()) @ phasor
    coh = None
    if np.all(Up != 0):
        Wp = Yp / Up
        spread = np.sum(np.abs(Wp - Wp.mean(axis=0)) ** 2, axis=0) / ((n_periods - 1) * n_periods)
        estimates.append((spread, 2 * (n_periods - 1)))
        coh = np.abs(np.sum(np.conj(Up) * Yp, axis=0)) ** 2 / (
            np.sum(np.abs(Up) ** 2, axis=0) * np.sum(np.abs(Yp) ** 2, axis=0))
    total = sum(d for _, d in estimates)
    var = sum(v * d for v, d in estimates) / total
    return np.asarray(var, dtype=float), coh


def _fundamental(lines_hz: np.ndarray) -> float:
    """Fundamental of a multisine's lines: their greatest common divisor (to 1e-9 relative)."""
    f0 = float(lines_hz.min())
    ratios = lines_hz / f0
    if np.allclose(ratios, np.rint(ratios), atol=1e-6):
        return f0
    # lines not multiples of the lowest: gcd on a fine grid
    scale = 1e6
    g = 0
    for v in np.rint(lines_hz * scale).astype(np.int64):
        g = math.gcd(g, int(v))
    return g / scale


def table_from_steps(points: Sequence[StepPoint]) -> FrfTable:
    """Concatenate step points into one table sorted by frequency.

    Parameters
    ----------
    points : sequence of StepPoint
        The steps' FRF points; a std/coherence column is kept only if every point has it.

    Returns
    -------
    FrfTable
        All points, sorted by frequency.

    Raises
    ------
    StepDataError
        When ``points`` is empty.
    """
    if not points:
        raise StepDataError("no step gave an FRF point")
    cat = (lambda name: None if any(getattr(p, name) is None for p in points)
           else np.concatenate([getattr(p, name) for p in points]))
    table = FrfTable(np.concatenate([p.freq_hz for p in points]), np.concatenate([p.response for p in points]),
                     cat("std_magnitude_db"), cat("std_phase_deg"), cat("coherence"))
    return table.sorted()


# ---------------------------------------------------------------- CSV tables

def read_frf_csv(path: str | Path, magnitude: Optional[str] = None) -> FrfTable:
    """Read an FRF table (``freq_hz,magnitude_db,phase_deg`` or ``freq_hz,magnitude,phase_deg``).

    Raises FrfTableError naming file:line and column for a missing column, a
    non-numeric or non-finite value, a non-positive frequency or |W| ≤ 0.

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV file (lines starting with ``#`` and blank lines are skipped).
    magnitude : {'db', 'abs'}, optional
        Override what the header says: magnitude column in dB or absolute.

    Returns
    -------
    FrfTable
        The points sorted by frequency [Hz], with the optional std [dB], [deg] and coherence columns.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise FrfTableError(f"{path}: cannot read ({exc.strerror})") from None
    rows = list(csv.reader(line for line in text.splitlines() if line.strip() and not line.startswith("#")))
    if not rows:
        raise FrfTableError(f"{path}: empty file")
    header = [h.strip() for h in rows[0]]
    col = {_STD_ALIASES.get(name, name): i for i, name in enumerate(header)}
    if "freq_hz" not in col or "phase_deg" not in col:
        raise FrfTableError(f"{path}:1: header {','.join(header)!r} needs freq_hz and phase_deg columns")
    mag_col = "magnitude_db" if "magnitude_db" in col else "magnitude" if "magnitude" in col else None
    if mag_col is None:
        raise FrfTableError(f"{path}:1: header needs a magnitude_db (dB) or magnitude (absolute) column")
    if magnitude not in (None, "db", "abs"):
        raise FrfTableError(f"magnitude must be 'db' or 'abs', not {magnitude!r}")
    in_db = (mag_col == "magnitude_db") if magnitude is None else (magnitude == "db")

    wanted = ["freq_hz", mag_col, "phase_deg"] + [c for c in ("std_magnitude_db", "std_phase_deg", "coherence")
                                                    if c in col]
    data: dict[str, list[float]] = {c: [] for c in wanted}
    for lineno, row in enumerate(rows[1:], start=2):
        for c in wanted:
            try:
                value = float(row[col[c]])
            except IndexError:
                raise FrfTableError(f"{path}:{lineno}: missing value in column {c!r}") from None
            except ValueError:
                raise FrfTableError(f"{path}:{lineno}: {c} = {row[col[c]]!r} is not a number") from None
            if not math.isfinite(value):
                raise FrfTableError(f"{path}:{lineno}: {c} = {row[col[c]]!r} is not finite")
            data[c].append(value)
    if not data["freq_hz"]:
        raise FrfTableError(f"{path}: no data rows")
    freq = np.array(data["freq_hz"])
    if np.any(freq <= 0):
        bad = int(np.flatnonzero(freq <= 0)[0])
        raise FrfTableError(f"{path}:{bad + 2}: freq_hz = {freq[bad]:g} must be > 0")
    mag = np.array(data[mag_col])
    if in_db:
        abs_mag = 10.0 ** (mag / 20.0)
    else:
        if np.any(mag <= 0):
            bad = int(np.flatnonzero(mag <= 0)[0])
            raise FrfTableError(f"{path}:{bad + 2}: absolute magnitude {mag[bad]:g} must be > 0 "
                                "(is the column in dB? use --magnitude db)")
        abs_mag = mag
    response = abs_mag * np.exp(1j * np.radians(np.array(data["phase_deg"])))
    opt = (lambda c: np.array(data[c]) if c in data else None)
    return FrfTable(freq, response, opt("std_magnitude_db"), opt("std_phase_deg"), opt("coherence")).sorted()


def write_frf_csv(table: FrfTable, path: str | Path) -> Path:
    """Write the table as ``freq_hz,magnitude_db,phase_deg[,std_magnitude_db,std_phase_deg,coherence]``.

    Parameters
    ----------
    table : FrfTable
        The points; optional columns are written only when present.
    path : str or pathlib.Path
        The CSV file to write (overwritten).

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    path = Path(path)
    cols = ["freq_hz", "magnitude_db", "phase_deg"]
    values = [table.freq_hz, table.magnitude_db, table.phase_deg]
    for name in ("std_magnitude_db", "std_phase_deg", "coherence"):
        arr = getattr(table, name)
        if arr is not None:
            cols.append(name)
            values.append(arr)
    with path.open("w", newline="") as fh:
        fh.write(",".join(cols) + "\n")
        for row in zip(*values):
            fh.write(",".join(f"{v:.10g}" for v in row) + "\n")
    return path
