"""The time series one simulation run produces (SI), and the RIG.md §5 quantities derived from it."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ahis_common.limits import monitored_quantities


@dataclass
class SimulationResult:
    """Time series of one run on the tick grid, SI units.

    ``pressures`` are the chamber pressures p1..p4 (upper-left, upper-right,
    lower-left, lower-right) relative to the working pressure P (eq 4.27),
    shape (N, 4); all zero for the conventional suspension (no HIS).
    """

    system: str                       # "conventional", "passive HIS", "active HIS (physical_lqr)", ...
    scenario: str
    time: np.ndarray                  # [s]
    roll_angle: np.ndarray            # φ_s [rad]
    bounce: np.ndarray                # x_s [m]
    actuator_displacement: np.ndarray  # Δx_a [m]
    actuator_speed: np.ndarray        # Δẋ_a [m/s]
    pressures: np.ndarray             # (N, 4) [Pa]
    roll_force: np.ndarray            # f_r [N]
    lateral_acceleration: np.ndarray  # a_l [m/s²]
    road_left: np.ndarray             # w1 [m]
    road_right: np.ndarray            # w2 [m]
    roll_rate: np.ndarray | None = None  # φ̇_s [rad/s], from the state (not differentiated)
    has_hydraulics: bool = True
    notes: list[str] = field(default_factory=list)

    @property
    def differential_pressure(self) -> np.ndarray:
        """p1 − p2, left minus right circuit [Pa] (RIG.md §4)."""
        return self.pressures[:, 0] - self.pressures[:, 1]

    def monitored(self) -> dict[str, np.ndarray]:
        """The RIG.md §5 quantities as time series (ahis_common.limits.monitored_quantities).

        Returns
        -------
        dict of str to numpy.ndarray
            Signed SI series, shape (N,), by quantity name (actuator displacement and speed, axial load,
            mechanical power, motor speed and torque, volumetric flow, differential pressure).
        """
        return monitored_quantities(self.actuator_displacement, self.actuator_speed, self.differential_pressure)
