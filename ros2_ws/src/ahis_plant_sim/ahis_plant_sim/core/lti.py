"""Linear time-invariant helpers: python-control models with named signals, exact ZOH
discretisation, frequency responses in Hz, Hankel singular values and balanced truncation.

Every linear model passed between modules is python-control's: :data:`StateSpace` or
:data:`TransferFunction` (s in rad/s). Frequencies in Hz appear only where a sweep plan, a
report or a CSV speaks Hz, through :func:`frequency_response` / :func:`siso_response`.

Discretisation is always exact zero-order hold by the matrix exponential of the
block matrix [[A, B], [0, 0]]·Ts, never forward Euler. The exact ZOH of a mode
is exact however fast the mode is (a pole at -1e4 rad/s simply decays to e^-10
within a tick), so no sub-stepping is needed for accuracy of a linear model.
"""
from __future__ import annotations

from typing import Sequence

import control
import numpy as np
import scipy.linalg
import scipy.signal


StateSpace = control.StateSpace
"""The plant cores' model type: python-control's, with named inputs, outputs and states
(``input_labels``, ``output_labels``, ``state_labels``); ``dt`` = 0 continuous, else Ts [s]."""

TransferFunction = control.TransferFunction
"""The identified channels' model type (twin, fits): python-control's; call it at s = jω [rad/s]."""


def linear_model(A, B, C, D, inputs: Sequence[str] = (), outputs: Sequence[str] = (),
                 states: Sequence[str] = (), dt: float = 0.0) -> StateSpace:
    """ẋ = A x + B u, y = C x + D u (or x[k+1] = A x[k] + B u[k] when ``dt`` > 0), as given: no
    state is removed. Signals without names are labelled u[i], y[i], x[i] (python-control's).

    Parameters
    ----------
    A, B, C, D : array_like
        State, input, output and feedthrough matrices, shapes (n, n), (n, m), (p, n), (p, m);
        each is converted to a 2-D float array.
    inputs, outputs, states : sequence of str
        Signal names (m, p and n of them); an empty sequence keeps python-control's defaults.
    dt : float
        0 for a continuous model, else the sample time Ts [s].

    Returns
    -------
    StateSpace
        The named python-control model.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B, C, D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (B, C, D))
    names = {k: list(v) for k, v in (("inputs", inputs), ("outputs", outputs), ("states", states)) if v}
    return control.ss(A, B, C, D, dt, **names)


def channel(model: StateSpace, output: str | int, input: str | int) -> StateSpace:
    """The single-input single-output sub-model ``output`` ← ``input`` (by name or index).

    Parameters
    ----------
    model : StateSpace
        The multi-input multi-output model.
    output : str or int
        Output label or index.
    input : str or int
        Input label or index.

    Returns
    -------
    StateSpace
        SISO model with all of ``model``'s states, its ``dt`` and the two signal names.

    Raises
    ------
    KeyError
        For an unknown signal name.
    """
    i = _index(model.output_labels, output, "output")
    j = _index(model.input_labels, input, "input")
    return linear_model(model.A, model.B[:, [j]], model.C[[i], :], model.D[[i]][:, [j]],
                        (model.input_labels[j],), (model.output_labels[i],), model.state_labels, model.dt)


def frequency_response(model: StateSpace, freq_hz) -> np.ndarray:
    """G(j 2π f), or G_d(e^{j 2π f Ts}) for a discrete model, at each frequency [Hz];
    shape (len(f), n_out, n_in).

    Parameters
    ----------
    model : StateSpace
        Continuous or discrete model (a TransferFunction works the same way).
    freq_hz : float or array_like
        Frequencies f [Hz] (a scalar is treated as one frequency).

    Returns
    -------
    numpy.ndarray
        Complex response, shape (len(f), n_out, n_in).
    """
    w = 2 * np.pi * np.atleast_1d(np.asarray(freq_hz, dtype=float))
    x = np.exp(1j * w * model.dt) if model.isdtime(strict=True) else 1j * w
    return np.moveaxis(np.asarray(model(x, squeeze=False)), -1, 0)


def _index(names: Sequence[str], name: str | int, what: str) -> int:
    if isinstance(name, int):
        return name
    try:
        return list(names).index(name)
    except ValueError:
        raise KeyError(f"unknown {what} {name!r}; known: {', '.join(names)}") from None


def zoh_matrices(A: np.ndarray, B: np.ndarray, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation.

    ``expm([[A, B], [0, 0]]·Ts) = [[Phi, Gamma], [0, I]]``, i.e. Phi = e^{A Ts},
    Gamma = ∫₀^Ts e^{A τ} dτ · B, exact for inputs held constant over the tick.

    Parameters
    ----------
    A : numpy.ndarray
        Continuous state matrix, shape (n, n).
    B : numpy.ndarray
        Continuous input matrix, shape (n, m).
    Ts : float
        Sample time [s].

    Returns
    -------
    Phi : numpy.ndarray
        Discrete state matrix e^{A Ts}, shape (n, n).
    Gamma : numpy.ndarray
        Discrete input matrix, shape (n, m).
    """
    n, m = B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = A
    block[:n, n:] = B
    E = scipy.linalg.expm(block * Ts)
    return E[:n, :n].copy(), E[:n, n:].copy()


def discretise(model: StateSpace, Ts: float) -> StateSpace:
    """ZOH-discretise ``model`` at sample time ``Ts`` [s] (see :func:`zoh_matrices`); the names stay.

    Parameters
    ----------
    model : StateSpace
        Continuous model.
    Ts : float
        Sample time [s].

    Returns
    -------
    StateSpace
        Discrete model (Phi, Gamma, C, D) with ``dt`` = Ts and the same signal names.
    """
    Phi, Gamma = zoh_matrices(model.A, model.B, Ts)
    return linear_model(Phi, Gamma, model.C, model.D, model.input_labels, model.output_labels,
                        model.state_labels, Ts)


def transfer_function(num, den, input: str = "u", output: str = "y",
                      name: str | None = None) -> TransferFunction:
    """A SISO transfer function num(s)/den(s) with named signals.

    Parameters
    ----------
    num, den : array_like
        Coefficients, highest power of s first (s in rad/s). An improper model (numerator
        degree above the denominator's) is allowed for frequency responses; :func:`tf_model`
        refuses it.
    input, output : str
        Signal names, by convention with their unit (``"displacement_mm"``).
    name : str, optional
        What the model is, for printing.

    Returns
    -------
    TransferFunction
    """
    num = np.atleast_1d(np.asarray(num, dtype=float))
    den = np.atleast_1d(np.asarray(den, dtype=float))
    return control.tf(num, den, inputs=[input], outputs=[output], name=name)


def num_den(model: TransferFunction) -> tuple[np.ndarray, np.ndarray]:
    """The coefficient arrays (highest power first) of a SISO transfer function.

    Parameters
    ----------
    model : TransferFunction
        A SISO transfer function.

    Returns
    -------
    num, den : numpy.ndarray
        Copies of the numerator and denominator coefficients (1-D float arrays).

    Raises
    ------
    ValueError
        If ``model`` is not SISO.
    """
    if model.ninputs != 1 or model.noutputs != 1:
        raise ValueError(f"num_den needs a SISO model, got {model.noutputs}×{model.ninputs}")
    return (np.asarray(model.num[0][0], dtype=float).copy(),
            np.asarray(model.den[0][0], dtype=float).copy())


def siso_response(model: StateSpace | TransferFunction, freq_hz) -> np.ndarray:
    """G(j 2π f) of a SISO model at each frequency [Hz], a 1-D complex array.

    Parameters
    ----------
    model : StateSpace or TransferFunction
        SISO model (for a MIMO one, the first output ← first input).
    freq_hz : float or array_like
        Frequencies f [Hz].

    Returns
    -------
    numpy.ndarray
        Complex response, shape (len(f),).
    """
    return frequency_response(model, freq_hz)[:, 0, 0]


def tf_model(num: list[float] | np.ndarray, den: list[float] | np.ndarray,
             input: str = "u", output: str = "y") -> StateSpace:
    """State-space realisation (scipy's controllable canonical form) of a proper SISO
    transfer function num(s)/den(s); raises ValueError for an improper one.

    Parameters
    ----------
    num, den : list of float or numpy.ndarray
        Coefficients, highest power of s first (s in rad/s).
    input, output : str
        Signal names; the states are named ``{output}_x0``, ``{output}_x1``, ...

    Returns
    -------
    StateSpace
        Continuous SISO realisation with len(den) − 1 states.

    Raises
    ------
    ValueError
        If the leading denominator coefficient is zero (or ``den`` is empty), or the
        numerator has more coefficients than the denominator (improper).
    """
    num = np.atleast_1d(np.asarray(num, dtype=float))
    den = np.atleast_1d(np.asarray(den, dtype=float))
    if den.size < 1 or den[0] == 0:
        raise ValueError("denominator must have a non-zero leading coefficient")
    if num.size > den.size:
        raise ValueError(f"transfer function is improper (numerator degree {num.size - 1} > "
                         f"denominator degree {den.size - 1}); add poles first")
    A, B, C, D = scipy.signal.tf2ss(num, den)
    return linear_model(A, B, C, D, (input,), (output,), [f"{output}_x{i}" for i in range(A.shape[0])])


def hankel_singular_values(model: StateSpace) -> np.ndarray:
    """Hankel singular values (largest first) of a stable model (python-control ``hsvd``).

    Parameters
    ----------
    model : StateSpace
        Stable model.

    Returns
    -------
    numpy.ndarray
        The Hankel singular values, shape (n_states,).
    """
    return np.asarray(control.hsvd(model))


def balanced_truncation(model: StateSpace, order: int) -> StateSpace:
    """Balanced truncation of a stable model to ``order`` states (python-control ``balred``,
    slycot's AB09AD), matching DC gain is not enforced (method 'truncate').

    Parameters
    ----------
    model : StateSpace
        Stable model.
    order : int
        Number of states to keep.

    Returns
    -------
    StateSpace
        Reduced model with ``model``'s input and output names and states ``balanced_0``, ...
    """
    reduced = control.balred(model, order, method="truncate")
    return linear_model(reduced.A, reduced.B, reduced.C, reduced.D, model.input_labels, model.output_labels,
                        [f"balanced_{i}" for i in range(order)])
