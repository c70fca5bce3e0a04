"""The rig's parameter set (RIG.md §2), loaded from YAML and validated.

A bad file is rejected naming file:line and the key (ahis_common.paramfile):
missing, non-numeric, NaN/inf, negative or zero values, and unknown keys.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path

from ahis_common.paramfile import Field, load_parameters
from ahis_common.paths import config_dir

_DOCS = {
    "m_s": "body mass [kg]", "I_s": "body roll inertia [kg m^2]", "m_u": "unsprung mass, each [kg]",
    "k_s": "suspension spring stiffness [N/m]", "k_t": "tyre spring stiffness [N/m]",
    "c_s": "equivalent suspension damping [N s/m]", "c_t": "tyre damping [N s/m]",
    "b": "half track width [m]", "h": "centre of gravity height [m]",
    "P0": "accumulator precharge pressure [Pa]", "P": "circuit working pressure [Pa]",
    "V0": "accumulator volume [m^3]", "gamma": "gas specific-heat ratio [-]",
    "a1": "suspension cylinder upper area [m^2]", "a2": "suspension cylinder lower area [m^2]",
    "a3": "actuator cylinder annular area [m^2]", "r1": "linear loss coefficient [Pa s/m^3]",
    "r2": "linear loss coefficient [Pa s/m^3]", "r3": "linear loss coefficient [Pa s/m^3]",
    "i_h": "fluid inertance [Pa s^2/m^3]",
}


@dataclass(frozen=True)
class RigParameters:
    """RIG.md §2 parameter set, SI units (see the table there for meanings)."""

    m_s: float = 475.0
    I_s: float = 120.0
    m_u: float = 35.0
    k_s: float = 20e3
    k_t: float = 172e3
    c_s: float = 240.0
    c_t: float = 1000.0
    b: float = 0.7
    h: float = 0.5
    P0: float = 250e3
    P: float = 14e5
    V0: float = 0.32e-3
    gamma: float = 1.4
    a1: float = 5.1e-4
    a2: float = 4.1e-4
    a3: float = 1.2e-3
    r1: float = 1.0e7
    r2: float = 1.0e7
    r3: float = 1.0e7
    i_h: float = 1.0e4

    @property
    def V(self) -> float:
        """Gas volume at rest V = V0·P0/P [m³] (RIG.md §2)."""
        return self.V0 * self.P0 / self.P

    @property
    def c_h(self) -> float:
        """Accumulator capacitance c_h = V/(γ·P) [m³/Pa] (eq 4.21, linearised at (P, V))."""
        return self.V / (self.gamma * self.P)


RIG_PARAMETER_SCHEMA = {f.name: Field("float", check="positive", doc=_DOCS[f.name])
                        for f in fields(RigParameters)}
"""Every RIG.md §2 key is required and must be a finite number > 0."""


def load_rig_parameters(path: str | Path) -> RigParameters:
    """Read a rig parameter file (layout of config/rig_parameters.yaml).

    Parameters
    ----------
    path : str or pathlib.Path
        The YAML file; every RIG.md §2 key is required, SI units.

    Returns
    -------
    RigParameters
        The validated parameter set.

    Raises
    ------
    ahis_common.paramfile.ParameterFileError
        ``file:line: key 'k_s': must be > 0, got -20000.0`` and the like.
    """
    return RigParameters(**load_parameters(path, RIG_PARAMETER_SCHEMA))


def package_config_dir() -> Path:
    """The package's config folder: the installed share/ahis_plant_sim/config, else the source tree.

    Returns
    -------
    pathlib.Path
        The config directory (``ahis_common.paths.config_dir("ahis_plant_sim")``).
    """
    return config_dir("ahis_plant_sim")


def default_rig_parameters() -> RigParameters:
    """The package's config/rig_parameters.yaml.

    Returns
    -------
    RigParameters
        The parameters read from that file by :func:`load_rig_parameters`.
    """
    return load_rig_parameters(package_config_dir() / "rig_parameters.yaml")
