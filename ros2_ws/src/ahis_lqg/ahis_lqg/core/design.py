"""LQG design: realisations, LQR, discrete Kalman filter, reduction, pole placement.

Models are python-control ``StateSpace`` objects (``ahis_plant_sim.core.lti.StateSpace``) in the model's own
units (research units for the identified models, ahis_common.model_units); the designs work on
their A, B, C, D arrays. python-control and slycot give balanced truncation and Gramians,
scipy the Riccati solutions; the discrete Kalman filter is assembled here because
python-control's ``dlqe`` returns only the predictor gain and has no noise
cross term for the form that runs on the rig.

Estimator form that runs (RIG.md §7: "each tick, read the roll measurement,
update the state estimate, command u = −G·x̂"): the **current-estimate** form.
At tick k the measurement y_k is used for u_k, so there is no extra sample of
delay in the loop; at 1 kHz the update is a few dozen flops, well inside the
tick, so nothing is gained by the delayed (predictor) form.

    x̂[k|k]   = x̂[k|k−1] + M (y_k − C x̂[k|k−1])             (measurement update)
    u_k      = −K x̂[k|k]                                     (control law)
    x̂[k+1|k] = Ad x̂[k|k] + Bd u_k + Gd Nn S⁻¹ e_k           (time update)

with S = C P Cᵀ + Rn, M = P Cᵀ S⁻¹ and P the a-priori covariance from the DARE
P = Ad P Adᵀ − (Ad P Cᵀ + Gd Nn) S⁻¹ (·)ᵀ + Gd Qn Gdᵀ. The predictor gain is
L = (Ad P Cᵀ + Gd Nn) S⁻¹ = Ad M + Gd Nn S⁻¹ (what ``dlqe`` / MATLAB ``kalman`` call L).
"""
from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np
import scipy.linalg as sla
import scipy.signal as sig

from ahis_plant_sim.core import lti
from ahis_plant_sim.core.lti import StateSpace


class DesignError(ValueError):
    """A design cannot be carried out (bad shapes, non-stabilisable model, ...)."""


def siso_tf(model: StateSpace) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator (highest power first) of a SISO model.

    Parameters
    ----------
    model : StateSpace
        SISO model (n states, one input, one output), in its own units.

    Returns
    -------
    num : np.ndarray
        Numerator coefficients, n + 1 of them (leading zeros kept, scipy ``ss2tf``).
    den : np.ndarray
        Denominator coefficients (characteristic polynomial of A), n + 1 of them.
    """
    num, den = sig.ss2tf(model.A, model.B, model.C, model.D)
    return np.asarray(num[0]), np.asarray(den)


def as_state_space(A, B, C, D=None, dt: float = 0.0) -> StateSpace:
    """The python-control model of this realisation **as given** (no state is removed); DesignError
    for a bad shape or a non-finite entry.

    Parameters
    ----------
    A : array_like
        State matrix, n x n.
    B : array_like
        Input matrix, n x m (a 1-D array is taken as one column, m = 1).
    C : array_like
        Output matrix, p x n.
    D : array_like, optional
        Feedthrough, p x m; None: zeros.
    dt : float
        Sample time [s]; 0 (default): continuous.

    Returns
    -------
    StateSpace
        The model (A, B, C, D) with sample time ``dt``.

    Raises
    ------
    DesignError
        For inconsistent shapes or a non-finite entry.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float)
    B = B.reshape(-1, 1) if B.ndim == 1 else np.atleast_2d(B)
    C = np.atleast_2d(np.asarray(C, dtype=float))
    n = A.shape[0]
    D = np.zeros((C.shape[0], B.shape[1])) if D is None else np.atleast_2d(np.asarray(D, dtype=float))
    if A.shape != (n, n):
        raise DesignError(f"A must be square, got shape {A.shape}")
    if B.shape[0] != n:
        raise DesignError(f"B must have {n} rows (like A), got shape {B.shape}")
    if C.shape[1] != n:
        raise DesignError(f"C must have {n} columns (like A), got shape {C.shape}")
    if D.shape != (C.shape[0], B.shape[1]):
        raise DesignError(f"D must have shape {(C.shape[0], B.shape[1])}, got {D.shape}")
    for name, m in (("A", A), ("B", B), ("C", C), ("D", D)):
        if not np.all(np.isfinite(m)):
            raise DesignError(f"{name} contains non-finite values")
    return lti.linear_model(A, B, C, D, dt=float(dt))


def from_tf(num, den) -> StateSpace:
    """Controllable canonical realisation of a SISO transfer function (num/den, highest power first).

    Parameters
    ----------
    num : array_like
        Numerator coefficients, highest power first.
    den : array_like
        Denominator coefficients, highest power first.

    Returns
    -------
    StateSpace
        Continuous (dt = 0) SISO realisation.

    Raises
    ------
    DesignError
        When the transfer function is rejected (``lti.tf_model`` ValueError) or the realisation is invalid.
    """
    try:
        realised = lti.tf_model(num, den)
    except ValueError as exc:
        raise DesignError(str(exc)) from None
    return as_state_space(realised.A, realised.B, realised.C, realised.D)


def canonical(model: StateSpace) -> StateSpace:
    """Controllable canonical realisation (scipy's tf2ss form) of a SISO model.

    Parameters
    ----------
    model : StateSpace
        SISO model.

    Returns
    -------
    StateSpace
        Controllable canonical realisation of its transfer function; continuous (dt = 0), since it goes
        through :func:`from_tf`.
    """
    num, den = siso_tf(model)
    return from_tf(np.trim_zeros(num, "f") if np.any(num) else [0.0], den)


def balanced(model: StateSpace) -> tuple[StateSpace, np.ndarray]:
    """Balanced realisation of a stable model and its Hankel singular values.

    The Hankel singular values σ_i = sqrt(λ_i(Wc Wo)) (Gramians Wc, Wo) show how
    many states matter (RIG.md §5: two dominant states in the actuator → roll channel).

    Parameters
    ----------
    model : StateSpace
        Stable continuous model (all poles with negative real part), n states.

    Returns
    -------
    balanced : StateSpace
        Balanced realisation with all n states.
    hsv : np.ndarray
        The n Hankel singular values (real part).

    Raises
    ------
    DesignError
        When a pole has a real part ≥ 0.
    """
    if np.max(np.real(np.linalg.eigvals(model.A))) >= 0:
        raise DesignError("balanced realisation needs a stable model (all poles in the left half plane)")
    return lti.balanced_truncation(model, model.nstates), np.real(lti.hankel_singular_values(model))


def balanced_truncation(model: StateSpace, order: int) -> tuple[StateSpace, np.ndarray]:
    """Reduce a stable model to ``order`` states by balanced truncation (RIG.md §5, §7).

    Parameters
    ----------
    model : StateSpace
        Stable continuous model (all poles with negative real part), n states.
    order : int
        Number of states kept, 1..n.

    Returns
    -------
    reduced : StateSpace
        The ``order``-state balanced truncation.
    hsv : np.ndarray
        The n Hankel singular values of the full model (real part).

    Raises
    ------
    DesignError
        When ``order`` is outside 1..n or the model is not stable.
    """
    if not 0 < order <= model.nstates:
        raise DesignError(f"order must be in 1..{model.nstates}, got {order}")
    if np.max(np.real(np.linalg.eigvals(model.A))) >= 0:
        raise DesignError("balanced truncation needs a stable model")
    return lti.balanced_truncation(model, order), np.real(lti.hankel_singular_values(model))


def c2d_zoh(model: StateSpace, ts: float) -> StateSpace:
    """Zero-order-hold discretisation at ``ts`` (exact for piecewise-constant input; the plant's
    own, ``ahis_plant_sim.core.lti.discretise``); DesignError for ts ≤ 0.

    Parameters
    ----------
    model : StateSpace
        Continuous model.
    ts : float
        Sample time [s], > 0.

    Returns
    -------
    StateSpace
        Discrete model (Ad, Bd, C, D) with sample time ``ts``.
    """
    if not ts > 0:
        raise DesignError(f"sample time must be > 0, got {ts}")
    return lti.discretise(model, float(ts))


# --------------------------------------------------------------------- LQR

@dataclass(frozen=True)
class LqrResult:
    K: np.ndarray           # gain, u = −K x
    S: np.ndarray           # Riccati solution
    poles: np.ndarray       # eigenvalues of A − B K
    residual: float         # ‖Riccati residual‖ / ‖terms‖ (relative)


def _weights(Q, R, N, n: int, m: int):
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    R = np.atleast_2d(np.asarray(R, dtype=float))
    N = np.zeros((n, m)) if N is None else np.asarray(N, dtype=float).reshape(n, m)
    if Q.shape != (n, n):
        raise DesignError(f"Q must be {n}x{n} (one weight per state), got {Q.shape}")
    if R.shape != (m, m):
        raise DesignError(f"R must be {m}x{m}, got {R.shape}")
    if not np.all(np.isfinite(Q)) or not np.all(np.isfinite(R)) or not np.all(np.isfinite(N)):
        raise DesignError("weights must be finite")
    if np.min(np.linalg.eigvalsh((Q + Q.T) / 2)) < -1e-12 * max(1.0, np.abs(Q).max()):
        raise DesignError("Q must be positive semi-definite")
    if np.min(np.linalg.eigvalsh((R + R.T) / 2)) <= 0:
        raise DesignError("R must be positive definite")
    return Q, R, N


def lqr(model: StateSpace, Q, R, N=None) -> LqrResult:
    """Continuous LQR: minimise J = ∫ (xᵀQx + uᵀRu + 2xᵀNu) dt (RIG.md §7).

    Solves AᵀS + SA − (SB + N) R⁻¹ (BᵀS + Nᵀ) + Q = 0, K = R⁻¹(BᵀS + Nᵀ) (python-control's
    ``lqr``). Raises DesignError for bad weights or when no stabilising solution exists.

    Parameters
    ----------
    model : StateSpace
        Continuous model: A (n x n), B (n x m).
    Q : array_like
        State weight, n x n, positive semi-definite (symmetrised before use).
    R : array_like
        Input weight, m x m, positive definite (symmetrised before use).
    N : array_like, optional
        Cross weight, n x m; None: zero.

    Returns
    -------
    LqrResult
        Gain K (m x n, u = −K x), Riccati solution S (n x n), poles eig(A − B K) (s-plane) and the
        relative Riccati residual.
    """
    return _lqr(model, Q, R, N, discrete=False)


def dlqr(model: StateSpace, Q, R, N=None) -> LqrResult:
    """Discrete LQR: minimise Σ xᵀQx + uᵀRu + 2xᵀNu on x_{k+1} = Ad x + Bd u.

    S = AᵀSA − (AᵀSB + N)(R + BᵀSB)⁻¹(BᵀSA + Nᵀ) + Q, K = (R + BᵀSB)⁻¹(BᵀSA + Nᵀ)
    (python-control's ``dlqr``). Raises DesignError like :func:`lqr`.

    Parameters
    ----------
    model : StateSpace
        Discrete model: Ad (n x n), Bd (n x m); its sample period is not read, the gain is per step.
    Q, R, N : array_like
        Shapes and checks as in :func:`lqr` (N optional, None: zero), but they weight one term of
        the sum, i.e. one sample, not a cost per second as in the continuous integral.

    Returns
    -------
    LqrResult
        As :func:`lqr`'s, but from the discrete Riccati equation above: its S and residual, and
        poles eig(Ad − Bd K) in the z-plane (stable inside the unit circle).
    """
    return _lqr(model, Q, R, N, discrete=True)


def _lqr(model: StateSpace, Q, R, N, *, discrete: bool) -> LqrResult:
    A, B = model.A, model.B
    Q, R, N = _weights(Q, R, N, *B.shape)
    solve = control.dlqr if discrete else control.lqr
    try:
        # scipy's Riccati solvers (not slycot's): the gains the presets were checked against
        K, S, _ = solve(A, B, (Q + Q.T) / 2, (R + R.T) / 2, N, method="scipy")
    except (np.linalg.LinAlgError, ValueError, control.ControlArgument) as exc:
        raise DesignError(f"{'discrete' if discrete else 'continuous'} Riccati equation has no "
                          f"stabilising solution: {exc}") from None
    K, S = np.asarray(K), np.asarray(S)
    # the relative residual of the equation each docstring states, as an independent check
    if discrete:
        res = A.T @ S @ A - (A.T @ S @ B + N) @ K + Q - S
        scale = max(np.linalg.norm(A.T @ S @ A), np.linalg.norm(Q), np.linalg.norm(S), 1e-300)
    else:
        res = A.T @ S + S @ A - (S @ B + N) @ K + Q
        scale = max(np.linalg.norm(A.T @ S) * 2, np.linalg.norm(Q), np.linalg.norm((S @ B + N) @ K), 1e-300)
    return LqrResult(K, S, np.linalg.eigvals(A - B @ K), float(np.linalg.norm(res) / scale))


# ----------------------------------------------------------------- Kalman

@dataclass(frozen=True)
class KalmanResult:
    M: np.ndarray           # current-estimate (measurement-update) gain, n x p
    L: np.ndarray           # predictor gain (= Ad M + Gd Nn S⁻¹), n x p
    P: np.ndarray           # a-priori error covariance (DARE solution)
    Z: np.ndarray           # a-posteriori covariance (I − M C) P
    residual: float         # relative DARE residual
    estimator_poles: np.ndarray   # eig(Ad − L C)


def dkalman(dmodel: StateSpace, Qn, Rn, Nn=None, G=None) -> KalmanResult:
    """Discrete Kalman filter for x_{k+1} = Ad x + Bd u + G w, y = C x + v.

    E[w wᵀ] = Qn, E[v vᵀ] = Rn, E[w vᵀ] = Nn. G defaults to Bd (process noise
    enters like the input, RIG.md §7 "G = B"). Returns both gains; see the
    module docstring for the form that runs.

    Parameters
    ----------
    dmodel : StateSpace
        Discrete model: Ad (n x n), Bd, C (p x n).
    Qn : array_like
        Process-noise covariance E[w wᵀ], q x q (q columns of G), positive semi-definite.
    Rn : array_like
        Measurement-noise covariance E[v vᵀ], p x p [output unit²], positive definite.
    Nn : array_like, optional
        Cross covariance E[w vᵀ], q x p; None: zero.
    G : array_like, optional
        Process-noise input matrix, n x q; None: Bd.

    Returns
    -------
    KalmanResult
        Current-estimate gain M and predictor gain L (n x p), a-priori covariance P and a-posteriori
        covariance Z (n x n), the relative DARE residual and the estimator poles eig(Ad − L C) (z-plane).

    Raises
    ------
    DesignError
        For bad noise shapes, Rn not positive definite, Qn not positive semi-definite, or no
        stabilising DARE solution.
    """
    A, C = dmodel.A, dmodel.C
    n, p = A.shape[0], C.shape[0]
    G = dmodel.B if G is None else np.asarray(G, dtype=float).reshape(n, -1)
    q = G.shape[1]
    Qn = np.atleast_2d(np.asarray(Qn, dtype=float))
    Rn = np.atleast_2d(np.asarray(Rn, dtype=float))
    Nn = np.zeros((q, p)) if Nn is None else np.asarray(Nn, dtype=float).reshape(q, p)
    if Qn.shape != (q, q) or Rn.shape != (p, p):
        raise DesignError(f"Qn must be {q}x{q} and Rn {p}x{p}, got {Qn.shape} and {Rn.shape}")
    if np.min(np.linalg.eigvalsh(Rn)) <= 0:
        raise DesignError("Rn (measurement noise intensity) must be positive definite")
    if np.min(np.linalg.eigvalsh(Qn)) < 0:
        raise DesignError("Qn (process noise intensity) must be positive semi-definite")
    GQG = G @ Qn @ G.T
    GN = G @ Nn
    try:
        # dual of the control DARE: (Aᵀ, Cᵀ, G Qn Gᵀ, Rn, G Nn)
        P = sla.solve_discrete_are(A.T, C.T, GQG, Rn, s=GN)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(f"Kalman Riccati equation has no stabilising solution: {exc}") from None
    P = (P + P.T) / 2
    S = C @ P @ C.T + Rn
    M = np.linalg.solve(S.T, (P @ C.T).T).T
    L = np.linalg.solve(S.T, (A @ P @ C.T + GN).T).T
    res = A @ P @ A.T - (A @ P @ C.T + GN) @ L.T + GQG - P
    scale = max(np.linalg.norm(A @ P @ A.T), np.linalg.norm(GQG), np.linalg.norm(P), 1e-300)
    Z = (np.eye(n) - M @ C) @ P
    return KalmanResult(M, L, P, Z, float(np.linalg.norm(res) / scale), np.linalg.eigvals(A - L @ C))


# ------------------------------------------------------------ pole placement

def acker(A, B, poles) -> np.ndarray:
    """SISO pole placement by Ackermann's formula: K = e_nᵀ 𝒞⁻¹ φ(A), eig(A − B K) = poles.

    Parameters
    ----------
    A : array_like
        State matrix, n x n.
    B : array_like
        Input matrix with one column (reshaped to n x 1).
    poles : array_like
        The n desired eigenvalues of A − B K (complex ones in conjugate pairs; the real part of the
        characteristic polynomial is used).

    Returns
    -------
    np.ndarray
        Gain K, 1 x n.

    Raises
    ------
    DesignError
        For more than one input, a pole count other than n, or an uncontrollable (A, B).
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    if B.shape[1] != 1:
        raise DesignError("Ackermann's formula is single-input; use place() for MIMO")
    n = A.shape[0]
    poles = np.atleast_1d(np.asarray(poles))
    if poles.size != n:
        raise DesignError(f"need {n} poles, got {poles.size}")
    ctrb = np.hstack([np.linalg.matrix_power(A, i) @ B for i in range(n)])
    if np.linalg.matrix_rank(ctrb) < n:
        raise DesignError("model is not controllable; poles cannot be placed")
    coeffs = np.real(np.poly(poles))
    phi = sum(c * np.linalg.matrix_power(A, n - i) for i, c in enumerate(coeffs))
    en = np.zeros((1, n))
    en[0, -1] = 1.0
    return en @ np.linalg.solve(ctrb, phi)


def place(A, B, poles) -> np.ndarray:
    """Pole placement K with eig(A − B K) = poles: Ackermann for SISO, scipy place_poles for MIMO.

    Parameters
    ----------
    A, B : array_like
        State matrix (n x n) and input matrix (n x m, reshaped to n rows); for m = 1 both go to
        :func:`acker`, otherwise to scipy's ``place_poles``.
    poles : array_like
        The n desired eigenvalues of A − B K (for m > 1 none repeated more than rank(B) times).

    Returns
    -------
    np.ndarray
        Gain K, m x n (``place_poles``' ``gain_matrix`` when m > 1).

    Raises
    ------
    DesignError
        From :func:`acker` in the single-input case.
    """
    B = np.asarray(B, dtype=float).reshape(np.shape(A)[0], -1)
    if B.shape[1] == 1:
        return acker(A, B, poles)
    return sig.place_poles(np.asarray(A, float), B, np.asarray(poles)).gain_matrix


def luenberger(model: StateSpace, poles) -> np.ndarray:
    """Observer gain L with eig(A − L C) = poles, by placement on (Aᵀ, Cᵀ) (RIG.md §7).

    Parameters
    ----------
    model : StateSpace
        Model with A (n x n) and C (p x n).
    poles : array_like
        The n desired eigenvalues of A − L C.

    Returns
    -------
    np.ndarray
        Observer gain L, n x p.
    """
    return place(model.A.T, model.C.T, poles).T
