"""Plant models the compensator is designed on or predicted against (RIG.md §7, §8).

Research units throughout (ahis_common.model_units): motor-speed command in
command units, actuator displacement in mm, roll in mrad, roll moment in kN·m.
"""
from __future__ import annotations

import numpy as np

from ahis_lqg.core.design import StateSpace, as_state_space, from_tf
from ahis_lqg.core.modelfile import channels_from
from ahis_lqg.core.predict import PlantChannels
from ahis_plant_sim.core import twin
from ahis_plant_sim.core.lti import num_den

# The research's models are defined once, in the plant core (RIG.md §7, §8).
_EQ_8_2 = twin.CONTROLLER_MODEL_EQ_8_2


def eq_8_2() -> StateSpace:
    """The chapter-8 design model (eq 8.2): command units → mrad.

    Its transfer function is −(73.42 s + 5842)/(s⁴ + 14.46 s³ + 197.3 s² + 2332 s)
    (RIG.md §7 note): negative sign, like the twin chain below.

    Returns
    -------
    StateSpace
        Continuous 4-state model, input command units, output roll [mrad].
    """
    return as_state_space(_EQ_8_2["A"], _EQ_8_2["B"], _EQ_8_2["C"])


def identified_h() -> StateSpace:
    """eq 8.1 H(s) as printed (positive sign: opposite to eq 8.2 and the twin).

    Returns
    -------
    StateSpace
        Continuous controllable canonical realisation (4 states), command units → roll [mrad].
    """
    return from_tf(*num_den(twin.COMMAND_TO_ROLL_DIRECT))


def _series(first: StateSpace, second: StateSpace) -> StateSpace:
    n1, n2 = first.nstates, second.nstates
    A = np.block([[first.A, np.zeros((n1, n2))], [second.B @ first.C, second.A]])
    B = np.vstack([first.B, second.B @ first.D])
    C = np.hstack([second.D @ first.C, second.C])
    return as_state_space(A, B, C, second.D @ first.D)


def twin_channels() -> PlantChannels:
    """The emulated twin of RIG.md §8: roll = (u̇→u→y) u̇ + (w→y) w.

    The same chain the plant engineer emulates (issue notes): negative command sign
    in research units, like eq 8.2.

    Returns
    -------
    PlantChannels
        Continuous; inputs motor-speed command [command unit] and roll moment [kN·m], output roll [mrad].
    """
    cmd = _series(from_tf(*num_den(twin.COMMAND_TO_DISPLACEMENT)),
                  from_tf(*num_den(twin.DISPLACEMENT_TO_ROLL)))
    dist = from_tf(*num_den(twin.MOMENT_TO_ROLL))
    return channels_from(cmd, dist, name="twin (RIG.md §8 chain u̇→u→y, w→y)")


def input_disturbance_channels(model: StateSpace) -> PlantChannels:
    """A design model with the disturbance entering like the command (G = B).

    Parameters
    ----------
    model : StateSpace
        SISO design model: A (n x n), B (n x 1), C (1 x n); its D is not used.

    Returns
    -------
    PlantChannels
        The model with B = [B, B] (command and disturbance columns).
    """
    return PlantChannels(model.A, np.hstack([model.B, model.B]), model.C, name="design model, w like u")
