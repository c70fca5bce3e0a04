"""Active-HIS state-space model (RIG.md §3–5, eqs 4.1–4.45) for the chapter-4 design.

Stand-in until the plant engineer's ``ahis_plant_sim.core`` physical model lands
(the preset then takes it from there, see presets.physical_actuator_to_roll).
State (x, ẋ), input u = (w1, w2, f_r, Δx_a), output (Δx1, Δx2, x_s, φ_s); SI.
"""
from __future__ import annotations

import numpy as np

P = dict(m_s=475.0, I_s=120.0, m_u=35.0, k_s=20e3, k_t=172e3, c_s=240.0, c_t=1000.0, b=0.7,
         P0=250e3, P=14e5, V0=0.32e-3, gamma=1.4, a1=5.1e-4, a2=4.1e-4, a3=1.2e-3,
         r1=1.0e7, r2=1.0e7, r3=1.0e7, i_h=1.0e4)
"""RIG.md §2 parameters."""


def active_his_state_space(p: dict | None = None):
    """(A, B, C, D) of the active-HIS half car, R1 = R2 = 0 (RIG.md §5 state-space model)."""
    p = {**P, **(p or {})}
    b = p["b"]
    m_p = (p["m_s"] + p["I_s"] / b**2) / 4            # eq 4.6
    m_n = (p["m_s"] - p["I_s"] / b**2) / 4
    mu = p["m_u"]
    M = np.array([[mu, 0, 0, 0], [0, mu, 0, 0], [0, 0, m_p, m_n], [0, 0, m_n, m_p]])

    def pattern(s, t):
        return np.array([[s + t, 0, -s, 0], [0, s + t, 0, -s], [-s, 0, s, 0], [0, -s, 0, s]])

    K = pattern(p["k_s"], p["k_t"])
    G = np.array([[-1, 0, 0], [0, -1, 0], [1, 0, -1], [0, 1, 1]], dtype=float)
    G1, G2 = G[:, :2], G[:, 2:]
    H = np.array([[p["k_t"], 0], [0, p["k_t"]], [0, 0], [0, 0]])
    a1, a2, a3 = p["a1"], p["a2"], p["a3"]
    r1, r2, r3 = p["r1"], p["r2"], p["r3"]
    V = p["V0"] * p["P0"] / p["P"]
    c_h = V / (p["gamma"] * p["P"])                      # eq 4.21
    S_h = (1 / c_h) * np.array([[a1, -a2, a3], [-a2, a1, -a3], [-a2, a1, -a3], [a1, -a2, a3]])  # eq 4.27
    R_h = np.array([[a1 * (r1 + r2), -a2 * r2, a3 * r2],
                    [-a2 * r2, a1 * (r1 + r2), -a3 * r2],
                    [-a2 * (r1 + r2 + r3), a1 * r2, -a3 * (r2 + r3)],
                    [a1 * r2, -a2 * (r1 + r2 + r3), a3 * (r2 + r3)]])
    I_h = p["i_h"] * np.array([[0, 0, 0], [0, 0, 0], [-a2, 0, -a3], [0, -a2, a3]])
    A_h = np.array([[-a1, 0, a2, 0], [0, -a1, 0, a2]])
    C_mech = pattern(p["c_s"], p["c_t"])
    M_h1 = G1 @ A_h @ I_h[:, :2] @ G1.T                  # eqs 4.32–4.40
    C_h1 = G1 @ A_h @ R_h[:, :2] @ G1.T
    K_h1 = G1 @ A_h @ S_h[:, :2] @ G1.T
    K_h2 = G1 @ A_h @ S_h[:, 2:]
    Mi = np.linalg.inv(M - M_h1)
    Z, I4 = np.zeros((4, 4)), np.eye(4)
    A = np.block([[Z, I4], [-Mi @ (K - K_h1), -Mi @ (C_mech - C_h1)]])
    B = np.vstack([np.zeros((4, 4)), Mi @ np.hstack([H, G2, K_h2])])
    Cy = np.array([[-1, 0, 1, 0], [0, -1, 0, 1], [0, 0, 0.5, 0.5], [0, 0, -1 / (2 * b), 1 / (2 * b)]])
    C = np.hstack([Cy, Z])
    return A, B, C, np.zeros((4, 4))
