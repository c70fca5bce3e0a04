"""Road-roughness profiles from the ISO 8608 displacement PSD.

ISO 8608 classifies road profiles by the displacement power spectral density
in spatial frequency n [cycles/m]:

    G_d(n) = G_d(n0) · (n / n0)^(−w),   n0 = 0.1 cycles/m,  w = 2

with G_d(n0) the geometric mean of each class (A: 16e-6 m³, ×4 per class up to
H). A profile driven at speed v becomes a time signal with temporal frequency
f = n·v. The profile here is synthesised as a sum of cosines on the FFT grid of
the run (amplitude √(2·G_d(n_k)·Δn), uniformly random phase from the seed), over
the ISO 8608 band 0.011–2.83 cycles/m, so its one-sided PSD equals G_d inside
the band and is zero outside.

Left and right tracks: ``track_correlation`` ρ mixes an independent profile into
the right track, w_r = ρ·w_l + √(1−ρ²)·w_ind (frequency-independent coherence
ρ). ρ = 0 (default) gives independent tracks, the worst case for roll; ρ = 1
gives identical tracks (pure bounce, no roll input).
"""
from __future__ import annotations

import numpy as np

ISO8608_N0 = 0.1
"""Reference spatial frequency n0 [cycles/m]."""
ISO8608_WAVINESS = 2.0
"""Waviness exponent w of the ISO 8608 fit."""
ISO8608_BAND = (0.011, 2.83)
"""Spatial-frequency band of the ISO 8608 classification [cycles/m]."""
ISO8608_CLASS_GD_N0: dict[str, float] = {
    c: 16e-6 * 4.0 ** i for i, c in enumerate("ABCDEFGH")
}
"""Geometric mean G_d(n0) of each ISO 8608 class [m³] (A 16e-6, B 64e-6, C 256e-6, ...)."""


class RoadProfileError(ValueError):
    """A road profile was asked for with impossible settings."""


def iso8608_psd(spatial_frequency: np.ndarray, road_class: str) -> np.ndarray:
    """G_d(n) = G_d(n0)·(n/n0)^(−w) [m³] for spatial frequency n [cycles/m].

    Parameters
    ----------
    spatial_frequency : array_like
        Spatial frequency n [cycles/m] (any shape; n = 0 gives inf).
    road_class : str
        ISO 8608 class letter A–H (case-insensitive).

    Returns
    -------
    numpy.ndarray
        Displacement PSD G_d(n) [m³], same shape as ``spatial_frequency`` (not limited to the ISO 8608 band).

    Raises
    ------
    RoadProfileError
        For an unknown road class.
    """
    gd0 = _class_gd(road_class)
    n = np.asarray(spatial_frequency, dtype=float)
    return gd0 * (n / ISO8608_N0) ** (-ISO8608_WAVINESS)


def _class_gd(road_class: str) -> float:
    try:
        return ISO8608_CLASS_GD_N0[road_class.upper()]
    except (KeyError, AttributeError):
        raise RoadProfileError(
            f"unknown ISO 8608 road class {road_class!r}; use one of {', '.join(ISO8608_CLASS_GD_N0)}") from None


def iso8608_track(n_samples: int, sample_time: float, speed: float, road_class: str,
                  rng: np.random.Generator) -> np.ndarray:
    """One track's road displacement w(t) [m], n_samples at sample_time [s], vehicle speed [m/s].

    Parameters
    ----------
    n_samples : int
        Number of samples N (at least 4).
    sample_time : float
        Sample time Ts [s].
    speed : float
        Vehicle speed v [m/s] (> 0); temporal frequency f = n·v.
    road_class : str
        ISO 8608 class letter A–H (case-insensitive).
    rng : numpy.random.Generator
        Source of the uniformly random phases (draws N//2 + 1 values).

    Returns
    -------
    numpy.ndarray
        Road displacement w [m], shape (n_samples,), one-sided PSD G_d(n) inside the ISO 8608 band.

    Raises
    ------
    RoadProfileError
        If ``speed`` <= 0, ``n_samples`` < 4 or the road class is unknown.
    """
    if speed <= 0:
        raise RoadProfileError(f"vehicle speed must be > 0 m/s, got {speed!r}")
    if n_samples < 4:
        raise RoadProfileError(f"a road profile needs at least 4 samples, got {n_samples}")
    gd0 = _class_gd(road_class)
    freq_hz = np.fft.rfftfreq(n_samples, sample_time)
    spatial = freq_hz / speed                      # n = f / v
    dn = 1.0 / (n_samples * sample_time * speed)   # bin width in cycles/m
    in_band = (spatial >= ISO8608_BAND[0]) & (spatial <= ISO8608_BAND[1])
    amplitude = np.zeros_like(spatial)
    amplitude[in_band] = np.sqrt(2.0 * gd0 * (spatial[in_band] / ISO8608_N0) ** (-ISO8608_WAVINESS) * dn)
    phase = rng.uniform(0.0, 2.0 * np.pi, size=spatial.size)
    spectrum = 0.5 * n_samples * amplitude * np.exp(1j * phase)
    return np.fft.irfft(spectrum, n=n_samples)


def iso8608_tracks(n_samples: int, sample_time: float, speed: float, road_class: str = "C",
                   track_correlation: float = 0.0, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Left and right road displacement (w1, w2) [m]; deterministic for a given seed.

    Parameters
    ----------
    n_samples : int
        Number of samples of the run's grid.
    sample_time : float
        Sample time of the run's grid [s].
    speed : float
        Vehicle speed v [m/s]; temporal frequency f = n·v.
    road_class : str
        ISO 8608 class letter A–H.
    track_correlation : float
        ρ in [0, 1]; w_r = ρ·w_l + √(1−ρ²)·w_ind.
    seed : int
        Seed of the phase generator (numpy default_rng).

    Returns
    -------
    left, right : numpy.ndarray
        Road displacement w1, w2 [m] of the left and right track, each shape (n_samples,).

    Raises
    ------
    RoadProfileError
        If ``track_correlation`` is outside [0, 1], or for the settings ``iso8608_track`` refuses.
    """
    if not 0.0 <= track_correlation <= 1.0:
        raise RoadProfileError(f"track_correlation must be in [0, 1], got {track_correlation!r}")
    rng = np.random.default_rng(seed)
    left = iso8608_track(n_samples, sample_time, speed, road_class, rng)
    other = iso8608_track(n_samples, sample_time, speed, road_class, rng)
    right = track_correlation * left + np.sqrt(1.0 - track_correlation ** 2) * other
    return left, right
