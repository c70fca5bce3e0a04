"""Linear time-invariant helpers: models, exact ZOH discretisation, frequency responses,
Hankel singular values and balanced truncation.

Discretisation is always exact zero-order hold by the matrix exponential of the
block matrix [[A, B], [0, 0]]·Ts, never forward Euler. The exact ZOH of a mode
is exact however fast the mode is (a pole at -1e4 rad/s simply decays to e^-10
within a tick), so no sub-stepping is needed for accuracy of a linear model.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.signal


@dataclass(frozen=True)
class LinearModel:
    """Continuous-time state space ẋ = A x + B u, y = C x + D u, with named signals."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    inputs: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ()
    states: tuple[str, ...] = ()

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    def input_index(self, name: str) -> int:
        return _index(self.inputs, name, "input")

    def output_index(self, name: str) -> int:
        return _index(self.outputs, name, "output")

    def channel(self, output: str | int, input: str | int) -> "LinearModel":
        """The single-input single-output sub-model ``output`` ← ``input``."""
        i = self.output_index(output) if isinstance(output, str) else output
        j = self.input_index(input) if isinstance(input, str) else input
        return LinearModel(self.A, self.B[:, [j]], self.C[[i], :], self.D[[i]][:, [j]],
                           (self.inputs[j],) if self.inputs else (),
                           (self.outputs[i],) if self.outputs else (), self.states)

    def poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.A)

    def dc_gain(self) -> np.ndarray:
        """G(0) = D − C A⁻¹ B (A must be non-singular)."""
        return self.D - self.C @ np.linalg.solve(self.A, self.B)

    def response(self, s: np.ndarray | complex) -> np.ndarray:
        """G(s) = C (sI − A)⁻¹ B + D for each s; shape (len(s), n_out, n_in)."""
        s_arr = np.atleast_1d(np.asarray(s, dtype=complex))
        n = self.n_states
        out = np.empty((s_arr.size, self.C.shape[0], self.B.shape[1]), dtype=complex)
        for k, sk in enumerate(s_arr):
            out[k] = self.C @ np.linalg.solve(sk * np.eye(n) - self.A, self.B) + self.D
        return out

    def frequency_response(self, freq_hz: np.ndarray) -> np.ndarray:
        """G(j 2π f) for each frequency [Hz]; shape (len(f), n_out, n_in)."""
        return self.response(2j * np.pi * np.asarray(freq_hz, dtype=float))


def _index(names: tuple[str, ...], name: str, what: str) -> int:
    try:
        return names.index(name)
    except ValueError:
        raise KeyError(f"unknown {what} {name!r}; known: {', '.join(names)}") from None


@dataclass(frozen=True)
class DiscreteModel:
    """x[k+1] = Phi x[k] + Gamma u[k], y[k] = C x[k] + D u[k], sample time Ts."""

    Phi: np.ndarray
    Gamma: np.ndarray
    C: np.ndarray
    D: np.ndarray
    Ts: float
    inputs: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ()
    states: tuple[str, ...] = ()

    def response(self, freq_hz: np.ndarray) -> np.ndarray:
        """G_d(e^{jωTs}) for each frequency [Hz]; shape (len(f), n_out, n_in)."""
        z = np.exp(2j * np.pi * np.atleast_1d(np.asarray(freq_hz, dtype=float)) * self.Ts)
        n = self.Phi.shape[0]
        out = np.empty((z.size, self.C.shape[0], self.Gamma.shape[1]), dtype=complex)
        for k, zk in enumerate(z):
            out[k] = self.C @ np.linalg.solve(zk * np.eye(n) - self.Phi, self.Gamma) + self.D
        return out


def zoh_matrices(A: np.ndarray, B: np.ndarray, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation.

    ``expm([[A, B], [0, 0]]·Ts) = [[Phi, Gamma], [0, I]]``, i.e. Phi = e^{A Ts},
    Gamma = ∫₀^Ts e^{A τ} dτ · B, exact for inputs held constant over the tick.
    """
    n, m = B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = A
    block[:n, n:] = B
    E = scipy.linalg.expm(block * Ts)
    return E[:n, :n].copy(), E[:n, n:].copy()


def discretise(model: LinearModel, Ts: float) -> DiscreteModel:
    """ZOH-discretise ``model`` at sample time ``Ts`` [s] (see :func:`zoh_matrices`)."""
    Phi, Gamma = zoh_matrices(model.A, model.B, Ts)
    return DiscreteModel(Phi, Gamma, model.C.copy(), model.D.copy(), Ts,
                         model.inputs, model.outputs, model.states)


def tf_model(num: list[float] | np.ndarray, den: list[float] | np.ndarray,
             input: str = "u", output: str = "y") -> LinearModel:
    """State-space realisation of a proper SISO transfer function num(s)/den(s)."""
    num = np.atleast_1d(np.asarray(num, dtype=float))
    den = np.atleast_1d(np.asarray(den, dtype=float))
    if num.size > den.size:
        raise ValueError(f"transfer function is improper (numerator degree {num.size - 1} > "
                         f"denominator degree {den.size - 1}); add poles first")
    A, B, C, D = scipy.signal.tf2ss(num, den)
    n = A.shape[0]
    return LinearModel(A, B, C, D, (input,), (output,), tuple(f"{output}_x{i}" for i in range(n)))


def tf_response(num: np.ndarray | list[float], den: np.ndarray | list[float],
                freq_hz: np.ndarray) -> np.ndarray:
    """num(jω)/den(jω) at the given frequencies [Hz]."""
    s = 2j * np.pi * np.asarray(freq_hz, dtype=float)
    return np.polyval(num, s) / np.polyval(den, s)


def hankel_singular_values(model: LinearModel) -> np.ndarray:
    """Hankel singular values (largest first) of a stable model (python-control ``hsvd``)."""
    import control
    return np.asarray(control.hsvd(control.ss(model.A, model.B, model.C, model.D)))


def balanced_truncation(model: LinearModel, order: int) -> LinearModel:
    """Balanced truncation of a stable model to ``order`` states (python-control ``balred``,
    slycot's AB09AD), matching DC gain is not enforced (method 'truncate')."""
    import control
    reduced = control.balred(control.ss(model.A, model.B, model.C, model.D), order, method="truncate")
    return LinearModel(np.asarray(reduced.A), np.asarray(reduced.B), np.asarray(reduced.C),
                       np.asarray(reduced.D), model.inputs, model.outputs,
                       tuple(f"balanced_{i}" for i in range(order)))
