"""The fake device's rig: the plant core's emulated rig (ahis_plant_sim.core.rig), in transducer volts.

Only for exercising the bridge end to end without hardware: motor speed and
roll moment in, the four transducer voltages (after the §9 sensor chain) out.
The models, calibrations and noise are the emulator's own, so a sweep through
the bridge and the fake device sees the same rig as the emulated plant node.
"""
from __future__ import annotations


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
        """ADC voltages of the state at t_k.

        Returns
        -------
        tuple of float
            The four voltages [V] (lvdt_left, lvdt_right, pressure_left, pressure_right).
        """
        return tuple(self.emulator.sample())

    def advance(self, motor_speed_rad_s: float, roll_moment_nm: float) -> None:
        """Hold the commands over [t_k, t_k+1) and step.

        Parameters
        ----------
        motor_speed_rad_s : float
            Motor speed command [rad/s]; the emulator ignores NaN/inf and clips it at the limits as it steps.
        roll_moment_nm : float
            Roll-disturbance moment command [N·m]; NaN/inf is ignored, the rest held within ±MAX_ROLL_MOMENT_NM.
        """
        em = self.emulator
        em.set_motor_speed_command(motor_speed_rad_s)
        em.set_roll_moment_command(roll_moment_nm)
        em.step()

    def step(self, motor_speed_rad_s: float, roll_moment_nm: float) -> tuple[float, float, float, float]:
        """Sample the ADC voltages at t_k, then hold the commands over [t_k, t_k+1) and step.

        Parameters
        ----------
        motor_speed_rad_s, roll_moment_nm : float
            The commands [rad/s], [N·m] held after the sample, handled as in :meth:`advance`.

        Returns
        -------
        tuple of float
            The four voltages [V] at t_k, sampled before the step (as :meth:`sample`).
        """
        em = self.emulator
        volts = tuple(em.sample())
        em.set_motor_speed_command(motor_speed_rad_s)
        em.set_roll_moment_command(roll_moment_nm)
        em.step()
        return volts


def make_model(name: str, dt: float = 1e-3, seed: int = 0, noise: bool | None = None,
               sensors_file: str | None = None):
    """``identified`` / ``physical``: the plant core's emulated rig.

    Parameters
    ----------
    name : str
        The plant model, ``identified`` or ``physical``.
    dt : float, optional
        Tick period [s].
    seed : int, optional
        Seed of the sensor noise.
    noise : bool or None, optional
        Sensor noise on or off; None keeps the sensor configuration's setting.
    sensors_file : str or None, optional
        Path of a sensor configuration file; None: the default SensorConfig.

    Returns
    -------
    EmulatedRig
        The emulated rig.
    """
    return EmulatedRig(name, seed=seed, dt=dt, sensors_file=sensors_file, noise=noise)
