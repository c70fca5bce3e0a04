"""Measured attenuation for the demo report (pure: numpy, no rclpy).

Units: research units (ahis_common.model_units): command_unit, kN·m → mrad.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def db(x) -> np.ndarray:
    return 20 * np.log10(np.abs(x))


@dataclass
class Attenuation:
    setting: str
    measured_peak_db: float        # max |OL| − max |CL| over the grid points (measured)
    predicted_peak_db: float       # the same on the continuous prediction (identified models)
    predicted_peak_grid_db: float  # the prediction sampled on the grid points
    measured_at_res_db: float      # OL − CL at the grid point of the open-loop peak
    predicted_at_res_db: float
    f_res_hz: float
    research_db: float


def measured_attenuation(f_ol, ol, f_cl, cl):
    """(peak attenuation, attenuation at the open-loop peak's frequency, that frequency) from two FRF tables.

    Only the frequencies present in both tables are compared.
    """
    f_ol, f_cl = np.asarray(f_ol), np.asarray(f_cl)
    common = [f for f in f_ol if np.any(np.isclose(f_cl, f, rtol=2e-2))]
    if not common:
        raise ValueError("open- and closed-loop tables share no frequency")
    o = np.array([abs(ol[np.argmin(abs(f_ol - f))]) for f in common])
    c = np.array([abs(cl[np.argmin(abs(f_cl - f))]) for f in common])
    i = int(np.argmax(o))
    return float(db(o.max()) - db(c.max())), float(db(o[i]) - db(c[i])), float(common[i])
