"""Error-growth upper envelopes of the fleet p95, fitted as a linear program.

b(t) = sum_j c_j phi_j(t), c_j >= 0, b(t_k) >= p95(t_k) at every epoch, minimizing the time integral
of the
*relative* excess (b - p95) / max(p95, FLOOR_REL max p95): an excess where p95 is small costs as
much as the same fraction of a large p95, so the bound follows the p95 from t = 0 instead of being
set by the end of the run. The basis follows free-inertial error growth, every function >= 0 for t
>= 0 and all but the constant 0 at t = 0: the constant, random walks sqrt(t) and t^1.5 (white sensor
noise integrated once and twice), t, t^2, t^3 (biases integrated once to three times), and the
Schuler terms 1 - cos(w_s t), |sin(w_s t)| and t - sin(w_s t)/w_s with w_s = sqrt(g0/R) (84.4 min
period). Each basis column is scaled to max 1 over the run and p95 to max 1 so that the LP is well
conditioned; coefficients are reported unscaled (SI).

Solvers: HiGHS (scipy.optimize.linprog), then Clarabel through cvxpy if HiGHS gives no usable
solution. A run of more than CUT_EPOCHS epochs is solved by constraint generation: the LP on
CUT_EPOCHS evenly spaced epochs, then again with the most violated epochs added, until no epoch is
violated by more than MARGIN_REL (the optimum of the full LP, from a few small ones; the objective
always integrates over every epoch). After solving, the envelope is re-checked in numpy: violation =
max(p95 - b) must be <= MARGIN_REL x max(p95). The constant coefficient is then lifted by the
violation (and by float64 spacing if rounding needs it) so that b >= p95 holds exactly in float64 at
every epoch. Fit quality (`Bound.quality`) is stated as the excess over p95 relative to p95 where
p95 is at least QUALITY_FLOOR of its peak, and the bound at t = 0."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fleetins.engine.physics.constants import SCHULER_RATE

MARGIN_REL = 1e-9
MIN_EPOCHS = 3
FLOOR_REL = 0.01  # relative-excess weights use max(p95, FLOOR_REL x max p95)
QUALITY_FLOOR = 0.05  # fit quality is quoted where p95 >= QUALITY_FLOOR x max p95
SOLVERS = ("HIGHS", "CLARABEL")
CUT_EPOCHS = (
    400  # longer runs: the LP is solved on this many epochs, violated ones added until none is
)
CUT_ADD = 200  # most violated epochs added per round
CUT_ROUNDS = 30
CLARABEL_OPTIONS = {"tol_feas": 1e-11, "tol_gap_abs": 1e-11, "tol_gap_rel": 1e-11}

# name, formula, unit of the coefficient relative to the channel unit
BASIS = (
    ("const", "1", ""),
    ("sqrt_t", "sqrt(t)", "/s^0.5"),
    ("t", "t", "/s"),
    ("t1_5", "t^1.5", "/s^1.5"),
    ("t2", "t^2", "/s^2"),
    ("t3", "t^3", "/s^3"),
    ("schuler_cos", "1 - cos(ws t)", ""),
    ("schuler_sin", "|sin(ws t)|", ""),
    ("schuler_ramp", "t - sin(ws t)/ws", "/s"),
)
BASIS_NAMES = tuple(name for name, _, _ in BASIS)


@dataclass
class Bound:
    status: str  # "optimal", "inaccurate: ...", "unfittable: ...", "solver failed: ..." or a reason
    # the channel is not fitted ("held at the truth reference", "one ship")
    solver: str
    coefficients: dict  # basis name -> unscaled SI coefficient (NaN if not fitted)
    values: np.ndarray  # b(t_k), NaN if not fitted
    violation_solver: float  # max(p95 - b) of the solver's solution, before the lift
    margin: float  # MARGIN_REL x max(p95)
    lift: float  # added to the constant coefficient
    violation: float  # max(p95 - b) after the lift: <= 0
    mean_excess: float  # mean(b - p95) over the epochs, channel units
    mean_excess_rel: float  # mean_excess / max(p95)
    max_p95: float
    excess_median_rel: float = float(
        "nan"
    )  # median of (b - p95)/p95 where p95 >= QUALITY_FLOOR max p95
    excess_max_rel: float = float("nan")  # max of the same
    start_rel: float = float("nan")  # b(t_0) / max p95
    epochs: int = 0

    @property
    def fitted(self) -> bool:
        return np.isfinite(self.values).all() and self.values.size > 0

    def quality(self) -> str:
        """The fit in words: how far above the p95 the bound runs."""
        if not self.fitted:
            return f"no bound: {self.status}"
        words = (
            f"covers p95 at all {self.epochs} epochs; within {percent(self.excess_max_rel)} of "
            "p95 over the "
            f"run (median {percent(self.excess_median_rel)})"
        )
        return words + f"; at t = 0 it is {percent(self.start_rel)} of the peak p95"


def percent(fraction: float) -> str:
    if not np.isfinite(fraction):
        return "n/a"
    value = 100.0 * fraction
    if value >= 9.5:
        return f"{value:.0f}%"
    if value >= 0.1:
        return f"{value:.1f}%"
    return "0%" if value <= 0 else "< 0.1%"


def basis_matrix(t: np.ndarray) -> np.ndarray:
    """(epochs, len(BASIS)) unscaled basis columns (t >= 0)."""
    ws = SCHULER_RATE
    t = np.asarray(t, dtype=np.float64)
    root = np.sqrt(np.maximum(t, 0.0))
    return np.column_stack(
        [
            np.ones_like(t),
            root,
            t,
            t * root,
            t * t,
            t * t * t,
            1.0 - np.cos(ws * t),
            np.abs(np.sin(ws * t)),
            t - np.sin(ws * t) / ws,
        ]
    )


def trapezoid_weights(t: np.ndarray) -> np.ndarray:
    dt = np.diff(t)
    w = np.zeros_like(t)
    w[:-1] += dt / 2
    w[1:] += dt / 2
    return w


def unfitted(status: str, epochs: int, max_p95: float = np.nan) -> Bound:
    nan = float("nan")
    return Bound(
        status=status,
        solver="",
        coefficients={name: nan for name in BASIS_NAMES},
        values=np.full(epochs, np.nan),
        violation_solver=nan,
        margin=nan,
        lift=nan,
        violation=nan,
        mean_excess=nan,
        mean_excess_rel=nan,
        max_p95=max_p95,
        epochs=epochs,
    )


def unfittable_reason(t: np.ndarray, p95: np.ndarray) -> str | None:
    if t.size < MIN_EPOCHS:
        return f"unfittable: {t.size} epochs (needs >= {MIN_EPOCHS})"
    if not (np.isfinite(p95).all() and np.isfinite(t).all()):
        return "unfittable: non-finite p95"
    if not (p95 > 0).any():
        return "identically zero"
    if not (np.diff(t) > 0).all():
        return "unfittable: times not increasing"
    return None


def solve_lp(A: np.ndarray, y: np.ndarray, cost: np.ndarray, solver: str) -> np.ndarray | None:
    """min cost @ c subject to A c >= y, c >= 0; None if the solver gives no usable solution."""
    if solver == "HIGHS":
        from scipy.optimize import linprog

        result = linprog(cost, A_ub=-A, b_ub=-y, bounds=(0, None), method="highs")
        return (
            np.maximum(np.asarray(result.x, dtype=np.float64), 0.0) if result.status == 0 else None
        )
    import cvxpy as cp

    c = cp.Variable(A.shape[1], nonneg=True)
    problem = cp.Problem(cp.Minimize(cost @ c), [A @ c >= y])
    options = CLARABEL_OPTIONS if solver == "CLARABEL" else {}
    try:
        problem.solve(solver=solver, **options)
    except cp.error.SolverError:
        return None
    if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or c.value is None:
        return None
    return np.maximum(np.asarray(c.value, dtype=np.float64), 0.0)


def solve_generated(
    A: np.ndarray, y: np.ndarray, cost: np.ndarray, solver: str
) -> np.ndarray | None:
    """solve_lp over every row of A by constraint generation (see the module docstring)."""
    n = y.size
    if n <= CUT_EPOCHS:
        return solve_lp(A, y, cost, solver)
    active = np.zeros(n, dtype=bool)
    active[np.linspace(0, n - 1, CUT_EPOCHS).round().astype(int)] = True
    active[int(np.argmax(y))] = True
    c = None
    for _ in range(CUT_ROUNDS):
        c = solve_lp(A[active], y[active], cost, solver)
        if c is None:
            return None
        violation = np.where(active, -np.inf, y - A @ c)
        worst = np.argsort(-violation, kind="stable")[:CUT_ADD]
        worst = worst[violation[worst] > MARGIN_REL]
        if worst.size == 0:
            return c
        active[worst] = True
    return c


def lift_to_cover(b: np.ndarray, p95: np.ndarray) -> tuple[np.ndarray, float]:
    """Add the smallest constant (up to float64 rounding) that makes b >= p95 everywhere."""
    lift = max(float(np.max(p95 - b)), 0.0)
    lifted = b + lift
    while (lifted < p95).any():  # b + lift can round below p95 by an ulp
        lift = lift + float(np.spacing(np.max(np.abs(lifted))))
        lifted = b + lift
    return lifted, lift


def relative_weights(t: np.ndarray, p95: np.ndarray) -> np.ndarray:
    """Trapezoid weights of the relative excess (b - p95) / max(p95, FLOOR_REL max p95), summing to
    1."""
    w = trapezoid_weights(t) / np.maximum(p95, FLOOR_REL * float(p95.max()))
    return w / w.sum()


def fit_quality(values: np.ndarray, p95: np.ndarray) -> tuple[float, float, float]:
    """(median, max) of (b - p95)/p95 where p95 >= QUALITY_FLOOR x its peak, and b(t_0) / peak."""
    peak = float(p95.max())
    where = p95 >= QUALITY_FLOOR * peak
    rel = (values[where] - p95[where]) / p95[where]
    return float(np.median(rel)), float(np.max(rel)), float(values[0] / peak)


def fit_bound(t: np.ndarray, p95: np.ndarray) -> Bound:
    t, p95 = np.asarray(t, dtype=np.float64), np.asarray(p95, dtype=np.float64)
    reason = unfittable_reason(t, p95)
    if reason:
        finite = p95[np.isfinite(p95)]
        return unfitted(reason, t.size, float(finite.max()) if finite.size else np.nan)
    ymax = float(p95.max())
    raw = basis_matrix(t - t[0])
    scale = np.abs(raw).max(axis=0)
    usable = scale > 0
    A = raw[:, usable] / scale[usable]
    cost = relative_weights(t, p95) @ A
    y = p95 / ymax
    margin = MARGIN_REL * ymax
    best = None
    for solver in SOLVERS:
        cs = solve_generated(A, y, cost, solver)
        if cs is None:
            continue
        b = ymax * (A @ cs)
        violation = float(np.max(p95 - b))
        if best is None or violation < best[2]:
            best = (solver, cs, violation, b)
        if violation <= margin:
            break
    if best is None:
        return unfitted(f"solver failed: {', '.join(SOLVERS)} found no solution", t.size, ymax)
    solver, cs, violation, b = best
    values, lift = lift_to_cover(b, p95)
    coefficients = dict.fromkeys(BASIS_NAMES, 0.0)
    for name, coef, s in zip(np.array(BASIS_NAMES)[usable], cs, scale[usable]):
        coefficients[str(name)] = float(coef * ymax / s)
    coefficients["const"] += lift
    status = (
        "optimal"
        if violation <= margin
        else f"inaccurate: solver violation {violation:.3g} > margin"
    )
    excess = float(np.mean(values - p95))
    median, worst, start = fit_quality(values, p95)
    return Bound(
        status=status,
        solver=solver,
        coefficients=coefficients,
        values=values,
        violation_solver=violation,
        margin=margin,
        lift=lift,
        violation=float(np.max(p95 - values)),
        mean_excess=excess,
        mean_excess_rel=excess / ymax,
        max_p95=ymax,
        excess_median_rel=median,
        excess_max_rel=worst,
        start_rel=start,
        epochs=int(t.size),
    )


def fit_bounds(t: np.ndarray, p95_by_channel: dict, skip: dict | None = None) -> dict[str, Bound]:
    """Bounds of every channel; `skip` maps channels not to fit to the reason shown instead."""
    skip = skip or {}
    t = np.asarray(t, dtype=np.float64)
    out = {}
    for ch, p95 in p95_by_channel.items():
        if ch in skip:
            finite = np.asarray(p95)[np.isfinite(p95)]
            out[ch] = unfitted(skip[ch], t.size, float(finite.max()) if finite.size else np.nan)
        else:
            out[ch] = fit_bound(t, p95)
    return out
