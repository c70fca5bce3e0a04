"""Roll-disturbance actuator (RIG.md §1): commanded vs achieved roll moment.

Modelled as a first-order servo Ṁ = ω_d (M_cmd − M). The source gives no figure;
we assume a bandwidth of 50 Hz (ω_d = 2π·50 rad/s, τ = 3.2 ms), well above the
0.1–10 Hz band so the achieved moment follows sweeps with < 0.2 dB / 11.3° lag at 10 Hz.
The FRF reference of the disturbance channel is the *commanded* moment.
"""
from __future__ import annotations

import math

import numpy as np

DEFAULT_SERVO_BANDWIDTH_HZ = 50.0


def servo_matrices(bandwidth_hz: float = DEFAULT_SERVO_BANDWIDTH_HZ) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of Ṁ = ω_d (M_cmd − M), state M [N·m], input M_cmd [N·m].

    Parameters
    ----------
    bandwidth_hz : float
        Servo bandwidth f_d [Hz], ω_d = 2π·f_d [rad/s]; must be > 0.

    Returns
    -------
    A : numpy.ndarray
        State matrix [[−ω_d]], shape (1, 1) [1/s].
    B : numpy.ndarray
        Input matrix [[ω_d]], shape (1, 1) [1/s].

    Raises
    ------
    ValueError
        If ``bandwidth_hz`` is not > 0.
    """
    if not bandwidth_hz > 0:
        raise ValueError(f"disturbance servo bandwidth must be > 0 Hz, got {bandwidth_hz}")
    w = 2.0 * math.pi * bandwidth_hz
    return np.array([[-w]]), np.array([[w]])
