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

from ahis_sysid.core.errors import FitError
from ahis_sysid.core.frf import FrfTable

SK_ITERATIONS = 30
SK_TOLERANCE = 1e-10
STABILITY_TOLERANCE = 1e-9
"""A pole with Re(p) ≤ this·ω_s counts as not in the open right half-plane."""


@dataclass
class TransferFunction:
    """Ĝ(s) = num(s)/den(s), coefficients highest power first, s in rad/s."""

    num: np.ndarray
    den: np.ndarray

    def __post_init__(self) -> None:
        self.num = np.atleast_1d(np.asarray(self.num, dtype=float))
        self.den = np.atleast_1d(np.asarray(self.den, dtype=float))

    def __call__(self, s: np.ndarray | complex) -> np.ndarray:
        return np.polyval(self.num, s) / np.polyval(self.den, s)

    def freqresp(self, omega_rad_s: np.ndarray) -> np.ndarray:
        return self(1j * np.asarray(omega_rad_s, dtype=float))

    @property
    def poles(self) -> np.ndarray:
        return np.roots(self.den)

    @property
    def zeros(self) -> np.ndarray:
        return np.roots(self.num)

    def is_stable(self, tolerance: float = 0.0) -> bool:
        """No pole in the open right half-plane (Re p ≤ tolerance)."""
        return bool(np.all(self.poles.real <= tolerance)) if len(self.den) > 1 else True


@dataclass
class FitStatistics:
    """RIG.md §10 statistics of a fit (unweighted, complex response, N = 2·N_f)."""

    n_points: int
    n_parameters: int
    mse: float
    fpe: float
    fit_percent: float
    aic: float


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

    @property
    def max_pole_real_part(self) -> float:
        return float(np.max(self.model.poles.real)) if self.n_poles else float("-inf")

    def as_dict(self) -> dict:
        """Plain-data summary (the `fit --json` keys plus the rest)."""
        s = self.statistics
        out = {
            "num": [float(v) for v in self.model.num],
            "den": [float(v) for v in self.model.den],
            "fit_percent": s.fit_percent, "mse": s.mse, "fpe": s.fpe, "aic": s.aic,
            "stable": self.stable, "marginally_stable": self.marginal,
            "n_poles": self.n_poles, "n_zeros": self.n_zeros,
            "n_points": s.n_points, "n_parameters": s.n_parameters,
            "num_std": [float(v) for v in self.num_std],
            "den_std": [0.0] + [float(v) for v in self.den_std],
            "poles": [[float(p.real), float(p.imag)] for p in self.model.poles],
            "weighted": self.weighted, "stability_enforced": self.enforce_stability,
        }
        if self.unconstrained is not None:
            u = self.unconstrained
            out["unconstrained"] = {
                "num": [float(v) for v in u.model.num], "den": [float(v) for v in u.model.den],
                "fit_percent": u.statistics.fit_percent, "mse": u.statistics.mse, "fpe": u.statistics.fpe,
                "stable": u.stable, "poles": [[float(p.real), float(p.imag)] for p in u.model.poles],
            }
        return out


# ---------------------------------------------------------------- statistics

def fit_statistics(measured: np.ndarray, fitted: np.ndarray, n_parameters: int,
                   weights: Optional[np.ndarray] = None) -> FitStatistics:
    """MSE, FPE, fit % (RIG.md §10) and AIC of a fitted response against the data."""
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
    return FitStatistics(n_f, d, mse, float(fpe), float(fit), float(aic))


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
        den = np.polymul(den, f)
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
    return TransferFunction(b[::-1], np.concatenate([[1.0], a[::-1]]))


def _coefficient_std(model: TransferFunction, omega: np.ndarray, G: np.ndarray, sqrt_w: np.ndarray,
                     n: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Standard errors of (b_m…b_0) and (a_{n−1}…a_0) from the Jacobian at the optimum."""
    s = 1j * omega
    A = np.polyval(model.den, s)
    Ghat = np.polyval(model.num, s) / A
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

def fit_transfer_function(table: FrfTable, n_poles: int, n_zeros: int, *,
                          weights: Optional[np.ndarray] = None,
                          enforce_stability: bool = True,
                          sk_iterations: int = SK_ITERATIONS) -> FitResult:
    """Fit Ĝ(s) = B(s)/A(s) with ``n_poles`` poles and ``n_zeros`` zeros to an FRF table.

    Parameters
    ----------
    table : FRF points (frequencies in Hz, complex response)
    n_poles, n_zeros : n ≥ 0 and m ≥ 0; d = n + m + 1 must be < N = 2·N_f
    weights : (N_f,) per-point weights w_i ≥ 0 on |G_i − Ĝ_i|² (e.g. 1/σ_i²); None = unweighted
    enforce_stability : constrain the poles to the closed left half-plane (module docstring)

    Returns
    -------
    FitResult (the constrained fit when ``enforce_stability``; its ``unconstrained``
    holds the unconstrained optimum).

    Raises
    ------
    FitError for negative orders, more parameters than data, non-finite data or bad weights.
    """
    if int(n_poles) != n_poles or int(n_zeros) != n_zeros or n_poles < 0 or n_zeros < 0:
        raise FitError(f"orders must be whole numbers ≥ 0 (poles={n_poles}, zeros={n_zeros})")
    n, m = int(n_poles), int(n_zeros)
    omega = table.omega_rad_s
    G = table.response
    d = n + m + 1
    N = 2 * G.size
    if d >= N:
        raise FitError(f"{n} poles and {m} zeros need {d} coefficients but {G.size} FRF points give only "
                       f"{N} real values (need more than {d}: add points or lower the orders)")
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

    alpha0, beta0 = _levy_sk(x, G, sqrt_w, n, m, sk_iterations)
    theta0 = np.concatenate([alpha0, beta0])
    sol = least_squares(_residual_unconstrained, theta0, jac=_jacobian_unconstrained, args=(x, G, sqrt_w, n),
                        method="lm", xtol=1e-14, ftol=1e-14, gtol=1e-14, max_nfev=2000 * (d + 1))
    theta_u = sol.x if sol.cost <= 0.5 * np.sum(_residual_unconstrained(theta0, x, G, sqrt_w, n) ** 2) else theta0
    unconstrained = _result(_unscale(theta_u[:n], theta_u[n:], ws), table, w, sqrt_w, n, m, ws,
                            enforce_stability=False, weighted=weights is not None)
    if not enforce_stability or n == 0:
        return unconstrained
    if unconstrained.model.is_stable(tolerance=-STABILITY_TOLERANCE * ws):
        unconstrained.enforce_stability = True
        unconstrained.unconstrained = None
        unconstrained.notes.append("the unconstrained optimum is stable: the stability constraint is inactive")
        return unconstrained

    best = None
    starts = []
    for alpha in (theta_u[:n], alpha0):
        den_x = np.concatenate([[1.0], alpha[::-1]])
        starts.append(_factors_from_poles(np.roots(den_x), n))
    beta_start = (theta_u[n:], beta0)
    lower = np.concatenate([np.zeros(n), np.full(m + 1, -np.inf)])
    for p0, b0 in zip(starts, beta_start):
        q0 = np.concatenate([np.maximum(p0, 1e-9), b0])
        sol = least_squares(_residual_factored, q0, jac=_jacobian_factored, args=(x, G, sqrt_w, n),
                            bounds=(lower, np.full(n + m + 1, np.inf)), method="trf",
                            xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=5000 * (d + 1))
        if best is None or sol.cost < best.cost:
            best = sol
    den_x, _ = _den_from_factors(best.x[:n], n)
    alpha = den_x[1:][::-1]
    result = _result(_unscale(alpha, best.x[n:], ws), table, w, sqrt_w, n, m, ws,
                     enforce_stability=True, weighted=weights is not None)
    active = best.x[:n] <= 1e-9 * max(1.0, float(np.max(np.abs(best.x[:n]))))
    if np.any(active):
        result.marginal = True
        result.notes.append("a stability bound is active: a pole sits on the imaginary axis "
                            "(the best stable fit is marginally stable); the standard error of the "
                            "coefficient at its bound is the unconstrained one")
    result.unconstrained = unconstrained
    result.notes.append(f"the unconstrained optimum is unstable (max Re(p) = "
                        f"{unconstrained.max_pole_real_part:.4g} rad/s); stability was enforced")
    return result


def _result(model: TransferFunction, table: FrfTable, w: np.ndarray, sqrt_w: np.ndarray, n: int, m: int,
            ws: float, *, enforce_stability: bool, weighted: bool) -> FitResult:
    omega = table.omega_rad_s
    Ghat = model.freqresp(omega)
    stats = fit_statistics(table.response, Ghat, n + m + 1, w if weighted else None)
    num_std, den_std = _coefficient_std(model, omega, table.response, sqrt_w, n, m)
    stable = model.is_stable(tolerance=STABILITY_TOLERANCE * ws)
    marginal = stable and n > 0 and bool(np.any(np.abs(model.poles.real) <= STABILITY_TOLERANCE * ws))
    return FitResult(model, n, m, stats, num_std, den_std, stable, marginal, enforce_stability, weighted, ws)


@dataclass
class OrderSelection:
    """Every candidate fitted, and the chosen one."""

    candidates: list[FitResult]
    best: FitResult
    criterion: str


def select_order(table: FrfTable, poles: Sequence[int], zeros: Optional[Sequence[int]] = None, *,
                 criterion: str = "fpe", weights: Optional[np.ndarray] = None,
                 enforce_stability: bool = True, proper: bool = True) -> OrderSelection:
    """Fit every (n, m) with n in ``poles`` and m in ``zeros`` (default 0…n−1) and pick by FPE or AIC.

    Candidates with more coefficients than the data supports are skipped; among
    stable candidates the smallest criterion wins.
    """
    if criterion not in ("fpe", "aic"):
        raise FitError(f"criterion must be 'fpe' or 'aic', not {criterion!r}")
    candidates: list[FitResult] = []
    for n in poles:
        m_range = zeros if zeros is not None else range(0, max(n, 1))
        for m in m_range:
            if proper and m > n:
                continue
            if n + m + 1 >= 2 * len(table):
                continue
            candidates.append(fit_transfer_function(table, n, m, weights=weights,
                                                    enforce_stability=enforce_stability))
    if not candidates:
        raise FitError(f"no candidate order fits {len(table)} points (poles {list(poles)})")
    pool = [c for c in candidates if c.stable] or candidates
    key = (lambda c: c.statistics.fpe) if criterion == "fpe" else (lambda c: c.statistics.aic)
    best = min(pool, key=lambda c: (key(c), c.statistics.n_parameters))
    return OrderSelection(candidates, best, criterion)
