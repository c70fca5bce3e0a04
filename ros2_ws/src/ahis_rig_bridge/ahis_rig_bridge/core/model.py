"""A synthetic rig for the fake device: the identified twin (RIG.md §8) and the sensor chain (§9).

Only for exercising the bridge end to end without hardware: motor speed and
roll moment in, the four transducer voltages out. It is a stand-in until the
plant engineer's ``ahis_plant_sim.core`` provides the real emulated rig; the
fake device takes any object with this ``step`` signature.

Channels (research units, ahis_common.model_units): u̇ command unit → u [mm]
(−5.95/(s² + 10.96 s)), u → roll y [mrad] ((12.55 s + 565.8)/(s² + 1.336 s + 165.8)),
w [kN·m] → y ((−97.64 s + 1.063e4)/(s² + 1.547 s + 176.7)); the differential
pressure uses the proper low-order part of the u → Δp fit,
(2.639 s + 40.06)/(s² + 1.184 s + 169.6) [bar/mm] (the s⁴, s³, s² numerator
terms make the identified fit improper; dropped here).

Sensor chain (RIG.md §9): LVDT D[mm] = −6.0037·V + 133.61 about the static
position (V = 0 at rest); body sides x3 = −b·φ (left), x4 = +b·φ (right),
b = 0.7 m (RIG.md §2, φ = (x4 − x3)/(2b), §3); pressures
P[bar] = 25·(V − V_offset) with V_offset = 1.036 (left), 0.940 (right), about
the 14 bar working pressure (RIG.md §2), split ±Δp/2.
"""
from __future__ import annotations

import numpy as np
from scipy import signal

from ahis_common.model_units import command_units_from_motor_speed

HALF_TRACK_M = 0.7
LVDT_MM_PER_V = -6.0037
WORKING_PRESSURE_BAR = 14.0
PRESSURE_BAR_PER_V = 25.0
PRESSURE_OFFSET_V = (1.036, 0.940)


class _Discrete:
    """One SISO transfer function, ZOH-discretised, stepped sample by sample."""

    def __init__(self, num, den, dt: float):
        a, b, c, d, _ = signal.cont2discrete(signal.tf2ss(num, den), dt, method="zoh")
        self.a, self.b, self.c, self.d = np.asarray(a), np.asarray(b).ravel(), np.asarray(c).ravel(), float(np.asarray(d).ravel()[0])
        self.x = np.zeros(self.a.shape[0])

    def step(self, u: float) -> float:
        y = float(self.c @ self.x) + self.d * u
        self.x = self.a @ self.x + self.b * u
        return y


class SyntheticRig:
    """Identified-twin dynamics plus the sensor chain, in transducer volts."""

    def __init__(self, dt: float = 1e-3, noise_v: float = 0.0, seed: int = 0):
        self.u_cmd_to_u = _Discrete([-5.95], [1.0, 10.96, 5.859e-11], dt)
        self.u_to_y = _Discrete([12.55, 565.8], [1.0, 1.336, 165.8], dt)
        self.w_to_y = _Discrete([-97.64, 1.063e4], [1.0, 1.547, 176.7], dt)
        self.u_to_dp = _Discrete([2.639, 40.06], [1.0, 1.184, 169.6], dt)
        self.noise_v = noise_v
        self.rng = np.random.default_rng(seed)
        self.actuator_mm = 0.0
        self.roll_mrad = 0.0
        self.dp_bar = 0.0

    def sample(self) -> tuple[float, float, float, float]:
        """The last sample's voltages (lockstep; one tick behind :meth:`step`'s)."""
        return getattr(self, "_last", (0.0, 0.0) + tuple(
            WORKING_PRESSURE_BAR / PRESSURE_BAR_PER_V + o for o in PRESSURE_OFFSET_V))

    def advance(self, motor_speed_rad_s: float, roll_moment_nm: float) -> None:
        self._last = self.step(motor_speed_rad_s, roll_moment_nm)

    def step(self, motor_speed_rad_s: float, roll_moment_nm: float) -> tuple[float, float, float, float]:
        """Advance one sample; return (lvdt_left, lvdt_right, pressure_left, pressure_right) volts."""
        u = self.u_cmd_to_u.step(command_units_from_motor_speed(motor_speed_rad_s))
        self.actuator_mm = u
        self.roll_mrad = self.u_to_y.step(u) + self.w_to_y.step(roll_moment_nm * 1e-3)
        self.dp_bar = self.u_to_dp.step(u)
        phi = self.roll_mrad * 1e-3
        x_left_mm, x_right_mm = -HALF_TRACK_M * phi * 1e3, HALF_TRACK_M * phi * 1e3
        volts = [x_left_mm / LVDT_MM_PER_V, x_right_mm / LVDT_MM_PER_V,
                 (WORKING_PRESSURE_BAR + self.dp_bar / 2) / PRESSURE_BAR_PER_V + PRESSURE_OFFSET_V[0],
                 (WORKING_PRESSURE_BAR - self.dp_bar / 2) / PRESSURE_BAR_PER_V + PRESSURE_OFFSET_V[1]]
        if self.noise_v > 0:
            volts = list(np.asarray(volts) + self.rng.normal(0.0, self.noise_v, 4))
        return tuple(float(v) for v in volts)


class EmulatedRig:
    """The plant engineer's emulated rig (ahis_plant_sim.core.rig.RigEmulator) behind the fake device.

    Same model, sensor chain (noise, 12-bit quantisation over the amplifier
    ranges, RIG.md §9) and limits as the emulated graph's plant node; per tick
    the ADC voltages of the state at t_k are sampled, then the commands held
    over [t_k, t_k+1) (ARCHITECTURE.md "The tick and the clock").
    """

    def __init__(self, plant_model: str = "identified", seed: int = 0, dt: float = 1e-3,
                 sensors_file: str | None = None, noise: bool | None = None):
        from dataclasses import replace

        from ahis_plant_sim.core.parameters import default_rig_parameters
        from ahis_plant_sim.core.rig import RigEmulator
        from ahis_plant_sim.core.sensors import SensorConfig, load_sensor_config
        sensors = load_sensor_config(sensors_file) if sensors_file else SensorConfig()
        if noise is not None:
            sensors = replace(sensors, noise_enabled=noise)
        self.emulator = RigEmulator(plant_model, default_rig_parameters(), sensors, seed=seed, Ts=dt)

    def sample(self) -> tuple[float, float, float, float]:
        """ADC voltages of the state at t_k."""
        return tuple(self.emulator.sample())

    def advance(self, motor_speed_rad_s: float, roll_moment_nm: float) -> None:
        """Hold the commands over [t_k, t_k+1) and step."""
        em = self.emulator
        em.set_motor_speed_command(motor_speed_rad_s)
        em.set_roll_moment_command(roll_moment_nm)
        em.step()

    def step(self, motor_speed_rad_s: float, roll_moment_nm: float) -> tuple[float, float, float, float]:
        em = self.emulator
        volts = tuple(em.sample())
        em.set_motor_speed_command(motor_speed_rad_s)
        em.set_roll_moment_command(roll_moment_nm)
        em.step()
        return volts


def make_model(name: str, dt: float = 1e-3, seed: int = 0, noise: bool | None = None,
               sensors_file: str | None = None):
    """``identified`` / ``physical``: the plant core's emulated rig; ``synthetic``: :class:`SyntheticRig`."""
    if name == "synthetic":
        return SyntheticRig(dt=dt)
    return EmulatedRig(name, seed=seed, dt=dt, sensors_file=sensors_file, noise=noise)
