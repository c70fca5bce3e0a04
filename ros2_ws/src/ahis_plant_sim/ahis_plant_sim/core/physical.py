"""First-principles models of the rig (RIG.md §3–5): the conventional half-car, the
passive HIS and the active HIS, in state-space (eqs 4.42–4.45) and transfer-function
(eq 4.41, with the fluid-inertia terms) form.

Mechanical coordinates x = (x1, x2, x3, x4): left wheel, right wheel, body left,
body right [m]. The roll moment M [N·m] enters as the equivalent roll force
f_r = M/(2b) (virtual work of (−f_r, +f_r) at x3, x4 is f_r·2b·δφ_s), so a
positive moment rolls the body to the right (φ_s > 0).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ahis_plant_sim.core.lti import StateSpace, linear_model
from ahis_plant_sim.core.parameters import RigParameters

MECH_STATES = ("x1", "x2", "x3", "x4", "x1_dot", "x2_dot", "x3_dot", "x4_dot")


@dataclass(frozen=True)
class HalfCarMatrices:
    """M ẍ + C ẋ + K x = G f + H w + J ẇ (eq 4.7), with M from eq 4.6."""

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    G: np.ndarray
    H: np.ndarray
    J: np.ndarray

    @property
    def G1(self) -> np.ndarray:
        return self.G[:, :2]

    @property
    def G2(self) -> np.ndarray:
        return self.G[:, 2:]


def half_car_matrices(p: RigParameters) -> HalfCarMatrices:
    """Matrices of the augmented half-car (eqs 4.1–4.14).

    Parameters
    ----------
    p : RigParameters
        Source of the masses (m_s, I_s, m_u), the suspension and tyre springs and dampers
        (k_s, c_s, k_t, c_t) and the half track b [m] that sets the body's mass split.

    Returns
    -------
    HalfCarMatrices
        M, C, K (4×4, on x = (x1, x2, x3, x4) [m]), G (4×3), H and J (4×2).
    """
    m_p = (p.m_s + p.I_s / p.b**2) / 4.0      # eq 4.6
    m_n = (p.m_s - p.I_s / p.b**2) / 4.0
    M = np.array([[p.m_u, 0, 0, 0], [0, p.m_u, 0, 0], [0, 0, m_p, m_n], [0, 0, m_n, m_p]], dtype=float)

    def pattern(s: float, t: float) -> np.ndarray:
        return np.array([[s + t, 0, -s, 0], [0, s + t, 0, -s], [-s, 0, s, 0], [0, -s, 0, s]], dtype=float)

    G = np.array([[-1, 0, 0], [0, -1, 0], [1, 0, -1], [0, 1, 1]], dtype=float)
    H = np.array([[p.k_t, 0], [0, p.k_t], [0, 0], [0, 0]], dtype=float)
    J = np.array([[p.c_t, 0], [0, p.c_t], [0, 0], [0, 0]], dtype=float)
    return HalfCarMatrices(M, pattern(p.c_s, p.c_t), pattern(p.k_s, p.k_t), G, H, J)


@dataclass(frozen=True)
class HydraulicMatrices:
    """p = S_h Δx + R_h Δẋ + I_h Δẍ (eq 4.27), Δx = (Δx1, Δx2, Δx_a), p = (p1..p4) [Pa]."""

    S_h: np.ndarray
    R_h: np.ndarray
    I_h: np.ndarray


def hydraulic_matrices(p: RigParameters) -> HydraulicMatrices:
    """The active-HIS hydraulic model (eqs 4.20–4.31 solved for p, eq 4.27).

    Parameters
    ----------
    p : RigParameters
        Source of the cylinder areas a1..a3 [m²], loss coefficients r1..r3, inertance i_h and
        the accumulator capacitance c_h (from P0, P, V0, gamma).

    Returns
    -------
    HydraulicMatrices
        S_h, R_h and I_h, each 4×3, mapping (Δx1, Δx2, Δx_a) [m] and its derivatives
        to the pressures (p1..p4) [Pa].
    """
    a1, a2, a3, r1, r2, r3 = p.a1, p.a2, p.a3, p.r1, p.r2, p.r3
    S_h = np.array([[a1, -a2, a3], [-a2, a1, -a3], [-a2, a1, -a3], [a1, -a2, a3]]) / p.c_h
    R_h = np.array([
        [a1 * (r1 + r2), -a2 * r2, a3 * r2],
        [-a2 * r2, a1 * (r1 + r2), -a3 * r2],
        [-a2 * (r1 + r2 + r3), a1 * r2, -a3 * (r2 + r3)],
        [a1 * r2, -a2 * (r1 + r2 + r3), a3 * (r2 + r3)],
    ])
    I_h = p.i_h * np.array([[0, 0, 0], [0, 0, 0], [-a2, 0, -a3], [0, -a2, a3]], dtype=float)
    return HydraulicMatrices(S_h, R_h, I_h)


@dataclass(frozen=True)
class CouplingMatrices:
    """Mechanical–hydraulic coupling (eqs 4.32–4.40): f = A_h p, Δx(mech) = G1ᵀ x."""

    A_h: np.ndarray
    M_h1: np.ndarray
    C_h1: np.ndarray
    K_h1: np.ndarray
    M_h2: np.ndarray
    C_h2: np.ndarray
    K_h2: np.ndarray


def coupling_matrices(p: RigParameters) -> CouplingMatrices:
    """The matrices that couple the half car and the hydraulic circuit (eqs 4.32–4.40).

    Parameters
    ----------
    p : RigParameters
        The areas a1, a2 build ``A_h``; with the circuit's fields (via :func:`hydraulic_matrices`)
        they give the M_h, C_h, K_h terms. The mechanical fields are not read (G1 is fixed).

    Returns
    -------
    CouplingMatrices
        The cylinder area map ``A_h`` (cylinder forces f = A_h p) and the mass, damping and
        stiffness terms the circuit adds to the body's equations: ``M_h1, C_h1, K_h1`` from the
        suspension strokes, ``M_h2, C_h2, K_h2`` from the actuator's.
    """
    hc, hy = half_car_matrices(p), hydraulic_matrices(p)
    A_h = np.array([[-p.a1, 0, p.a2, 0], [0, -p.a1, 0, p.a2]], dtype=float)
    G1 = hc.G1
    return CouplingMatrices(
        A_h,
        G1 @ A_h @ hy.I_h[:, :2] @ G1.T, G1 @ A_h @ hy.R_h[:, :2] @ G1.T, G1 @ A_h @ hy.S_h[:, :2] @ G1.T,
        G1 @ A_h @ hy.I_h[:, 2:], G1 @ A_h @ hy.R_h[:, 2:], G1 @ A_h @ hy.S_h[:, 2:],
    )


def output_matrix_his(p: RigParameters) -> np.ndarray:
    """Outputs (Δx1, Δx2, x_s, φ_s) from x (eq 4.45, mechanical half).

    Parameters
    ----------
    p : RigParameters
        Only the half track b [m] is read, for the roll angle φ_s = (x4 − x3)/(2b).

    Returns
    -------
    numpy.ndarray
        Output matrix, shape (4, 4), from x (x1..x4) [m] to (Δx1 [m], Δx2 [m], x_s [m], φ_s [rad]).
    """
    return np.array([[-1, 0, 1, 0], [0, -1, 0, 1], [0, 0, 0.5, 0.5],
                     [0, 0, -1 / (2 * p.b), 1 / (2 * p.b)]], dtype=float)


def conventional_half_car(p: RigParameters) -> StateSpace:
    """Conventional half-car (eqs 4.15–4.19, J taken as 0): state (x, ẋ),
    input (w1, w2, f_r), output (x1, x2, x_s, φ_s).

    Parameters
    ----------
    p : RigParameters
        Mechanical fields only (masses, springs, dampers, b); the hydraulic ones are not read.

    Returns
    -------
    StateSpace
        Continuous model, 8 states, inputs w1, w2 [m] and f_r [N], outputs x1, x2, x_s [m]
        and φ_s [rad].
    """
    hc = half_car_matrices(p)
    Minv = np.linalg.inv(hc.M)
    A = np.block([[np.zeros((4, 4)), np.eye(4)], [-Minv @ hc.K, -Minv @ hc.C]])
    B = np.vstack([np.zeros((4, 3)), Minv @ np.hstack([hc.H, hc.G2])])
    Cy = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 0.5, 0.5], [0, 0, -1 / (2 * p.b), 1 / (2 * p.b)]])
    return linear_model(A, B, np.hstack([Cy, np.zeros((4, 4))]), np.zeros((4, 3)),
                        ("w1", "w2", "f_r"), ("x1", "x2", "x_s", "phi_s"), MECH_STATES)


def his_state_space(p: RigParameters, active: bool = True) -> StateSpace:
    """Active (or passive) HIS half-car in state-space form (eqs 4.42–4.45, R1 = R2 = 0).

    A = [[0, I], [−(M−M_h1)⁻¹(K−K_h1), −(M−M_h1)⁻¹(C−C_h1)]],
    B = [[0], [(M−M_h1)⁻¹ [H G2 K_h2]]], C = eq 4.45 output matrix | 0, D = 0.
    Inputs (w1, w2, f_r, Δx_a); the passive HIS is the same model with Δx_a held at 0,
    i.e. without the last input column.

    Parameters
    ----------
    p : RigParameters
        The mechanics (masses, springs, dampers), the circuit (a1..a3, r1..r3, i_h, c_h) and b
        for the output φ_s; only h goes unused.
    active : bool
        True: inputs (w1, w2, f_r, dx_a); False (passive HIS): (w1, w2, f_r).

    Returns
    -------
    StateSpace
        Continuous model, 8 states, inputs w1, w2, dx_a [m] and f_r [N], outputs
        dx1, dx2, x_s [m] and phi_s [rad].
    """
    hc, cp = half_car_matrices(p), coupling_matrices(p)
    Me = hc.M - cp.M_h1
    Meinv = np.linalg.inv(Me)
    A = np.block([[np.zeros((4, 4)), np.eye(4)], [-Meinv @ (hc.K - cp.K_h1), -Meinv @ (hc.C - cp.C_h1)]])
    R0 = np.hstack([hc.H, hc.G2, cp.K_h2])
    B = np.vstack([np.zeros((4, 4)), Meinv @ R0])
    inputs = ("w1", "w2", "f_r", "dx_a")
    C = np.hstack([output_matrix_his(p), np.zeros((4, 4))])
    n_in = 4 if active else 3
    return linear_model(A, B[:, :n_in], C, np.zeros((4, n_in)), inputs[:n_in],
                        ("dx1", "dx2", "x_s", "phi_s"), MECH_STATES)


def his_transfer_function_response(p: RigParameters, s: np.ndarray | complex) -> np.ndarray:
    """Transfer-function form with the fluid-inertia terms (eq 4.41):

    ((M−M_h1) s² + (C−C_h1) s + (K−K_h1)) X(s) = (R0 + R1 s + R2 s²) U(s),
    R0 = [H G2 K_h2], R1 = [J 0 C_h2], R2 = [0₄ₓ₃ M_h2], u = (w1, w2, f_r, Δx_a);
    output (Δx1, Δx2, x_s, φ_s) = eq 4.45 output matrix · X. Shape (len(s), 4, 4).

    Parameters
    ----------
    p : RigParameters
        The fields :func:`his_state_space` reads; here they also give the input-rate terms
        R1 (c_t, C_h2) and R2 (M_h2).
    s : complex or numpy.ndarray
        Laplace variable(s) [rad/s], e.g. j·2π·f.

    Returns
    -------
    numpy.ndarray
        Complex response, shape (len(s), 4, 4): rows (Δx1, Δx2, x_s, φ_s), columns
        (w1, w2, f_r, Δx_a).
    """
    hc, cp = half_car_matrices(p), coupling_matrices(p)
    R0 = np.hstack([hc.H, hc.G2, cp.K_h2])
    R1 = np.hstack([hc.J, np.zeros((4, 1)), cp.C_h2])
    R2 = np.hstack([np.zeros((4, 3)), cp.M_h2])
    Cy = output_matrix_his(p)
    s_arr = np.atleast_1d(np.asarray(s, dtype=complex))
    out = np.empty((s_arr.size, 4, 4), dtype=complex)
    for k, sk in enumerate(s_arr):
        lhs = (hc.M - cp.M_h1) * sk**2 + (hc.C - cp.C_h1) * sk + (hc.K - cp.K_h1)
        out[k] = Cy @ np.linalg.solve(lhs, R0 + R1 * sk + R2 * sk**2)
    return out


def chamber_pressure_rows(p: RigParameters) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows giving (p1, p2) [Pa, about the working pressure] from the state (x, ẋ), Δx_a and Δẋ_a.

    From eq 4.27 with Δx = (G1ᵀ x, Δx_a); the rows of I_h for p1 and p2 are zero, so no
    acceleration is needed. Returns (rows_state (2×8), col_dx_a (2,), col_dx_a_dot (2,)).

    Parameters
    ----------
    p : RigParameters
        The circuit's areas, losses and capacitance (the S_h, R_h rows of p1, p2); the mechanical
        fields do not change the result.

    Returns
    -------
    rows_state : numpy.ndarray
        Shape (2, 8), (p1, p2) [Pa] per state (x [m], ẋ [m/s]).
    col_dx_a : numpy.ndarray
        Shape (2,), (p1, p2) [Pa] per Δx_a [m].
    col_dx_a_dot : numpy.ndarray
        Shape (2,), (p1, p2) [Pa] per Δẋ_a [m/s].
    """
    hc, hy = half_car_matrices(p), hydraulic_matrices(p)
    G1T = hc.G1.T
    rows_state = np.hstack([hy.S_h[:2, :2] @ G1T, hy.R_h[:2, :2] @ G1T])
    return rows_state, hy.S_h[:2, 2].copy(), hy.R_h[:2, 2].copy()
