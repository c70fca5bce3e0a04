"""Predictions of a discrete compensator on a plant model (RIG.md §10 validation).

The loop is predicted in discrete time, exactly as it runs in lockstep: the
plant (command and disturbance channels, research units) is discretised with
a zero-order hold at Ts, y_k is sampled at t_k, u_k (computed from y_k, current
estimator form) is held over [t_k, t_k+1). The compensator is the linear map
y → u of :func:`compensator_ss` (armed, unsaturated, no excitation).

    roll = P_w w + P_u u,  u = C_d roll   ⇒   roll = P_w w / (1 − P_u C_d)

so the attenuation at a frequency is |1/(1 − P_u C_d)| in dB (sensitivity),
independent of the disturbance channel's own dynamics.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ahis_lqg.core.design import StateSpace, as_state_space, c2d_zoh


@dataclass(frozen=True)
class PlantChannels:
    """A plant model with two inputs: motor-speed command and roll disturbance; output roll.

    Continuous, research units (command_unit, kN·m → mrad). B[:, 0] is the command
    channel, B[:, 1] the disturbance channel.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    name: str = "plant"

    def discrete(self, ts: float) -> StateSpace:
        """Zero-order-hold discretisation of the two-input plant at ``ts``.

        Parameters
        ----------
        ts : float
            Sample time [s], > 0.

        Returns
        -------
        StateSpace
            Discrete model, inputs [command, disturbance], output roll, D = 0.
        """
        return c2d_zoh(as_state_space(self.A, self.B, self.C, np.zeros((1, 2))), ts)


def compensator_ss(Ad, Bd, C, K, M, Lw) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Discrete state space (Ac, Bc, Cc, Dc) of the current-estimate LQG, y → u.

    State: the a-priori estimate x̂[k|k−1] (see ahis_lqg.core.design).

    Parameters
    ----------
    Ad : np.ndarray
        Discrete state matrix, n x n.
    Bd : np.ndarray
        Discrete input matrix, n x 1.
    C : np.ndarray
        Output matrix, 1 x n.
    K : np.ndarray
        LQR gain, 1 x n (u = −K x̂).
    M : np.ndarray
        Current-estimate Kalman gain, n x 1.
    Lw : np.ndarray
        Noise cross-term correction of the time update, L − Ad M, n x 1.

    Returns
    -------
    Ac : np.ndarray
        (Ad − Bd K)(I − M C) − Lw C, n x n.
    Bc : np.ndarray
        (Ad − Bd K) M + Lw, n x 1.
    Cc : np.ndarray
        −K (I − M C), 1 x n.
    Dc : np.ndarray
        −K M, 1 x 1.
    """
    n = Ad.shape[0]
    F = np.eye(n) - M @ C
    AB = Ad - Bd @ K
    Ac = AB @ F - Lw @ C
    Bc = AB @ M + Lw
    Cc = -K @ F
    Dc = -K @ M
    return Ac, Bc, Cc, Dc


def _frf(A, B, C, D, z: np.ndarray) -> np.ndarray:
    n = A.shape[0]
    out = np.empty(z.shape, dtype=complex)
    for i, zi in enumerate(z):
        out[i] = (C @ np.linalg.solve(zi * np.eye(n) - A, B) + D)[0, 0]
    return out


@dataclass(frozen=True)
class Prediction:
    freq_hz: np.ndarray
    open_loop_db: np.ndarray       # |roll/w| without control
    closed_loop_db: np.ndarray     # |roll/w| with the compensator
    attenuation_db: np.ndarray     # open − closed (positive: control reduces roll)
    peak_open_hz: float
    peak_attenuation_db: float     # open-loop peak − closed-loop peak [dB]
    gain_margin_db: float
    phase_margin_deg: float
    closed_loop_stable: bool
    closed_loop_poles: np.ndarray  # z-plane


def closed_loop_matrices(plant_d: StateSpace, comp: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Discrete closed loop (plant ⊕ compensator), input w, output roll.

    Parameters
    ----------
    plant_d : StateSpace
        Discrete plant, inputs [command, disturbance], output roll (its D is not used).
    comp : tuple
        (Ac, Bc, Cc, Dc) of the compensator (:func:`compensator_ss`).

    Returns
    -------
    Acl : np.ndarray
        Closed-loop state matrix, plant states then compensator states.
    Bcl : np.ndarray
        Disturbance input column.
    Ccl : np.ndarray
        Roll output row.
    """
    Ac, Bc, Cc, Dc = comp
    Ap, Bp, Cp = plant_d.A, plant_d.B, plant_d.C
    Bu, Bw = Bp[:, :1], Bp[:, 1:2]
    top = np.hstack([Ap + Bu @ Dc @ Cp, Bu @ Cc])
    bot = np.hstack([Bc @ Cp, Ac])
    Acl = np.vstack([top, bot])
    Bcl = np.vstack([Bw, np.zeros((Ac.shape[0], 1))])
    Ccl = np.hstack([Cp, np.zeros((1, Ac.shape[0]))])
    return Acl, Bcl, Ccl


def predict(plant: PlantChannels, comp: tuple, ts: float,
            freq_hz: np.ndarray | None = None) -> Prediction:
    """Disturbance → roll FRF with and without the compensator, margins, attenuation.

    Parameters
    ----------
    plant : PlantChannels
        Continuous plant with command and disturbance inputs (discretised here by zero-order hold).
    comp : tuple
        (Ac, Bc, Cc, Dc) of the discrete compensator.
    ts : float
        Sample time [s].
    freq_hz : np.ndarray, optional
        Frequencies [Hz]; None: 400 log-spaced from 0.1 to 10 Hz.

    Returns
    -------
    Prediction
        |roll/w| open and closed loop and the attenuation [dB] at ``freq_hz``, the open-loop peak
        frequency [Hz], the peak attenuation [dB], the gain margin [dB] and phase margin [deg] (inf
        when none), closed-loop stability and poles (z-plane).
    """
    import control
    freq_hz = np.logspace(-1, 1, 400) if freq_hz is None else np.asarray(freq_hz, dtype=float)
    pd = plant.discrete(ts)
    z = np.exp(1j * 2 * np.pi * freq_hz * ts)
    Pw = _frf(pd.A, pd.B[:, 1:2], pd.C, np.zeros((1, 1)), z)
    Pu = _frf(pd.A, pd.B[:, :1], pd.C, np.zeros((1, 1)), z)
    Cd = _frf(*comp, z)
    closed = Pw / (1 - Pu * Cd)
    open_db = 20 * np.log10(np.abs(Pw))
    closed_db = 20 * np.log10(np.abs(closed))
    Acl, _, _ = closed_loop_matrices(pd, comp)
    poles = np.linalg.eigvals(Acl)
    # loop gain in the negative-feedback convention: 1 + Lg = 1 − P_u C_d
    Ac, Bc, Cc, Dc = comp
    loop = -control.ss(pd.A, pd.B[:, :1], pd.C, 0, ts) * control.ss(Ac, Bc, Cc, Dc, ts)
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gm, pm = control.stability_margins(loop)[:2]
    i_peak = int(np.argmax(open_db))
    return Prediction(
        freq_hz=freq_hz, open_loop_db=open_db, closed_loop_db=closed_db,
        attenuation_db=open_db - closed_db, peak_open_hz=float(freq_hz[i_peak]),
        peak_attenuation_db=float(open_db.max() - closed_db.max()),
        gain_margin_db=float(20 * np.log10(gm)) if np.isfinite(gm) and gm > 0 else float("inf"),
        phase_margin_deg=float(pm) if np.isfinite(pm) else float("inf"),
        closed_loop_stable=bool(np.max(np.abs(poles)) < 1.0), closed_loop_poles=poles,
    )


def attenuation_at(plant: PlantChannels, comp: tuple, ts: float, freq_hz: float) -> float:
    """Predicted attenuation [dB] of the roll response to a disturbance sine at ``freq_hz``.

    Parameters
    ----------
    plant : PlantChannels
        Continuous plant with command and disturbance inputs.
    comp : tuple
        (Ac, Bc, Cc, Dc) of the discrete compensator.
    ts : float
        Sample time [s].
    freq_hz : float
        Disturbance frequency [Hz].

    Returns
    -------
    float
        20·log10|1 − P_u C_d| [dB]; positive: the compensator reduces the roll.
    """
    pd = plant.discrete(ts)
    z = np.array([np.exp(1j * 2 * np.pi * freq_hz * ts)])
    Pu = _frf(pd.A, pd.B[:, :1], pd.C, np.zeros((1, 1)), z)
    Cd = _frf(*comp, z)
    return float(-20 * np.log10(np.abs(1.0 / (1 - Pu * Cd)))[0])


def step_response(plant: PlantChannels, comp: tuple | None, ts: float, duration_s: float = 3.0,
                  input_channel: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Roll response to a unit step on the disturbance (channel 1) with/without control.

    Parameters
    ----------
    plant : PlantChannels
        Continuous plant, discretised at ``ts`` by :func:`input_response`, which this calls.
    comp : tuple or None
        (Ac, Bc, Cc, Dc) closing the loop as the compensator runs it; None: the open-loop step.
    ts : float
        Tick [s]: spacing of the returned samples and the discretisation period.
    duration_s : float
        Length of the response [s], rounded to a whole number of ticks.
    input_channel : int
        Open loop only: the step is on the command (0) or the disturbance (1); ignored with ``comp``.

    Returns
    -------
    t : np.ndarray
        Times [s], round(duration_s / ts) samples from 0.
    y : np.ndarray
        Roll per tick, model output units (mrad for research units).
    """
    n_steps = int(round(duration_s / ts))
    return np.arange(n_steps) * ts, input_response(plant, comp, ts, np.ones(n_steps), input_channel)


def input_response(plant: PlantChannels, comp: tuple | None, ts: float, u: np.ndarray,
                   input_channel: int = 1) -> np.ndarray:
    """Roll response to an input sequence (one value per tick, held; model units) from rest.

    ``input_channel`` 1 = the disturbance (with ``comp`` the loop is closed exactly as the
    compensator runs it, :func:`closed_loop_matrices`); y[k] is the output before input k acts.

    Parameters
    ----------
    plant : PlantChannels
        Continuous plant with command and disturbance inputs.
    comp : tuple or None
        (Ac, Bc, Cc, Dc) of the discrete compensator; None: open loop.
    ts : float
        Sample time [s].
    u : np.ndarray
        Input value per tick, model units (command units or kN·m for research units).
    input_channel : int
        Open loop: 0 the command, 1 the disturbance; with ``comp`` the input is the disturbance.

    Returns
    -------
    np.ndarray
        Roll per tick, model output units (mrad for research units), from rest.
    """
    pd = plant.discrete(ts)
    if comp is None:
        A, B, C = pd.A, pd.B[:, input_channel:input_channel + 1], pd.C
    else:
        A, B, C = closed_loop_matrices(pd, comp)
    b, c = B[:, 0], C[0]
    x = np.zeros(A.shape[0])
    u = np.asarray(u, dtype=float)
    y = np.empty(u.size)
    for k in range(u.size):
        y[k] = c @ x
        x = A @ x + b * u[k]
    return y
