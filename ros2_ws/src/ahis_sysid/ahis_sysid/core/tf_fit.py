"""Continuous-time transfer functions fitted to FRF points (RIG.md §10).

Model (s in rad/s), n poles and m zeros, denominator monic:

    Ĝ(s) = B(s)/A(s) = (b_m s^m + … + b_0) / (s^n + a_{n-1} s^{n-1} + … + a_0),

d = n + m + 1 free coefficients. The fit minimises the (optionally weighted)
complex error Σ w_i |G_i − Ĝ(jω_i)|² over the N_f points, in three stages:

1. **Levy** linearisation: min Σ w_i |B(jω_i) − G_i A(jω_i)|² (linear least squares),
2. **Sanathanan–Koerner** iterations: the same, divided by |A_prev(jω_i)|², which
   converges towards the true (output-error) weighting,
3. **nonlinear least squares** (scipy.optimize.least_squares) on the complex error,
   real and imaginary parts stacked, with an analytic Jacobian.

All stages work in the scaled variable x = s/ω_s (ω_s the geometric mean of the
band's ends), so the polynomial coefficients are O(1) and the normal equations
are well conditioned; the result is mapped back to s in rad/s.

**Stability** (``enforce_stability=True``): the denominator is parametrised as
a product of quadratic factors x² + p₁x + p₀ (and one x + q when n is odd) with
bounds p₁, p₀, q ≥ 0 — exactly the closed left half-plane, by Routh–Hurwitz for
each factor. The constrained NLS starts from the unconstrained optimum and the
SK estimate with their unstable poles reflected into the left half-plane, and
the best of those runs is kept. A coefficient that ends on its bound is a pole
on the imaginary axis (e.g. an integrator): "marginally stable"; ``stable``
in the result means no pole in the open right half-plane. The unconstrained
optimum is always computed and reported next to the constrained one.

**Statistics** exactly as RIG.md §10 defines them (unweighted, on the complex
response), with N = 2·N_f (real and imaginary parts):

    MSE = Σ|G − Ĝ|² / N_f,
    FPE = MSE·(1 + d/N)/(1 − d/N),
    fit % = 100·(1 − ‖G − Ĝ‖/‖G‖),
    AIC = N·ln(Σ|G − Ĝ|²_w / N) + 2d   (Gaussian likelihood up to a constant).

With per-point weights w_i the weighted fit % is 100·(1 − ‖√w(G − Ĝ)‖/‖√w G‖)
(reported next to the unweighted one, which stays the research-comparable
figure). When the table carries each point's standard deviation σ_i (complex,
:meth:`FrfTable.sigma_complex`), χ² = Σ 2|G_i − Ĝ_i|²/σ_i² (each of the real and
imaginary parts has variance σ_i²/2) with N − d degrees of freedom, and its
p-value P(χ²_{N−d} ≥ χ²): how consistent the residuals are with the measured
uncertainty.

**Starts.** ``starts`` > 1 adds starting points to the SK estimate: poles
spread over the measured band (seeded, so a fit is reproducible), numerator by
linear least squares for those poles; each start runs the unconstrained and,
when it ends unstable, the constrained NLS, and the best stable end wins. A
local minimum found from one start is then not mistaken for the order's best fit.

**Order selection** (:func:`select_order`, ``--orders auto``): every candidate
(n, m) is fitted; a candidate is *rejected* when (:func:`assess`)

- a pole is in the open right half-plane beyond the tolerance,
- a complex pole pair lies on the jω axis within a tolerance (damping ratio
  ζ < ``JW_AXIS_DAMPING``; this is also what an active damping bound gives),
- more than one pole sits at the origin (one real pole at s ≈ 0 is an
  integrator, accepted and marked: speed → displacement channels integrate,
  RIG.md §8 u̇ → u),
- a pole and a zero nearly cancel (|p − z| ≤ ``CANCELLATION_TOLERANCE``·|p|),
- a pole lies beyond ``OUT_OF_BAND_FACTOR``·ω_max (a degenerate fit that acts
  as a lower order).

Among the accepted ones, sorted by d = n + m + 1 (then n, then the criterion), the
chosen one is the first whose χ² p-value is ≥ ``CHI2_SIGNIFICANCE`` when the
table has uncertainty (the residuals are consistent with the measured noise);
without uncertainty (or when no candidate passes) the first whose FPE is within
``FPE_MARGIN`` (relative) of the best accepted FPE, or whose AIC is within
``AIC_MARGIN`` of the best AIC (``criterion='aic'``).

Coefficient standard errors: cov(θ) = σ̂²·(JᵀJ)⁻¹ with J the Jacobian of the
stacked weighted residual with respect to the polynomial coefficients
(a_0 … a_{n−1}, b_0 … b_m) at the optimum and σ̂² = ‖r‖²/(N − d).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np
from scipy.optimize import least_squares

from ahis_plant_sim.core.lti import TransferFunction, num_den, transfer_function
from ahis_sysid.core.errors import FitError
from ahis_sysid.core.frf import FrfTable

SK_ITERATIONS = 30
SK_TOLERANCE = 1e-10
STABILITY_TOLERANCE = 1e-9
"""A pole with Re(p) ≤ this·ω_s counts as not in the open right half-plane."""
JW_AXIS_DAMPING = 0.005
"""A complex pole pair with damping ratio below this counts as on the jω axis (the rig's
lightly damped roll mode has ζ ≈ 0.05, RIG.md §8; ζ < 0.5 % is what an overfit or an active
damping bound gives)."""
ORIGIN_TOLERANCE = 1e-6
"""A pole with |p| ≤ this·ω_s counts as at the origin (an integrator)."""
CANCELLATION_TOLERANCE = 0.05
"""A pole and a zero closer than this fraction of |p| nearly cancel."""
OUT_OF_BAND_FACTOR = 100.0
"""A pole beyond this multiple of the highest measured frequency is not resolved by the data."""
CHI2_SIGNIFICANCE = 0.001
"""The χ² test passes when P(χ²_{N−d} ≥ χ²) ≥ this (residuals consistent with the uncertainty).
Lower than the textbook 0.01–0.05 because each σ_i is itself estimated from ≈ 20–50 degrees of
freedom (frf.py): each term 2|e_i|²/σ̂_i² is then 2·F(2, ν)-distributed — about 10–20 % larger on
average than χ²₂ and heavier-tailed (measured on sensor-chain records: mean 2.3 instead of 2)."""
FPE_MARGIN = 0.05
"""Without uncertainty: the lowest order whose FPE is within 5 % of the best is chosen."""
AIC_MARGIN = 2.0
"""Without uncertainty, criterion 'aic': the lowest order within ΔAIC ≤ 2 of the best
(models within 2 have comparable support)."""
DEFAULT_STARTS = 3
"""Starting points per candidate order in :func:`select_order` (SK, the candidate with one zero
fewer, poles spread over the band)."""


@dataclass
class FitStatistics:
    """RIG.md §10 statistics of a fit (unweighted, complex response, N = 2·N_f)."""

    n_points: int
    n_parameters: int
    mse: float
    fpe: float
    fit_percent: float
    aic: float
    weighted_fit_percent: Optional[float] = None
    chi2: Optional[float] = None            # Σ 2|G − Ĝ|²/σ² (module docstring), None without σ
    chi2_dof: Optional[int] = None
    chi2_p: Optional[float] = None

    @property
    def chi2_per_dof(self) -> Optional[float]:
        return None if self.chi2 is None or not self.chi2_dof else self.chi2 / self.chi2_dof


@dataclass
class FitResult:
    """A fitted model, its statistics and uncertainty."""

    model: TransferFunction
    n_poles: int
    n_zeros: int
    statistics: FitStatistics
    num_std: np.ndarray
    den_std: np.ndarray          # std of den[1:] (den[0] = 1 is fixed)
    stable: bool
    marginal: bool               # a pole on the imaginary axis (a stability bound active)
    enforce_stability: bool
    weighted: bool
    frequency_scale_rad_s: float
    unconstrained: Optional["FitResult"] = None
    notes: list[str] = field(default_factory=list)
    rejected: list[str] = field(default_factory=list)   # why order selection rejected it (assess)
    integrator: bool = False                             # one real pole at the origin

    @property
    def num(self) -> np.ndarray:
        """Numerator coefficients b_m … b_0 of :attr:`model` (highest power first)."""
        return num_den(self.model)[0]

    @property
    def den(self) -> np.ndarray:
        """Denominator coefficients 1, a_{n−1} … a_0 of :attr:`model` (highest power first)."""
        return num_den(self.model)[1]

    @property
    def poles(self) -> np.ndarray:
        """Poles of :attr:`model` [rad/s]: the roots of :attr:`den` (python-control's ``poles()``
        forms a common denominator first, 8× slower for the same SISO roots)."""
        return np.roots(self.den)

    @property
    def max_pole_real_part(self) -> float:
        return float(np.max(self.poles.real)) if self.n_poles else float("-inf")

    def as_dict(self) -> dict:
        """Plain-data summary (the `fit --json` keys plus the rest).

        Returns
        -------
        dict
            Coefficients (highest power first, s in rad/s), statistics, standard errors, poles as
            [re, im] [rad/s], flags, and an ``unconstrained`` summary when there is one.
        """
        s = self.statistics
        out = {
            "num": [float(v) for v in self.num],
            "den": [float(v) for v in self.den],
            "fit_percent": s.fit_percent, "mse": s.mse, "fpe": s.fpe, "aic": s.aic,
            "stable": self.stable, "marginally_stable": self.marginal,
            "n_poles": self.n_poles, "n_zeros": self.n_zeros,
            "n_points": s.n_points, "n_parameters": s.n_parameters,
            "num_std": [float(v) for v in self.num_std],
            "den_std": [0.0] + [float(v) for v in self.den_std],
            "poles": [[float(p.real), float(p.imag)] for p in self.poles],
            "weighted": self.weighted, "stability_enforced": self.enforce_stability,
            "weighted_fit_percent": s.weighted_fit_percent,
            "chi2": s.chi2, "chi2_dof": s.chi2_dof, "chi2_per_dof": s.chi2_per_dof, "chi2_p": s.chi2_p,
            "integrator": self.integrator,
        }
        if self.unconstrained is not None:
            u = self.unconstrained
            out["unconstrained"] = {
                "num": [float(v) for v in u.num], "den": [float(v) for v in u.den],
                "fit_percent": u.statistics.fit_percent, "mse": u.statistics.mse, "fpe": u.statistics.fpe,
                "stable": u.stable, "poles": [[float(p.real), float(p.imag)] for p in u.poles],
            }
        return out


# ---------------------------------------------------------------- statistics

def fit_statistics(measured: np.ndarray, fitted: np.ndarray, n_parameters: int,
                   weights: Optional[np.ndarray] = None,
                   sigma: Optional[np.ndarray] = None) -> FitStatistics:
    """MSE, FPE, fit % (RIG.md §10), AIC, weighted fit % and χ² of a fitted response.

    Parameters
    ----------
    measured : numpy.ndarray
        (N_f,) measured complex response G_i (output unit per input unit).
    fitted : numpy.ndarray
        (N_f,) the model's response Ĝ(jω_i).
    n_parameters : int
        d, the model's free coefficients (FPE, AIC, χ² degrees of freedom N − d).
    weights : numpy.ndarray, optional
        (N_f,) the fit's weights (weighted fit %, AIC on the weighted SSE), or None.
    sigma : numpy.ndarray, optional
        (N_f,) each point's complex standard deviation σ_i (output unit per input
        unit) for the χ² (module docstring), or None; ignored unless all are finite and > 0.

    Returns
    -------
    FitStatistics
        FPE is inf when d ≥ N; χ² fields are None without a usable ``sigma``.
    """
    measured = np.asarray(measured, dtype=complex)
    err = measured - np.asarray(fitted, dtype=complex)
    n_f = measured.size
    n = 2 * n_f
    d = n_parameters
    mse = float(np.sum(np.abs(err) ** 2) / n_f)
    fpe = mse * (1 + d / n) / (1 - d / n) if d < n else float("inf")
    fit = 100.0 * (1.0 - np.linalg.norm(err) / np.linalg.norm(measured))
    w = np.ones(n_f) if weights is None else np.asarray(weights, dtype=float)
    weighted_sse = float(np.sum(w * np.abs(err) ** 2))
    aic = n * math.log(max(weighted_sse, 1e-300) / n) + 2 * d
    wfit = None
    if weights is not None:
        wfit = float(100.0 * (1.0 - math.sqrt(weighted_sse / float(np.sum(w * np.abs(measured) ** 2)))))
    chi2 = chi2_p = dof = None
    if sigma is not None:
        sig = np.asarray(sigma, dtype=float)
        if sig.shape == measured.shape and np.all(sig > 0) and np.all(np.isfinite(sig)):
            from scipy.stats import chi2 as _chi2
            chi2 = float(np.sum(2.0 * np.abs(err) ** 2 / sig ** 2))
            dof = n - d
            chi2_p = float(_chi2.sf(chi2, dof)) if dof > 0 else None
    return FitStatistics(n_f, d, mse, float(fpe), float(fit), float(aic), wfit, chi2, dof, chi2_p)


# ---------------------------------------------------------------- helpers (scaled variable x = s/ω_s)

def _powers(x: np.ndarray, degree: int) -> np.ndarray:
    """Columns x^0 … x^degree."""
    return x[:, None] ** np.arange(degree + 1)[None, :]


def _eval(alpha: np.ndarray, beta: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = alpha.size
    A = _powers(x, n) @ np.concatenate([alpha, [1.0]])
    B = _powers(x, beta.size - 1) @ beta
    return A, B


def _levy_sk(x: np.ndarray, G: np.ndarray, sqrt_w: np.ndarray, n: int, m: int,
             iterations: int) -> tuple[np.ndarray, np.ndarray]:
    """Levy then Sanathanan–Koerner: α (n), β (m+1) in the scaled variable."""
    Xn = _powers(x, n)
    Xm = _powers(x, m)
    extra = np.ones_like(sqrt_w)
    alpha = beta = None
    prev = None
    for _ in range(iterations + 1):
        wk = sqrt_w * extra
        # B(x) − G·(A(x) − x^n) = G·x^n  in the unknowns β, α
        M = np.hstack([-(G[:, None] * Xn[:, :n]), Xm]) * wk[:, None]
        rhs = G * Xn[:, n] * wk
        Mr = np.vstack([M.real, M.imag])
        rr = np.concatenate([rhs.real, rhs.imag])
        col = np.linalg.norm(Mr, axis=0)
        col[col == 0] = 1.0
        theta, *_ = np.linalg.lstsq(Mr / col, rr, rcond=None)
        theta = theta / col
        alpha, beta = theta[:n], theta[n:]
        A, _ = _eval(alpha, beta, x)
        if np.any(A == 0):
            break
        extra = 1.0 / np.abs(A)
        if prev is not None and np.linalg.norm(theta - prev) <= SK_TOLERANCE * (1 + np.linalg.norm(theta)):
            break
        prev = theta
    return alpha, beta


def _residual_unconstrained(theta, x, G, sqrt_w, n):
    A, B = _eval(theta[:n], theta[n:], x)
    e = sqrt_w * (B / A - G)
    return np.concatenate([e.real, e.imag])


def _jacobian_unconstrained(theta, x, G, sqrt_w, n):
    m = theta.size - n - 1
    A, B = _eval(theta[:n], theta[n:], x)
    Ghat = B / A
    J = np.hstack([-(Ghat / A)[:, None] * _powers(x, n)[:, :n], (1.0 / A)[:, None] * _powers(x, m)])
    J = J * sqrt_w[:, None]
    return np.vstack([J.real, J.imag])


def _factor_layout(n: int) -> tuple[int, bool]:
    return n // 2, bool(n % 2)


def _den_from_factors(p: np.ndarray, n: int) -> tuple[np.ndarray, list[np.ndarray]]:
    """Monic denominator (highest first) from factor parameters; also each factor."""
    n_quad, has_lin = _factor_layout(n)
    factors = [np.array([1.0, p[2 * i], p[2 * i + 1]]) for i in range(n_quad)]
    if has_lin:
        factors.append(np.array([1.0, p[2 * n_quad]]))
    den = np.array([1.0])
    for f in factors:
        den = np.convolve(den, f)   # np.polymul's poly1d round trip costs more than the fit step
    return den, factors


def _residual_factored(q, x, G, sqrt_w, n):
    den, _ = _den_from_factors(q[:n], n)
    A = np.polyval(den, x)
    B = np.polyval(q[n:][::-1], x)
    e = sqrt_w * (B / A - G)
    return np.concatenate([e.real, e.imag])


def _jacobian_factored(q, x, G, sqrt_w, n):
    m = q.size - n - 1
    den, factors = _den_from_factors(q[:n], n)
    A = np.polyval(den, x)
    Ghat = np.polyval(q[n:][::-1], x) / A
    cols = []
    n_quad, has_lin = _factor_layout(n)
    for i in range(n_quad):
        f = np.polyval(factors[i], x)
        cols += [-Ghat * x / f, -Ghat / f]           # d/dp1, d/dp0 of x² + p1 x + p0
    if has_lin:
        cols.append(-Ghat / np.polyval(factors[-1], x))
    J = np.hstack([np.column_stack(cols) if cols else np.zeros((x.size, 0)),
                   (1.0 / A)[:, None] * _powers(x, m)]) * sqrt_w[:, None]
    return np.vstack([J.real, J.imag])


def _factors_from_poles(poles: np.ndarray, n: int) -> np.ndarray:
    """Factor parameters of a stable denominator with these poles (unstable ones reflected)."""
    poles = np.where(poles.real > 0, -poles.real + 1j * poles.imag, poles)
    cplx = sorted([p for p in poles if p.imag > 1e-12 * max(1.0, abs(p))], key=lambda p: abs(p))
    real = sorted([p.real for p in poles if abs(p.imag) <= 1e-12 * max(1.0, abs(p))])
    params: list[float] = []
    for p in cplx:
        params += [max(-2 * p.real, 0.0), abs(p) ** 2]
    while len(real) >= 2 and len(params) < 2 * (n // 2):
        a, b = real.pop(0), real.pop(0)
        params += [max(-(a + b), 0.0), max(a * b, 0.0)]
    if n % 2:
        params.append(max(-real.pop(0), 0.0) if real else 1.0)
    params = params[:n]
    while len(params) < n:
        params.append(1.0)
    return np.array(params)


def _unscale(alpha: np.ndarray, beta: np.ndarray, ws: float) -> TransferFunction:
    """Map x-polynomials back to s = ws·x: a_k = α_k ws^(n−k), b_k = β_k ws^(n−k)."""
    n = alpha.size
    a = alpha * ws ** (n - np.arange(n))
    b = beta * ws ** (n - np.arange(beta.size))
    return transfer_function(b[::-1], np.concatenate([[1.0], a[::-1]]))


def _coefficient_std(model: TransferFunction, omega: np.ndarray, G: np.ndarray, sqrt_w: np.ndarray,
                     n: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Standard errors of (b_m…b_0) and (a_{n−1}…a_0) from the Jacobian at the optimum."""
    s = 1j * omega
    num, den = num_den(model)
    A = np.polyval(den, s)
    Ghat = np.polyval(num, s) / A
    J = np.hstack([-(Ghat / A)[:, None] * _powers(s, n)[:, :n], (1.0 / A)[:, None] * _powers(s, m)])
    J = J * sqrt_w[:, None]
    Jr = np.vstack([J.real, J.imag])
    r = np.concatenate([(sqrt_w * (Ghat - G)).real, (sqrt_w * (Ghat - G)).imag])
    dof = r.size - Jr.shape[1]
    sigma2 = float(r @ r) / dof if dof > 0 else float("nan")
    col = np.linalg.norm(Jr, axis=0)
    col[col == 0] = 1.0
    Js = Jr / col
    cov = np.linalg.pinv(Js.T @ Js) / np.outer(col, col) * sigma2
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    a_std, b_std = std[:n], std[n:]
    return b_std[::-1], a_std[::-1]


# ---------------------------------------------------------------- public API

WEIGHT_MODES = ("auto", "std", "none")


def point_weights(table: FrfTable, mode: str = "auto") -> Optional[np.ndarray]:
    """Least-squares weights of an FRF table's points for :func:`fit_transfer_function`.

    Parameters
    ----------
    table : FrfTable
        The measured points; per-point standard deviations (``std_magnitude_db``,
        ``std_phase_deg``) give each point's complex σ.
    mode : {"auto", "std", "none"}
        ``auto``: 1/σ² when the table has σ, else unweighted; ``std``: 1/σ², and FitError when
        the table has no σ; ``none``: unweighted.

    Returns
    -------
    numpy.ndarray or None
        One weight per point (σ floored at 1e-3 of its median, so one near-exact point cannot
        take the whole fit), or None for unweighted.
    """
    if mode not in WEIGHT_MODES:
        raise FitError(f"weights must be one of {', '.join(WEIGHT_MODES)}, not {mode!r}")
    if mode == "none":
        return None
    sigma = table.sigma_complex()
    if sigma is None:
        if mode == "std":
            raise FitError("--weights std needs per-point std columns (std_magnitude_db, std_phase_deg)")
        return None
    floor = max(float(np.median(sigma)) * 1e-3, 1e-300)
    return 1.0 / np.maximum(sigma, floor) ** 2


def fit_transfer_function(table: FrfTable, n_poles: int, n_zeros: int, *,
                          weights: Optional[np.ndarray] = None,
                          enforce_stability: bool = True,
                          sk_iterations: int = SK_ITERATIONS,
                          starts: int = 1, seed: int = 0,
                          start_models: Sequence[TransferFunction] = ()) -> FitResult:
    """Fit Ĝ(s) = B(s)/A(s) with ``n_poles`` poles and ``n_zeros`` zeros to an FRF table.

    Parameters
    ----------
    table : FrfTable
        FRF points (frequencies in Hz, complex response); its std columns, when
        present, give the χ² statistics (they weight the fit only through ``weights``).
    n_poles : int
        n ≥ 0; d = n + m + 1 must be < N = 2·N_f.
    n_zeros : int
        m ≥ 0.
    weights : numpy.ndarray, optional
        (N_f,) per-point weights w_i ≥ 0 on |G_i − Ĝ_i|² (e.g. 1/σ_i²); None = unweighted.
    enforce_stability : bool
        Constrain the poles to the closed left half-plane (module docstring).
    sk_iterations : int
        Maximum Sanathanan–Koerner iterations after the Levy step.
    starts : int
        Starting points (1: the SK estimate only; more: module docstring, "Starts").
    seed : int
        Seed of the extra starting points.
    start_models : sequence of TransferFunction
        Further starting points (e.g. the fit of a lower order: its coefficients
        padded with zeros), used when ``starts`` > 1.

    Returns
    -------
    FitResult
        The constrained fit when ``enforce_stability``; its ``unconstrained``
        holds the unconstrained optimum.

    Raises
    ------
    FitError for negative orders, more parameters than data, non-finite data or bad weights.
    """
    if int(n_poles) != n_poles or int(n_zeros) != n_zeros or n_poles < 0 or n_zeros < 0:
        raise FitError(f"orders must be whole numbers ≥ 0 (poles={n_poles}, zeros={n_zeros})")
    if int(starts) != starts or starts < 1:
        raise FitError(f"starts must be a whole number ≥ 1, not {starts!r}")
    n, m = int(n_poles), int(n_zeros)
    omega = table.omega_rad_s
    G = table.response
    d = n + m + 1
    N = 2 * G.size
    if d >= N:
        raise FitError(f"{n} poles and {m} zeros need {d} coefficients but {G.size} FRF points give only "
                       f"{N} real values (need more than {d} real values: add points or lower the orders)")
    if not (np.all(np.isfinite(omega)) and np.all(np.isfinite(G))):
        raise FitError("the FRF table has non-finite frequencies or responses")
    if np.any(omega <= 0):
        raise FitError("FRF frequencies must be > 0 (DC is excluded from the excitation bins)")
    if weights is None:
        w = np.ones(G.size)
    else:
        w = np.asarray(weights, dtype=float)
        if w.shape != G.shape or not np.all(np.isfinite(w)) or np.any(w < 0) or not np.any(w > 0):
            raise FitError(f"weights must be {G.size} finite values ≥ 0, not all zero")
    sqrt_w = np.sqrt(w / w.max())
    ws = float(math.sqrt(omega.min() * omega.max()))
    x = 1j * omega / ws
    sse = (lambda theta: float(np.sum(_residual_unconstrained(theta, x, G, sqrt_w, n) ** 2)))

    alpha0, beta0 = _levy_sk(x, G, sqrt_w, n, m, sk_iterations)
    initial = [np.concatenate([alpha0, beta0])]
    if starts > 1 and n > 0:
        nested = [_scaled_start(tf, ws, n, m) for tf in start_models]
        initial += [t for t in nested if t is not None][:starts - 1]
        rng = np.random.default_rng(seed)
        initial += [_spread_start(x, G, sqrt_w, n, m, rng) for _ in range(starts - len(initial))]
    # unconstrained LM from every start; the best is the reported unconstrained optimum
    # one fit: converge tightly; order selection (several starts): a budget per start, since a
    # degenerate candidate (a pole running off to infinity) otherwise iterates for thousands of steps
    tol, lm_budget, trf_budget = (1e-14, 2000, 5000) if starts == 1 else (1e-10, 60, 60)
    ends = []
    for theta0 in initial:
        sol = least_squares(_residual_unconstrained, theta0, jac=_jacobian_unconstrained,
                            args=(x, G, sqrt_w, n), method="lm", xtol=tol, ftol=tol, gtol=tol,
                            max_nfev=lm_budget * (d + 1))
        ends.append((sol.x if 2 * sol.cost <= sse(theta0) else theta0, theta0))
    theta_u = min((e for e, _ in ends), key=sse)
    unconstrained = _result(_unscale(theta_u[:n], theta_u[n:], ws), table, w, sqrt_w, n, m, ws,
                            enforce_stability=False, weighted=weights is not None)
    if not enforce_stability or n == 0:
        return unconstrained
    stable_tol = -STABILITY_TOLERANCE * ws
    if _poles_stable(theta_u[:n], stable_tol / ws):
        unconstrained.enforce_stability = True
        unconstrained.unconstrained = None
        unconstrained.notes.append("the unconstrained optimum is stable: the stability constraint is inactive")
        return unconstrained

    lower = np.concatenate([np.zeros(n), np.full(m + 1, -np.inf)])
    # several starts: the constrained NLS from the two best unstable ends only (the budget)
    is_stable = [_poles_stable(e[:n], stable_tol / ws) for e, _ in ends]
    unstable = sorted((k for k in range(len(ends)) if not is_stable[k]), key=lambda k: sse(ends[k][0]))
    constrain = unstable if starts == 1 else unstable[:2]
    best_q, best_cost, best_free, best_theta = None, math.inf, False, None
    for k, (end, theta0) in enumerate(ends):
        if is_stable[k]:
            if sse(end) < best_cost:    # a stable end of an unconstrained run
                best_cost, best_free, best_theta = sse(end), True, end
            continue
        if k not in constrain:
            continue
        # one start: from its end and from its SK estimate (both reflected); several: from the end
        for alpha, beta in ((end[:n], end[n:]), (theta0[:n], theta0[n:]))[:2 if starts == 1 else 1]:
            p0 = _factors_from_poles(np.roots(np.concatenate([[1.0], alpha[::-1]])), n)
            q0 = np.concatenate([np.maximum(p0, 1e-9), beta])
            sol = least_squares(_residual_factored, q0, jac=_jacobian_factored, args=(x, G, sqrt_w, n),
                                bounds=(lower, np.full(n + m + 1, np.inf)), method="trf",
                                xtol=tol / 10, ftol=tol / 10, gtol=tol / 10, max_nfev=trf_budget * (d + 1))
            if 2 * sol.cost < best_cost:
                best_q, best_cost, best_free = sol.x, 2 * sol.cost, False
    if best_free:
        result = _result(_unscale(best_theta[:n], best_theta[n:], ws), table, w, sqrt_w, n, m, ws,
                         enforce_stability=True, weighted=weights is not None)
        result.unconstrained = unconstrained
        result.notes.append(f"the unconstrained optimum is unstable (max Re(p) = "
                            f"{unconstrained.max_pole_real_part:.4g} rad/s); the best stable end of "
                            f"{len(initial)} starts is kept")
        return result
    den_x, _ = _den_from_factors(best_q[:n], n)
    alpha = den_x[1:][::-1]
    result = _result(_unscale(alpha, best_q[n:], ws), table, w, sqrt_w, n, m, ws,
                     enforce_stability=True, weighted=weights is not None)
    active = best_q[:n] <= 1e-9 * max(1.0, float(np.max(np.abs(best_q[:n]))))
    if np.any(active):
        result.marginal = True
        result.notes.append("a stability bound is active: a pole sits on the imaginary axis "
                            "(the best stable fit is marginally stable); the standard error of the "
                            "coefficient at its bound is the unconstrained one")
    result.notes.append(f"the unconstrained optimum is unstable (max Re(p) = "
                            f"{unconstrained.max_pole_real_part:.4g} rad/s); stability was enforced")
    result.unconstrained = unconstrained
    return result


def _poles_stable(alpha: np.ndarray, tol_x: float) -> bool:
    """No root of x^n + α_{n−1}x^{n−1} + … + α_0 with Re > −tol_x (tol_x < 0 allows that much)."""
    if alpha.size == 0:
        return True
    roots = np.roots(np.concatenate([[1.0], alpha[::-1]]))
    return bool(np.all(roots.real <= -tol_x))


def _scaled_start(tf: TransferFunction, ws: float, n: int, m: int) -> Optional[np.ndarray]:
    """(α, β) in the scaled variable of a model with n poles and ≤ m zeros, β padded with zeros.

    The fit of (n, m − 1) is then a start of (n, m) with exactly its response, so adding a
    zero never ends worse than not adding it. Other models: None.
    """
    num, den = num_den(tf)
    if len(den) - 1 != n or len(num) - 1 > m or den[0] != 1.0:
        return None
    alpha = den[::-1][:n] / ws ** (n - np.arange(n))
    beta = np.zeros(m + 1)
    beta[:num.size] = num[::-1] / ws ** (n - np.arange(num.size))
    return np.concatenate([alpha, beta])


def _spread_start(x: np.ndarray, G: np.ndarray, sqrt_w: np.ndarray, n: int, m: int,
                  rng: np.random.Generator) -> np.ndarray:
    """A starting point: n stable poles spread over the band (scaled), numerator by linear LS."""
    lo, hi = float(np.abs(x).min()), float(np.abs(x).max())
    poles: list[complex] = []
    for _ in range(n // 2):
        r = math.exp(rng.uniform(math.log(lo / 2), math.log(hi * 2)))
        zeta = rng.uniform(0.05, 0.7)
        p = r * complex(-zeta, math.sqrt(1 - zeta ** 2))
        poles += [p, p.conjugate()]
    if n % 2:
        poles.append(-math.exp(rng.uniform(math.log(lo / 2), math.log(hi * 2))))
    den = np.real(np.poly(poles))                  # highest first, monic
    alpha = den[1:][::-1]
    A = np.polyval(den, x)
    M = (_powers(x, m) / A[:, None]) * sqrt_w[:, None]
    rhs = G * sqrt_w
    beta, *_ = np.linalg.lstsq(np.vstack([M.real, M.imag]), np.concatenate([rhs.real, rhs.imag]), rcond=None)
    return np.concatenate([alpha, beta])


def _result(model: TransferFunction, table: FrfTable, w: np.ndarray, sqrt_w: np.ndarray, n: int, m: int,
            ws: float, *, enforce_stability: bool, weighted: bool) -> FitResult:
    omega = table.omega_rad_s
    Ghat = model(1j * omega)
    stats = fit_statistics(table.response, Ghat, n + m + 1, w if weighted else None, table.sigma_complex())
    num_std, den_std = _coefficient_std(model, omega, table.response, sqrt_w, n, m)
    poles = np.roots(num_den(model)[1])
    stable = bool(np.all(poles.real <= STABILITY_TOLERANCE * ws))   # none in the open right half-plane
    marginal = stable and n > 0 and bool(np.any(np.abs(poles.real) <= STABILITY_TOLERANCE * ws))
    return FitResult(model, n, m, stats, num_std, den_std, stable, marginal, enforce_stability, weighted, ws)


def assess(fit: FitResult, table: FrfTable) -> list[str]:
    """Why order selection would reject this fit (empty: accepted); sets ``fit.integrator``.

    The tests of the module docstring ("Order selection"), tolerances as its constants.

    Parameters
    ----------
    fit : FitResult
        The candidate; its ``integrator`` flag is set (exactly one pole at the origin).
    table : FrfTable
        The points it was fitted to (their highest frequency bounds the poles).

    Returns
    -------
    list of str
        The reasons for rejection; empty when the fit is accepted (or has no poles).
    """
    reasons: list[str] = []
    if fit.n_poles == 0:
        return reasons
    poles = fit.poles
    ws = fit.frequency_scale_rad_s
    w_max = float(table.omega_rad_s.max())
    mag = np.abs(poles)
    at_origin = mag <= ORIGIN_TOLERANCE * ws
    if np.any(poles.real[~at_origin] > STABILITY_TOLERANCE * ws):
        reasons.append("unstable pole")
    cplx = (~at_origin) & (np.abs(poles.imag) > 1e-9 * np.maximum(mag, 1e-300))
    zeta = -poles.real[cplx] / mag[cplx]
    if np.any(zeta < JW_AXIS_DAMPING):
        reasons.append(f"pole pair on the jω axis (ζ = {float(zeta.min()):.2g} < {JW_AXIS_DAMPING:g})")
    elif fit.marginal and not np.any(at_origin):
        reasons.append("stability bound active")
    if int(np.count_nonzero(at_origin)) > 1:
        reasons.append(f"{int(np.count_nonzero(at_origin))} poles at the origin")
    fit.integrator = int(np.count_nonzero(at_origin)) == 1
    if np.any(mag > OUT_OF_BAND_FACTOR * w_max):
        reasons.append(f"pole beyond {OUT_OF_BAND_FACTOR:g}× the band ({float(mag.max()):.3g} rad/s)")
    if fit.n_zeros and np.any(fit.num != 0):
        zeros = np.roots(np.trim_zeros(fit.num, "f"))
        if zeros.size:
            gap = np.abs(poles[:, None] - zeros[None, :])
            rel = gap / np.maximum(mag[:, None], 1e-300)
            if np.any(rel <= CANCELLATION_TOLERANCE):
                k = np.unravel_index(int(np.argmin(rel)), rel.shape)
                reasons.append(f"near pole–zero cancellation (pole {poles[k[0]]:.3g}, zero {zeros[k[1]]:.3g})")
    return reasons


@dataclass
class OrderSelection:
    """Every candidate fitted (with its ``rejected`` reasons), the chosen one and the rule used."""

    candidates: list[FitResult]
    best: FitResult
    criterion: str
    rule: str = ""
    notes: list[str] = field(default_factory=list)

    def passes(self, c: FitResult) -> Optional[bool]:
        """Whether a candidate passes the χ² test (None without uncertainty).

        Parameters
        ----------
        c : FitResult
            A candidate.

        Returns
        -------
        bool or None
            p(χ²) ≥ ``CHI2_SIGNIFICANCE``, or None when the candidate has no χ² p-value.
        """
        p = c.statistics.chi2_p
        return None if p is None else p >= CHI2_SIGNIFICANCE


def select_order(table: FrfTable, poles: Sequence[int], zeros: Optional[Sequence[int]] = None, *,
                 criterion: str = "auto", weights: Optional[np.ndarray] = None,
                 enforce_stability: bool = True, proper: bool = False,
                 starts: int = DEFAULT_STARTS, extra_zeros: int = 2) -> OrderSelection:
    """Fit every candidate order and choose the lowest defensible one (module docstring).

    Candidates with more coefficients than the data supports are skipped.

    Parameters
    ----------
    table : FrfTable
        The FRF points.
    poles : sequence of int
        The pole counts n tried (e.g. range(1, 5)).
    zeros : sequence of int, optional
        The zero counts m tried for every n; default 0 … n + ``extra_zeros``
        (the research also fitted more zeros than poles).
    criterion : {'auto', 'chi2', 'fpe', 'aic'}
        'auto': χ² when the table has uncertainty, else FPE.
    weights : numpy.ndarray, optional
        (N_f,) per-point fit weights (e.g. 1/σ²), None unweighted.
    enforce_stability : bool
        Passed to :func:`fit_transfer_function` for every candidate.
    proper : bool
        Skip m > n.
    starts : int
        Starting points per candidate (:func:`fit_transfer_function`).
    extra_zeros : int
        With the default ``zeros``: how many more zeros than poles are tried.

    Returns
    -------
    OrderSelection
        Every candidate (with its ``rejected`` reasons), the chosen one, the criterion used and the rule.

    Raises
    ------
    FitError for an unknown criterion, 'chi2' without uncertainty, or no candidate that fits.
    """
    if criterion not in ("auto", "chi2", "fpe", "aic"):
        raise FitError(f"criterion must be auto, chi2, fpe or aic, not {criterion!r}")
    has_sigma = table.sigma_complex() is not None
    if criterion == "chi2" and not has_sigma:
        raise FitError("criterion chi2 needs per-point std columns (std_magnitude_db, std_phase_deg)")
    candidates: list[FitResult] = []
    for n in poles:
        m_range = zeros if zeros is not None else range(0, n + extra_zeros + 1)
        for m in m_range:
            if proper and m > n:
                continue
            if n + m + 1 >= 2 * len(table):
                continue
            previous = [c.model for c in candidates if c.n_poles == n and c.n_zeros == m - 1]
            fit = fit_transfer_function(table, n, m, weights=weights, enforce_stability=enforce_stability,
                                        starts=starts, seed=1000 * n + m, start_models=previous)
            fit.rejected = assess(fit, table)
            candidates.append(fit)
    if not candidates:
        raise FitError(f"no candidate order fits {len(table)} points (poles {list(poles)})")
    notes: list[str] = []
    accepted = [c for c in candidates if not c.rejected]
    if not accepted:
        notes.append("every candidate was rejected; chosen among all of them")
        accepted = candidates
    order = (lambda c: (c.statistics.n_parameters, c.n_poles))   # fewest coefficients, then fewest poles
    use_chi2 = has_sigma and criterion in ("auto", "chi2")
    if use_chi2:
        passing = [c for c in accepted if c.statistics.chi2_p is not None
                   and c.statistics.chi2_p >= CHI2_SIGNIFICANCE]
        if passing:
            best = min(passing, key=lambda c: (order(c), c.statistics.chi2))
            rule = (f"lowest order (fewest coefficients, then fewest poles, then smallest χ²) not rejected "
                    f"whose weighted residuals pass the χ² test against the measured uncertainty "
                    f"(p ≥ {CHI2_SIGNIFICANCE:g})")
            return OrderSelection(candidates, best, "chi2", rule, notes)
        worst = min(c.statistics.chi2_per_dof for c in accepted if c.statistics.chi2_per_dof is not None)
        notes.append(f"no candidate passes the χ² test (smallest χ²/dof {worst:.3g}): the measured uncertainty "
                     "understates the error or no candidate's structure fits; chosen by AIC instead")
        criterion = "aic"
    if criterion in ("auto", "fpe"):
        best_fpe = min(c.statistics.fpe for c in accepted)
        within = [c for c in accepted if c.statistics.fpe <= (1 + FPE_MARGIN) * best_fpe]
        best = min(within, key=lambda c: (order(c), c.statistics.fpe))
        rule = f"lowest order not rejected whose FPE is within {100 * FPE_MARGIN:g} % of the best FPE"
        return OrderSelection(candidates, best, "fpe", rule, notes)
    best_aic = min(c.statistics.aic for c in accepted)
    within = [c for c in accepted if c.statistics.aic <= best_aic + AIC_MARGIN]
    best = min(within, key=lambda c: (order(c), c.statistics.aic))
    rule = f"lowest order not rejected whose AIC is within {AIC_MARGIN:g} of the best AIC"
    return OrderSelection(candidates, best, "aic", rule, notes)
