"""The statistics of a transfer-alignment run ([transfer] in the scenario; kernels/transfer.py): how
well and how fast each slave's filter finds its misalignment, and whether its covariance is the
truth.

* misalignment: per slave axis, the fleet's RMS of the misalignment left after the estimate
  (error/mis_*, exact) against the fleet median of the filter's 1-sigma (sigma/mis_*);
* time to accuracy: per ship, the first epoch from which |error/mis| (the norm over the three axes,
  and each axis) stays below a threshold to the end of the run; ships that never get there are
  counted as such, never given a time;
* NEES: the fleet mean of consistency/nees and nees_mis (the 3 misalignment states) against the
  two-sided chi-square band of the mean of N consistent ships. The filter has 15 states, 6 more
  with the flexure's (run.json transfer[i]["flexure_states"]) and 3 more with the master's
  velocity error (["master_states"], absent in older runs: none); the kernel's NEES
  (kernels/estimator.py `nees`) leaves out the states of zero variance (the master's down velocity
  error of a vertical channel held to the truth, a flexure axis of model sigma 0), so its degrees
  of freedom at each ship and epoch are the states whose stored sigma there is > 0
  (`state_dof`).

A sweep run ([sweep] in the scenario) never pools its values: every statistic is computed over one
value's ship block at a time (`value_runs`: a view of the run that holds that block's ships and its
value's own scenario), the pages drawn per slave and value, and transfer_<slave>.csv gets a
`sweep_value` column.

Pure numpy (scipy for the chi-square quantiles) over the store; the pages that draw them:
pages/transfer.py. The per-ship times go to transfer_<slave>.csv (`write_accuracy_csv`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fleetins.engine.physics.channels import transfer_channels
from fleetins.engine.store import atomic_file

from .stored import scenario_of

AXES = ("x", "y", "z")
ARCMIN = np.pi / 180.0 / 60.0
MRAD = 1e-3
THRESHOLDS = (("1 arcmin", ARCMIN, "1arcmin"), ("1 mrad", MRAD, "1mrad"))
PARTS = ("norm",) + AXES  # the norm over the three axes, then each axis
LEVEL = 0.99  # two-sided chi-square band
TRANSIENT_S = 60.0  # "after the first minute"


def slaves(run) -> list[dict]:
    """run.json's `transfer`: [{"name", "flexure_states", "master_states"}, ...] ([] for a run
    without slaves; "master_states" absent in runs from before those states: False)."""
    return list(run.meta.get("transfer") or ())


def has_transfer(run) -> bool:
    return bool(slaves(run))


class ValueRun:
    """One sweep value's ships [ship0, ship1) of a run, read as a run of its own by the statistics
    and pages here: `read` gives that block's rows (the ship axis first), `meta` is the run's with
    the value's own scenario and no sweep, `t` the run's epochs; `index`, `label`, `count` (values
    in the sweep) and `keys` (the swept keys) name the value."""

    def __init__(self, run, index: int):
        sweep = run.meta["sweep"]
        self.run, self.index = run, index
        self.ship0, self.ship1 = (int(v) for v in sweep["ranges"][index])
        self.label = str(sweep["labels"][index])
        self.count = len(sweep["labels"])
        self.keys = tuple(map(str, sweep["keys"]))
        self.t = run.t
        self.epochs = getattr(run, "epochs", len(run.t))
        self.ships = self.ship1 - self.ship0
        self.path = getattr(run, "path", None)
        meta = {k: v for k, v in run.meta.items() if k != "sweep"}
        blocks = sweep.get("scenarios") or ()
        if index < len(blocks):
            meta["scenario"] = {**run.meta["scenario"], **blocks[index]}
        self.meta = meta

    def read(self, path: str, selection=Ellipsis) -> np.ndarray:
        rows = slice(self.ship0, self.ship1)
        if selection is Ellipsis:
            return self.run.read(path, rows)
        sel = selection if isinstance(selection, tuple) else (selection,)
        if sel and sel[0] == slice(None):
            return self.run.read(path, (rows,) + sel[1:])
        return np.asarray(self.run.read(path, rows))[sel]


def value_runs(run) -> list:
    """[run] for a run without a sweep, else one ValueRun per swept value, in value order."""
    sweep = run.meta.get("sweep")
    if not sweep:
        return [run]
    return [ValueRun(run, i) for i in range(len(sweep["labels"]))]


def slave_spec(run, name: str):
    """The stored scenario's [[transfer.slave]] of that name, and the [transfer] table (both None
    where the stored scenario has none)."""
    spec = scenario_of(run).transfer
    if spec is None:
        return None, None
    return next((s for s in spec.slaves if s.name == name), None), spec


def state_names(slave: dict) -> tuple[str, ...]:
    """The filter's states of one slave (run.json's entry), in state order, by the names of their
    sigma channels (transfer/NAME/sigma/...): att, vel, gyro_bias, accel_bias, mis, then flex and
    flex_rate with the flexure states, then master_vel with the master's."""
    chans = transfer_channels(bool(slave["flexure_states"]), bool(slave.get("master_states")))
    return tuple(c.name for c in chans if c.group == "sigma")


def state_count(slave: dict) -> int:
    """The number of the filter's states: 15, + 6 (flexure), + 3 (master's velocity error)."""
    return len(state_names(slave))


def _positive_sigmas(run, slave: dict) -> dict:
    """{state: (ships, epochs) bool, its stored sigma > 0}, kept with the run."""
    name = slave["name"]
    cache = getattr(run, "__dict__", None)
    key = ("_fleetins_transfer_positive", name)
    if cache is not None and key in cache:
        return cache[key]
    positive = {s: read(run, name, f"sigma/{s}") > 0.0 for s in state_names(slave)}  # nan: False
    if cache is not None:
        cache[key] = positive
    return positive


def state_dof(run, slave: dict) -> np.ndarray:
    """(ships, epochs) the degrees of freedom of the kernel's NEES: the filter's states whose
    stored sigma is > 0 at that ship and epoch (kernels/estimator.py `nees` leaves out a state of
    zero variance; a non-finite sigma counts as zero there too)."""
    return sum(p.astype(np.int64) for p in _positive_sigmas(run, slave).values())


def zero_variance_states(run, slave: dict) -> tuple[str, ...]:
    """The filter's states whose stored sigma is not > 0 at some ship and epoch after t = 0 (at
    any epoch where none is after t = 0), in state order."""
    t = np.asarray(run.t, dtype=np.float64)
    after = t > 0 if np.any(t > 0) else np.ones(t.shape, dtype=bool)
    return tuple(s for s, p in _positive_sigmas(run, slave).items() if not p[:, after].all())


def dof_summary(t: np.ndarray, dof: np.ndarray) -> dict:
    """The dof of a (ships, epochs) array in words' terms: "single" the one count of every ship at
    every epoch after t = 0 (None where it varies; all epochs where none is after t = 0), "range"
    (min, max) over those, "t0" the range at t = 0 (None where no epoch is at 0)."""
    t = np.asarray(t, dtype=np.float64)
    dof = np.asarray(dof)
    after = t > 0
    sel = dof[:, after] if after.any() else dof
    lo, hi = (int(sel.min()), int(sel.max())) if sel.size else (0, 0)
    zero = dof[:, t == 0]
    return {
        "single": lo if lo == hi and sel.size else None,
        "range": (lo, hi),
        "t0": (int(zero.min()), int(zero.max())) if zero.size else None,
    }


def read(run, name: str, path: str) -> np.ndarray:
    return np.asarray(run.read(f"transfer/{name}/{path}"), dtype=np.float64)


# -- time to accuracy -----------------------------------------------------------------------------
def time_to_accuracy(t: np.ndarray, magnitude: np.ndarray, threshold: float) -> np.ndarray:
    """(ships,) the first epoch time t[k] of each ship from which magnitude[ship, k:] < threshold at
    every epoch to the end of the run; nan where the last epoch is not below it (never within the
    run). A non-finite value counts as not below. magnitude: (ships, epochs), >= 0."""
    t = np.asarray(t, dtype=np.float64)
    below = np.asarray(magnitude, dtype=np.float64) < threshold  # nan compares False
    epochs = below.shape[1]
    above_from_end = np.argmax(~below[:, ::-1], axis=1)  # epochs since the last one not below
    any_above = ~below.all(axis=1)
    first = np.where(any_above, epochs - above_from_end, 0)  # first epoch of the final run below
    out = np.full(below.shape[0], np.nan)
    reached = first < epochs
    out[reached] = t[first[reached]]
    return out


def quantile_reached(times: np.ndarray, q: float) -> float:
    """The smallest time by which at least a fraction q of the ships have reached the accuracy (the
    empirical quantile, inverted CDF, ships that never reach it ranked last); nan where fewer than
    q of the ships reach it within the run."""
    times = np.asarray(times, dtype=np.float64)
    n = times.size
    if n == 0:
        return float("nan")
    rank = int(np.ceil(q * n - 1e-12))  # 1-based rank of the order statistic
    ordered = np.sort(np.where(np.isnan(times), np.inf, times))
    value = ordered[max(rank, 1) - 1]
    return float(value) if np.isfinite(value) else float("nan")


@dataclass
class Accuracy:
    """Time to accuracy of one slave: times[(label, part)] (ships,) s (nan: never), over the finite
    ships (`finite`, a mask over all ships)."""

    times: dict
    finite: np.ndarray
    t_end: float

    def row(self, label: str, part: str) -> dict:
        times = self.times[(label, part)][self.finite]
        return {
            "ships": int(times.size),
            "reached": int(np.isfinite(times).sum()),
            "never": int(np.isnan(times).sum()),
            "p50": quantile_reached(times, 0.5),
            "p95": quantile_reached(times, 0.95),
        }


def misalignment_errors(run, name: str) -> np.ndarray:
    """(3, ships, epochs) error/mis_x, _y, _z (rad)."""
    return np.stack([read(run, name, f"error/mis_{a}") for a in AXES])


def accuracy(run, name: str, errors: np.ndarray | None = None) -> Accuracy:
    """One slave's time to accuracy, computed once per run and slave (kept with the run: the CSV
    and the page read the same)."""
    cache = getattr(run, "__dict__", None)
    key = ("_fleetins_transfer_accuracy", name)
    if errors is None and cache is not None and key in cache:
        return cache[key]
    err = misalignment_errors(run, name) if errors is None else errors
    finite = np.all(np.isfinite(err), axis=(0, 2))
    parts = {"norm": np.sqrt(np.sum(err**2, axis=0))}
    parts.update({a: np.abs(err[k]) for k, a in enumerate(AXES)})
    times = {
        (label, part): time_to_accuracy(run.t, parts[part], value)
        for label, value, _ in THRESHOLDS
        for part in PARTS
    }
    acc = Accuracy(times, finite, float(run.t[-1]) if run.t.size else 0.0)
    if errors is None and cache is not None:
        cache[key] = acc
    return acc


def accuracy_columns(acc: Accuracy) -> dict:
    columns = {"ship": np.arange(acc.finite.size)}
    for label, _, tag in THRESHOLDS:
        for part in PARTS:
            columns[f"t_{tag}_{part}_s"] = acc.times[(label, part)]
    columns["nonfinite"] = (~acc.finite).astype(int)
    return columns


def write_accuracy_csv(path, run, name: str, acc: Accuracy | None = None) -> None:
    """transfer_<name>.csv: a header row of column names with their units (generate.py's CSV
    conventions), then one row per ship, values as the shortest text that reads back to the same
    float64: for a sweep run first sweep_value (the value's index in run.json sweep.labels, each
    value's times over its own ships); ship; t_<threshold>_<part>_s (threshold 1arcmin or 1mrad,
    part norm, x, y or z) the first epoch time in s from which that |error/mis| stays below the
    threshold to the end of the run, nan where it does not within the run; nonfinite 0/1."""
    if run.meta.get("sweep") and acc is None:
        parts = []
        for view in value_runs(run):
            cols = accuracy_columns(accuracy(view, name))
            cols["ship"] = cols["ship"] + view.ship0
            parts.append({"sweep_value": np.full(view.ships, view.index), **cols})
        columns = {n: np.concatenate([p[n] for p in parts]) for n in parts[0]}
    else:
        columns = accuracy_columns(accuracy(run, name) if acc is None else acc)
    names = list(columns)
    ints = {"sweep_value", "ship", "nonfinite"}
    cells = [
        np.asarray(columns[n]).astype(np.int64 if n in ints else np.float64).tolist() for n in names
    ]
    with atomic_file(path, "w") as f:
        f.write(",".join(names) + "\n")
        for row in zip(*cells):
            f.write(",".join(map(repr, row)) + "\n")


def write_csvs(out_dir, run) -> dict:
    """{"transfer_<name>_csv": path} of every slave's time-to-accuracy CSV, written."""
    paths = {}
    for slave in slaves(run):
        path = out_dir / f"transfer_{slave['name']}.csv"
        write_accuracy_csv(path, run, slave["name"])
        paths[f"transfer_{slave['name']}_csv"] = path
    return paths


# -- misalignment against sigma -------------------------------------------------------------------
def misalignment_statistics(run, name: str, errors: np.ndarray | None = None) -> dict:
    """Per axis over the finite ships: "rms" of error/mis (epochs,), "sigma" the fleet median of
    sigma/mis (epochs,), and "outside" the fraction of ships with |error| > 3 own sigma at each
    epoch; "ships" the finite ships, "nonfinite" the others."""
    err = misalignment_errors(run, name) if errors is None else errors
    sig = np.stack([read(run, name, f"sigma/mis_{a}") for a in AXES])
    ok = np.all(np.isfinite(err), axis=(0, 2)) & np.all(np.isfinite(sig), axis=(0, 2))
    out = {"ships": int(ok.sum()), "nonfinite": int((~ok).sum())}
    for k, a in enumerate(AXES):
        e, s = err[k][ok], sig[k][ok]
        n = e.shape[1]
        out[a] = {
            "rms": np.sqrt(np.mean(e**2, axis=0)) if e.size else np.full(n, np.nan),
            "sigma": np.median(s, axis=0) if s.size else np.full(n, np.nan),
            "outside": np.mean(np.abs(e) > 3 * s, axis=0) if e.size else np.full(n, np.nan),
        }
    return out


# -- NEES -----------------------------------------------------------------------------------------
def chi2_band(ships, dof, level: float = LEVEL):
    """Two-sided `level` band of the mean of `ships` independent chi-square(dof) values: the sum is
    chi-square(ships x dof), so its quantiles over the ships. `ships` a count (floats returned) or
    an array of counts (arrays); nan where it is below 1. `dof` a count or, per entry of `ships`,
    the mean dof of those ships (chi-square values of different dof d_i sum to chi-square of the
    sum of the d_i)."""
    from scipy.stats import chi2

    n = np.asarray(ships, dtype=np.float64)
    d = np.asarray(dof, dtype=np.float64)
    tail = 0.5 * (1.0 - level)
    ok = (n >= 1) & (d > 0)
    total = np.where(ok, np.maximum(n, 1) * np.where(d > 0, d, 1.0), 1.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        lo = np.where(ok, chi2.ppf(tail, total) / np.maximum(n, 1), np.nan)
        hi = np.where(ok, chi2.ppf(1.0 - tail, total) / np.maximum(n, 1), np.nan)
    if lo.ndim == 0:
        return float(lo), float(hi)
    return lo, hi


def band_fractions(t: np.ndarray, mean: np.ndarray, lo, hi, after: float) -> dict:
    """Epochs of the fleet mean inside / above / below [lo, hi] (scalars or per epoch) in the first
    `after` s (t > 0, t <= after) and after it (t > after): counts, and the fraction inside of the
    epochs with a finite mean (nan where there are none); "missing": epochs without one."""
    t = np.asarray(t, dtype=np.float64)
    mean = np.asarray(mean, dtype=np.float64)
    lo, hi = np.broadcast_to(lo, mean.shape), np.broadcast_to(hi, mean.shape)
    out = {}
    for key, sel in (("transient", (t > 0) & (t <= after)), ("after", t > after)):
        have = sel & np.isfinite(mean)
        m, a, b = mean[have], lo[have], hi[have]
        n = int(m.size)
        inside = int(np.sum((m >= a) & (m <= b)))
        out[key] = {
            "epochs": n,
            "inside": inside,
            "above": int(np.sum(m > b)),
            "below": int(np.sum(m < a)),
            "missing": int(np.sum(sel) - n),
            "fraction": inside / n if n else float("nan"),
        }
    return out


def nees_statistics(run, slave: dict, level: float = LEVEL) -> dict:
    """The fleet-mean NEES of one slave (run.json's entry) over its filter's states ("nees") and its
    3 misalignment states ("nees_mis"): at each epoch the mean over the ships whose NEES is finite
    there ("ships_at", (epochs,)), with the band of that many ships and their dof ("lo_at",
    "hi_at"; "dof_at" their mean dof), and the epochs inside it in the first minute and after it.
    nees's dof per ship and epoch: `state_dof` ("dof" the one count after t = 0, None where it
    varies; "dof_range", "dof_t0": `dof_summary`); "lo", "hi": the band of the whole fleet at the
    last epoch ("dof_last" its ships' mean dof). "states": the filter's state count.
    "nonfinite": the (ship, epoch) values left out, "nonfinite_t": the epochs they are at."""
    name = slave["name"]
    t = np.asarray(run.t, dtype=np.float64)
    out = {}
    for key in ("nees", "nees_mis"):
        nees = read(run, name, f"consistency/{key}")
        if key == "nees":
            dof = np.broadcast_to(state_dof(run, slave), nees.shape)
            states = state_count(slave)
        else:
            dof = np.full(nees.shape, 3, dtype=np.int64)
            states = 3
        finite = np.isfinite(nees)
        n_at = finite.sum(axis=0)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(n_at > 0, np.where(finite, nees, 0.0).sum(axis=0) / n_at, np.nan)
            dof_at = np.where(n_at > 0, np.where(finite, dof, 0).sum(axis=0) / n_at, np.nan)
        lo_at, hi_at = chi2_band(n_at, dof_at, level)
        last = dof[:, -1] if dof.shape[1] else np.zeros(0)
        dof_last = float(np.mean(last)) if last.size else float("nan")
        lo, hi = chi2_band(nees.shape[0], dof_last if last.size else 0.0, level)
        summary = dof_summary(t, dof)
        out[key] = {
            "mean": mean,
            "lo": lo,
            "hi": hi,
            "lo_at": lo_at,
            "hi_at": hi_at,
            "dof": summary["single"],
            "dof_range": summary["range"],
            "dof_t0": summary["t0"],
            "dof_at": dof_at,
            "dof_last": dof_last,
            "states": states,
            "ships": int(nees.shape[0]),
            "ships_at": n_at,
            "nonfinite": int((~finite).sum()),
            "nonfinite_t": t[~finite.all(axis=0)],
            "bands": band_fractions(t, mean, lo_at, hi_at, TRANSIENT_S),
        }
    return out


def master_note_values(run) -> dict | None:
    """For a master "ins": the fleet RMS of the master's own velocity error (error/vel_n, vel_e)
    and attitude error (error/att_n, att_e, att_d) at the last epoch, the errors the slaves
    inherit through the link (None for a perfect master or a run without them)."""
    spec = scenario_of(run).transfer
    if spec is None or spec.master != "ins" or not run.t.size:
        return None
    out = {}
    for ch in ("vel_n", "vel_e", "att_n", "att_e", "att_d"):
        try:
            v = np.asarray(run.read(f"error/{ch}", (slice(None), -1)), dtype=np.float64)
        except KeyError:
            return None
        v = v[np.isfinite(v)]
        out[ch] = float(np.sqrt(np.mean(v**2))) if v.size else float("nan")
    return out
