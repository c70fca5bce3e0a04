"""Compensator presets of RIG.md §7 and the design step that produces a compensator.

- ``moderate`` / ``aggressive``: the chapter-8 LQG on the eq 8.2 model. Continuous
  LQR with R = 1, N = 0 and Q = diag(1, 1, q33, q44), q44 = 1e5 / 1e7. The gains
  that ran on the rig are reproduced with q33 = 1 (RIG.md §7 note), so that is the
  preset default; ``q33=1e3`` gives the printed Q.
- ``physical_lqr``: the chapter-4 design on the physical model's actuator → roll
  channel reduced to order 2 by balanced truncation, Q = diag(1, 10), R = 0.01,
  Luenberger observer poles −200, −201. Its input is actuator *displacement*, not a
  motor speed, so it is a design/prediction preset; the node refuses to run it.

Kalman noise intensities (RIG.md §7 note: the printed Qn = 1, Rn = 1e5 make the
estimator ignore the measurement, ≈ 0 dB predicted attenuation):

- ``noise="sensor"`` (default): Rn is the variance of the roll-measurement noise
  actually present in the emulated sensor chain (30 dB SNR per LVDT on a 1 V RMS
  reference signal, 12-bit ADC; RIG.md §1, §9), in mrad²: Rn = σ_φ², σ_φ ≈ 0.19 mrad
  (:func:`roll_noise_std_mrad`). Qn (process noise through B, in
  command units² per tick) is Rn·process_to_measurement (default 1e3): a tuning
  choice that sets the estimator bandwidth, not a measured quantity. With the
  defaults the predicted resonant-peak attenuation on the twin is ≈ 3.9 dB
  (moderate) and ≈ 7.5 dB (aggressive), close to the reported 4 and 8 dB.
- ``noise="printed"``: Qn = 1, Rn = 1e5.
"""
from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ahis_lqg.core import design as dz
from ahis_lqg.core.models import eq_8_2

PRESETS = ("moderate", "aggressive", "physical_lqr")
RUNNABLE_PRESETS = ("moderate", "aggressive")
Q44 = {"moderate": 1e5, "aggressive": 1e7}
PRINTED_QN, PRINTED_RN = 1.0, 1e5
PROCESS_TO_MEASUREMENT = 1e3


class UnknownPresetError(ValueError):
    pass


@dataclass
class LqgDesign:
    """A designed discrete compensator (current-estimate LQG) in model units."""

    Ad: np.ndarray
    Bd: np.ndarray
    C: np.ndarray
    K: np.ndarray
    M: np.ndarray           # current-estimate gain
    L: np.ndarray           # predictor gain
    ts: float
    preset: str
    model: dz.StateSpace    # continuous design model
    provenance: dict[str, Any] = field(default_factory=dict)
    lqr_residual: float = 0.0
    kalman_residual: float = 0.0
    lqr_poles: np.ndarray | None = None     # eig(A − BK): s-plane, z-plane for a discrete LQR
    input_unit: str = "command_unit"
    output_unit: str = "mrad"

    @property
    def Lw(self) -> np.ndarray:
        """Noise cross-term correction of the time update, L − Ad M (zero when Nn = 0)."""
        return self.L - self.Ad @ self.M

    def compensator_ss(self):
        """Discrete state space (Ac, Bc, Cc, Dc) of this compensator, y → u (predict.compensator_ss).

        Returns
        -------
        tuple of np.ndarray
            (Ac, Bc, Cc, Dc), state the a-priori estimate x̂[k|k−1].
        """
        from ahis_lqg.core.predict import compensator_ss
        return compensator_ss(self.Ad, self.Bd, self.C, self.K, self.M, self.Lw)


def roll_noise_std_mrad(sensor_config=None) -> float:
    """Standard deviation of the roll-measurement noise [mrad] of the sensor chain (RIG.md §1, §9).

    Each LVDT carries white noise σ_V = reference_rms_v·10^(−snr_db/20) plus 12-bit
    quantisation LSB/√12 (ahis_plant_sim.core.sensors); the LVDT gain is
    |6.0037| mm/V (table 6.1) and φ_s = (x_r − x_l)/(2s), so
    σ_φ = √2·σ_x/(2s) (mm over m = mrad).

    Parameters
    ----------
    sensor_config : SensorConfig, optional
        The sensor chain; None: ``SensorConfig()`` defaults.

    Returns
    -------
    float
        σ_φ [mrad].
    """
    from ahis_plant_sim.core.sensors import LVDT_MM_PER_V, SensorConfig
    cfg = sensor_config or SensorConfig()
    sigma_v = float(np.hypot(cfg.noise_sigmas_v()[0], cfg.lvdt_range.lsb_v / np.sqrt(12.0)))
    sigma_x_mm = abs(LVDT_MM_PER_V) * sigma_v
    return float(np.sqrt(2.0) * sigma_x_mm / (2.0 * cfg.lvdt_half_spacing_m))


def sensor_noise(sensor_config=None, process_to_measurement: float = PROCESS_TO_MEASUREMENT) -> tuple[float, float]:
    """(Qn, Rn) from the sensor noise actually present (see the module docstring).

    Parameters
    ----------
    sensor_config : SensorConfig, optional
        The sensor chain; None: ``SensorConfig()`` defaults.
    process_to_measurement : float
        The ratio Qn / Rn (a tuning choice).

    Returns
    -------
    qn : float
        Process-noise intensity, Rn·process_to_measurement [command unit² per tick].
    rn : float
        Measurement-noise variance σ_φ² [mrad²].
    """
    rn = roll_noise_std_mrad(sensor_config) ** 2
    return rn * process_to_measurement, rn


def design_lqg(model: dz.StateSpace, q_diag, r: float, qn: float, rn: float, ts: float = 1e-3,
               preset: str = "custom", discrete_lqr: bool = False, model_name: str = "",
               input_unit: str = "command_unit", output_unit: str = "mrad",
               extra: dict[str, Any] | None = None) -> LqgDesign:
    """LQR (continuous as in RIG.md §7, or discrete) + discrete Kalman at ``ts`` (ZOH, G = Bd).

    Parameters
    ----------
    model : dz.StateSpace
        Continuous SISO strictly proper model (D = 0), n states, model units.
    q_diag : array_like
        The n diagonal entries of the LQR state weight Q.
    r : float
        LQR input weight R.
    qn : float
        Kalman process-noise intensity (through Bd) [input unit²].
    rn : float
        Kalman measurement-noise variance [output unit², e.g. mrad²].
    ts : float
        Sample time [s] of the ZOH model and the Kalman filter.
    preset : str
        Name recorded in the design and its provenance.
    discrete_lqr : bool
        True: discrete LQR on the ZOH model; False: continuous LQR on ``model``.
    model_name : str
        Model label for the provenance.
    input_unit, output_unit : str
        The model's units, recorded in the design.
    extra : dict, optional
        Merged into the provenance.

    Returns
    -------
    LqgDesign
        Ad (n x n), Bd (n x 1), C (1 x n), K (1 x n), M and L (n x 1), residuals and the LQR closed-loop
        poles as ``lqr_poles`` (z-plane when ``discrete_lqr``).

    Raises
    ------
    dz.DesignError
        For D ≠ 0, a model that is not SISO, a wrong number of weights, or a failed LQR/Kalman design.
    """
    if np.any(model.D):
        raise dz.DesignError("the compensator needs a strictly proper model (D = 0)")
    if model.B.shape[1] != 1 or model.C.shape[0] != 1:
        raise dz.DesignError("the compensator is single-input single-output (motor speed → roll)")
    q_diag = np.asarray(q_diag, dtype=float).ravel()
    if q_diag.size != model.nstates:
        raise dz.DesignError(f"Q needs {model.nstates} diagonal weights (one per state), got {q_diag.size}")
    dmodel = dz.c2d_zoh(model, ts)
    res = dz.dlqr(dmodel, np.diag(q_diag), [[r]]) if discrete_lqr else dz.lqr(model, np.diag(q_diag), [[r]])
    kal = dz.dkalman(dmodel, [[qn]], [[rn]])
    prov = {
        "model": model_name, "preset": preset, "Q_diag": q_diag.tolist(), "R": float(r),
        "Qn": float(qn), "Rn": float(rn), "Nn": 0.0, "G": "B", "lqr": "discrete" if discrete_lqr else "continuous",
        "estimator": "current-estimate Kalman (u_k from y_k)", "discretisation": "zoh",
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }
    prov.update(extra or {})
    return LqgDesign(dmodel.A, dmodel.B, dmodel.C, res.K, kal.M, kal.L, ts, preset, model, prov,
                     res.residual, kal.residual, res.poles, input_unit, output_unit)


def preset_design(name: str, ts: float = 1e-3, q33: float = 1.0, noise: str = "sensor",
                  qn: float | None = None, rn: float | None = None) -> LqgDesign:
    """A preset of RIG.md §7 (``moderate``, ``aggressive``; ``physical_lqr`` via physical_lqr_design).

    Parameters
    ----------
    name : str
        'moderate' or 'aggressive'.
    ts : float
        Sample time [s].
    q33 : float
        Q weight on the third state: 1 gives the gains that ran on the rig, 1e3 the printed Q.
    noise : str
        Default noise: 'sensor' (:func:`sensor_noise`) or 'printed' (Qn = 1, Rn = 1e5).
    qn, rn : float, optional
        Override Qn [command unit²] and Rn [mrad²].

    Returns
    -------
    LqgDesign
        The design on eq 8.2 (command units → mrad).

    Raises
    ------
    UnknownPresetError
        For an unknown name or 'physical_lqr'.
    ValueError
        For another ``noise``.
    """
    if name not in PRESETS:
        raise UnknownPresetError(f"unknown preset {name!r}; known: {', '.join(PRESETS)}")
    if name == "physical_lqr":
        raise UnknownPresetError("physical_lqr is a state-feedback/observer design on actuator "
                                 "displacement; use physical_lqr_design()")
    if noise not in ("sensor", "printed"):
        raise ValueError(f"noise must be 'sensor' or 'printed', got {noise!r}")
    dqn, drn = sensor_noise() if noise == "sensor" else (PRINTED_QN, PRINTED_RN)
    qn = dqn if qn is None else qn
    rn = drn if rn is None else rn
    return design_lqg(eq_8_2(), [1.0, 1.0, q33, Q44[name]], 1.0, qn, rn, ts, preset=name,
                      model_name="eq 8.2 (RIG.md §7)", extra={"noise": noise, "q33": q33})


# ---------------------------------------------------------- physical model

@dataclass
class ObserverDesign:
    """Chapter-4 design: LQR K and Luenberger L on the reduced model (continuous)."""

    reduced: dz.StateSpace
    hankel_singular_values: np.ndarray
    K: np.ndarray
    L: np.ndarray
    lqr_residual: float
    closed_loop_poles: np.ndarray
    observer_poles: np.ndarray

    def observer_system(self):
        """A'' = A − LC − BK, B'' = L, C'' = I (RIG.md §7).

        Returns
        -------
        tuple of np.ndarray
            A'' (r x r), B'' = L (r x 1) and C'' = I (r x r), r = reduced order.
        """
        r = self.reduced
        return r.A - self.L @ r.C - r.B @ self.K, self.L, np.eye(r.nstates)


def physical_actuator_to_roll() -> dz.StateSpace:
    """Actuator displacement Δx_a [m] → roll φ_s [rad] of the active-HIS model (RIG.md §5, eqs 4.42–4.45).

    From the plant's physical model (ahis_plant_sim.core.physical, RIG.md §2 parameters).

    Returns
    -------
    StateSpace
        Continuous SISO model, input Δx_a [m], output φ_s [rad].
    """
    from ahis_plant_sim.core.parameters import default_rig_parameters
    from ahis_plant_sim.core.physical import his_state_space
    m = his_state_space(default_rig_parameters(), active=True)
    i_in, i_out = m.input_labels.index("dx_a"), m.output_labels.index("phi_s")
    return dz.as_state_space(m.A, m.B[:, i_in:i_in + 1], m.C[i_out:i_out + 1, :], m.D[i_out:i_out + 1, i_in:i_in + 1])


def physical_lqr_design(order: int = 2, q_diag=(1.0, 10.0), r: float = 0.01,
                        observer_poles=(-200.0, -201.0)) -> ObserverDesign:
    """RIG.md §7 chapter-4 design: balanced truncation to order 2, LQR, Luenberger at −200, −201.

    Parameters
    ----------
    order : int
        Order of the balanced truncation.
    q_diag : sequence of float
        The ``order`` diagonal entries of the LQR state weight Q.
    r : float
        LQR input weight R.
    observer_poles : sequence of float
        The ``order`` Luenberger observer poles (s-plane) [rad/s].

    Returns
    -------
    ObserverDesign
        The reduced model, the full model's Hankel singular values, K (1 x order), L (order x 1), the
        LQR residual and closed-loop poles, and the observer poles eig(A − L C).
    """
    full = physical_actuator_to_roll()
    red, hsv = dz.balanced_truncation(full, order)
    res = dz.lqr(red, np.diag(q_diag), [[r]])
    L = dz.luenberger(red, observer_poles)
    return ObserverDesign(red, hsv, res.K, L, res.residual, res.poles,
                          np.linalg.eigvals(red.A - L @ red.C))
