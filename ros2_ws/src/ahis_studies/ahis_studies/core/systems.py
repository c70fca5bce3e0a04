"""The systems a study compares, assembled from the plant and LQG cores (no model of our own).

Every system is a continuous LTI model ż = F z + E d (d = disturbance inputs
w1, w2, f_r and, for a per-tick compensator, the motor-speed command) with
"signal rows": each signal the study records is a row vector r with
s = r_z·z + r_d·d, so it can be read off the simulated state without
differentiating numerically. One discretisation (exact ZOH,
ahis_plant_sim.core.lti.zoh_matrices) is used for every run.

Models come from ahis_plant_sim.core.physical (eqs 4.7–4.45) and
ahis_plant_sim.core.actuator (drive filter + ball screw); controllers from
ahis_lqg.core.presets. This module only couples them:

- ``conventional``: physical.conventional_half_car (no HIS).
- ``passive HIS``: physical.his_state_space(active=False) (Δx_a held at 0).
- ``active HIS (physical_lqr)``: the chapter-4 design (RIG.md §7) commands the
  actuator *displacement*; as in the source's chapter-5 simulations the actuator
  follows it ideally. Closed loop: plant ẋ = A x + B_d d + B_a Δx_a,
  observer ξ̇ = A''ξ + L φ_s, Δx_a = −K ξ (A'' = A_r − L C_r − B_r K).
- ``active HIS (<LQG preset or file>)``: the plant augmented with the actuator
  chain (state ω, Δx_a; input motor-speed command ω_cmd), driven each tick by
  the discrete compensator (see runner).

Pressures p1..p4 follow eq 4.27, p = S_h Δx + R_h Δẋ + I_h Δẍ with
Δx = (G1ᵀx, Δx_a) (the state-space model itself neglects R1, R2: RIG.md §5).
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from ahis_plant_sim.core import actuator as act
from ahis_plant_sim.core import physical
from ahis_plant_sim.core.parameters import RigParameters
from ahis_plant_sim.core.lti import channel

N_DISTURBANCES = 3  # w1, w2, f_r


@dataclass
class StudySystem:
    """ż = F z + E u (u = w1, w2, f_r [, ω_cmd]) with signal rows (name → (r_z, r_u))."""

    name: str
    F: np.ndarray
    E: np.ndarray
    signals: dict[str, tuple[np.ndarray, np.ndarray]]
    has_hydraulics: bool
    has_command_input: bool = False
    actuator_state_index: tuple[int, int] | None = None  # (ω, Δx_a) indices when the chain is modelled
    notes: list[str] = field(default_factory=list)

    def derivative(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Row of ṡ for signal s = r_z z (inputs held over the tick: their derivative is not included).

        Parameters
        ----------
        name : str
            Signal name (a key of ``signals``).

        Returns
        -------
        r_z, r_u : numpy.ndarray
            ``r_z F`` (shape (n_z,)) and ``r_z E`` (shape (n_u,)), so ṡ = (r_z F)·z + (r_z E)·u.
        """
        rz, _ru = self.signals[name]
        return rz @ self.F, rz @ self.E

    def poles(self) -> np.ndarray:
        """Eigenvalues of F.

        Returns
        -------
        numpy.ndarray
            The continuous-time poles [rad/s] (complex), shape (n_z,).
        """
        return np.linalg.eigvals(self.F)


def _rows(C: np.ndarray, n_in: int) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(C, float), np.zeros(n_in)


def _add_pressures(sysm: StudySystem, p: RigParameters, mech: slice, n_z: int) -> None:
    """p1..p4 rows from eq 4.27 (Δx mech = G1ᵀ x; Δx_a, Δẋ_a, Δẍ_a rows if present)."""
    hc, hy = physical.half_car_matrices(p), physical.hydraulic_matrices(p)
    n_u = sysm.E.shape[1]
    G1T = hc.G1.T                                   # (2, 4)
    sel_x = np.zeros((4, n_z)); sel_x[:, mech.start:mech.start + 4] = np.eye(4)
    sel_v = np.zeros((4, n_z)); sel_v[:, mech.start + 4:mech.start + 8] = np.eye(4)
    dx = G1T @ sel_x
    dv = G1T @ sel_v
    da_z, da_u = G1T @ (sel_v @ sysm.F), G1T @ (sel_v @ sysm.E)   # Δẍ from ẍ rows of F, E
    xa = sysm.signals.get("actuator_displacement", (np.zeros(n_z), np.zeros(n_u)))
    va = sysm.signals.get("actuator_speed", (np.zeros(n_z), np.zeros(n_u)))
    aa = sysm.signals.get("actuator_acceleration", (np.zeros(n_z), np.zeros(n_u)))
    for i in range(4):
        rz = (hy.S_h[i, :2] @ dx + hy.R_h[i, :2] @ dv + hy.I_h[i, :2] @ da_z
              + hy.S_h[i, 2] * xa[0] + hy.R_h[i, 2] * va[0] + hy.I_h[i, 2] * aa[0])
        ru = hy.I_h[i, :2] @ da_u + hy.S_h[i, 2] * xa[1] + hy.R_h[i, 2] * va[1] + hy.I_h[i, 2] * aa[1]
        sysm.signals[f"p{i + 1}"] = (rz, ru)


def _mech_signals(Cy: np.ndarray, n_z: int, n_u: int, phi_row: int, xs_row: int) -> dict:
    pad = np.zeros((Cy.shape[0], n_z)); pad[:, :Cy.shape[1]] = Cy
    return {"roll_angle": (pad[phi_row], np.zeros(n_u)), "bounce": (pad[xs_row], np.zeros(n_u))}


def conventional(p: RigParameters) -> StudySystem:
    """The half car with conventional (unconnected) suspension, for comparison (no hydraulics).

    Parameters
    ----------
    p : RigParameters
        Only its mechanical fields matter (masses, springs, dampers, half track b); no circuit.

    Returns
    -------
    StudySystem
        Roll angle and bounce rows; p1..p4 rows are zero.
    """
    m = physical.conventional_half_car(p)
    n_z, n_u = m.A.shape[0], m.B.shape[1]
    s = StudySystem("conventional", m.A, m.B, _mech_signals(m.C, n_z, n_u, 3, 2), has_hydraulics=False)
    z0 = (np.zeros(n_z), np.zeros(n_u))
    s.signals.update({f"p{i}": z0 for i in range(1, 5)})
    return s


def passive_his(p: RigParameters) -> StudySystem:
    """The half car with the passive interconnected circuit (actuator held), with its pressures.

    Parameters
    ----------
    p : RigParameters
        Gives the passive model and, through the hydraulic matrices, the pressure rows.

    Returns
    -------
    StudySystem
        Roll angle, bounce and p1..p4 (eq 4.27) rows.
    """
    m = physical.his_state_space(p, active=False)
    n_z, n_u = m.A.shape[0], m.B.shape[1]
    s = StudySystem("passive HIS", m.A, m.B, _mech_signals(m.C, n_z, n_u, 3, 2), has_hydraulics=True)
    _add_pressures(s, p, slice(0, 8), n_z)
    return s


@functools.lru_cache(maxsize=8)
def physical_lqr_for(p: RigParameters):
    """The chapter-4 physical_lqr design (ahis_lqg.core.presets) for the parameter set ``p``.

    ahis_lqg's ``physical_lqr_design()`` designs on the default RIG.md §2 parameters only;
    for another parameter file this adapter repeats its steps (same functions, same
    weights: balanced truncation to order 2, Q = diag(1, 10), R = 0.01, observer −200, −201)
    on that file's model, so the controller is designed for the plant it runs on.

    Parameters
    ----------
    p : RigParameters
        The rig's parameters (hashable: results are cached for up to 8 parameter sets).

    Returns
    -------
    ahis_lqg.core.presets.ObserverDesign
        Reduced model, Hankel singular values, LQR gain K, observer gain L and their poles.
    """
    from ahis_lqg.core import design as dz
    from ahis_lqg.core import presets
    from ahis_plant_sim.core.parameters import default_rig_parameters
    if p == default_rig_parameters():
        return presets.physical_lqr_design()
    m = physical.his_state_space(p, active=True)
    full = dz.as_state_space(m.A, m.B[:, 3:4], m.C[3:4, :], m.D[3:4, 3:4])
    red, hsv = dz.balanced_truncation(full, 2)
    res = dz.lqr(red, np.diag([1.0, 10.0]), [[0.01]])
    L = dz.luenberger(red, (-200.0, -201.0))
    return presets.ObserverDesign(red, hsv, res.K, L, res.residual, res.poles, np.linalg.eigvals(red.A - L @ red.C))


def active_his_physical_lqr(p: RigParameters, design=None) -> StudySystem:
    """Closed loop of the active HIS with the chapter-4 observer-based LQR (ideal displacement actuator).

    Parameters
    ----------
    p : RigParameters
        The plant closed by the loop, and the parameter set the default ``design`` is made for.
    design : ahis_lqg.core.presets.ObserverDesign, optional
        The controller; None = :func:`physical_lqr_for` ``(p)``.

    Returns
    -------
    StudySystem
        Plant and observer states; inputs (w1, w2, f_r); rows for roll angle, bounce, Δx_a = −K ξ and
        its first two derivatives, and p1..p4.
    """
    if design is None:
        design = physical_lqr_for(p)
    m = physical.his_state_space(p, active=True)
    A, Bd, Ba = m.A, m.B[:, :N_DISTURBANCES], m.B[:, [3]]
    c_phi = m.C[[3], :]
    Ao, Lo, _ = design.observer_system()
    K = np.atleast_2d(design.K)
    n_p, n_o = A.shape[0], Ao.shape[0]
    F = np.block([[A, -Ba @ K], [Lo @ c_phi, Ao]])
    E = np.vstack([Bd, np.zeros((n_o, N_DISTURBANCES))])
    n_z = n_p + n_o
    s = StudySystem("active HIS (physical_lqr)", F, E, _mech_signals(m.C, n_z, N_DISTURBANCES, 3, 2),
                    has_hydraulics=True)
    xa = np.concatenate([np.zeros(n_p), -K.ravel()])
    s.signals["actuator_displacement"] = (xa, np.zeros(N_DISTURBANCES))
    s.signals["actuator_speed"] = s.derivative("actuator_displacement")
    s.signals["actuator_acceleration"] = s.derivative("actuator_speed")
    s.notes.append("physical_lqr commands the actuator displacement; the actuator follows it ideally "
                   "(source's chapter-5 simulation), so motor speed = Δẋ_a/lead of the commanded path")
    _add_pressures(s, p, slice(0, 8), n_z)
    return s


def active_his_with_actuator_chain(p: RigParameters, name: str) -> StudySystem:
    """Active HIS plant + drive filter + ball screw; input u = (w1, w2, f_r, ω_cmd).

    Parameters
    ----------
    p : RigParameters
        The active HIS plant and its pressure rows; the actuator chain does not depend on it.
    name : str
        Label for results and plots; the study passes ``"active HIS (<preset or file name>)"``.

    Returns
    -------
    StudySystem
        Plant states then the actuator chain (ω, Δx_a); rows for roll angle, bounce, Δx_a, its first
        two derivatives and p1..p4.
    """
    m = physical.his_state_space(p, active=True)
    Aa, Ba = act.actuator_chain_matrices()
    n_p = m.A.shape[0]
    n_z = n_p + 2
    F = np.zeros((n_z, n_z))
    F[:n_p, :n_p] = m.A
    F[:n_p, n_p + 1] = m.B[:, 3]          # Δx_a (actuator state) drives the HIS
    F[n_p:, n_p:] = Aa
    E = np.zeros((n_z, N_DISTURBANCES + 1))
    E[:n_p, :N_DISTURBANCES] = m.B[:, :N_DISTURBANCES]
    E[n_p:, [N_DISTURBANCES]] = Ba
    n_u = E.shape[1]
    s = StudySystem(name, F, E, _mech_signals(m.C, n_z, n_u, 3, 2), has_hydraulics=True,
                    has_command_input=True, actuator_state_index=(n_p, n_p + 1))
    xa = np.zeros(n_z); xa[n_p + 1] = 1.0
    s.signals["actuator_displacement"] = (xa, np.zeros(n_u))
    s.signals["actuator_speed"] = s.derivative("actuator_displacement")
    s.signals["actuator_acceleration"] = s.derivative("actuator_speed")
    _add_pressures(s, p, slice(0, 8), n_z)
    return s


def roll_stiffness(p: RigParameters, system: str) -> float:
    """Static roll stiffness f_r/φ_s [N/rad] of 'conventional' or 'passive HIS' from the model's DC gain.

    Parameters
    ----------
    p : RigParameters
        Parameter set of the model whose DC gain is read.
    system : str
        ``"conventional"`` selects the unconnected half car; any other value the passive HIS (Δx_a = 0).

    Returns
    -------
    float
        1 / (DC gain from f_r to φ_s) [N/rad].
    """
    m = physical.conventional_half_car(p) if system == "conventional" else physical.his_state_space(p, active=False)
    return 1.0 / float(m.dcgain()[3, 2])


def passive_roll_resonance(p: RigParameters) -> float:
    """Frequency [rad/s] of the peak of |φ_s/f_r| of the passive HIS (searched over 0.5–100 rad/s).

    Parameters
    ----------
    p : RigParameters
        Parameter set of the passive HIS whose f_r → φ_s response is scanned.

    Returns
    -------
    float
        Roll resonance ω_r [rad/s]: the coarse-grid peak (2000 points), refined on 401 points around it.
    """
    m = channel(physical.his_state_space(p, active=False), 3, 2)
    w = np.linspace(0.5, 100.0, 2000)
    mag = np.abs(m(1j * w))
    k = int(np.argmax(mag))
    # refine on a fine grid around the coarse peak
    wf = np.linspace(w[max(k - 1, 0)], w[min(k + 1, w.size - 1)], 401)
    return float(wf[np.argmax(np.abs(m(1j * wf)))])


def identified_twin(p: RigParameters, name: str) -> StudySystem:
    """The emulator's identified twin (ahis_plant_sim.core.rig.identified_model) as a study system.

    The twin's inputs are the motor-speed command and the *commanded* roll moment M,
    which passes the roll-disturbance servo (as on the rig); the study's f_r enters as
    M = 2b·f_r (the plant core's convention f_r = M/(2b)). The twin has no road, bounce
    or lower-chamber pressures: road inputs are ignored, bounce and p3, p4 read 0, and
    p1 − p2 is the identified Δp split symmetrically (as the emulator does).

    Parameters
    ----------
    p : RigParameters
        The rig's parameters; only the half track ``p.b`` [m] is used (sensor half spacing, M = 2b·f_r).
    name : str
        Label for results and plots, e.g. ``"passive HIS (twin)"`` (the study marks the twin so).

    Returns
    -------
    StudySystem
        The twin's states; inputs (w1, w2, f_r, ω_cmd) with w1, w2 ignored; a command input.
    """
    from ahis_plant_sim.core import rig
    m = rig.identified_model(sensor_half_spacing_m=p.b)
    n_z = m.A.shape[0]
    E = np.zeros((n_z, N_DISTURBANCES + 1))
    E[:, 2] = m.B[:, 1] * 2.0 * p.b
    E[:, 3] = m.B[:, 0]
    n_u = E.shape[1]
    row = lambda out: (m.C[m.output_labels.index(out)].copy(), np.zeros(n_u))  # noqa: E731
    zero = (np.zeros(n_z), np.zeros(n_u))
    s = StudySystem(name, m.A, E, {
        "roll_angle": row("roll_angle"), "bounce": zero,
        "actuator_displacement": row("actuator_displacement"), "actuator_speed": row("actuator_speed"),
        "p1": row("pressure_left"), "p2": row("pressure_right"), "p3": zero, "p4": zero,
    }, has_hydraulics=True, has_command_input=True,
        actuator_state_index=(m.state_labels.index("motor_speed"), m.state_labels.index("actuator_displacement")))
    s.notes.append("identified twin (RIG.md §8): roll force enters as a commanded roll moment 2b·f_r through "
                   "the roll-actuator servo; no road/bounce channels; p3, p4 not modelled")
    return s
