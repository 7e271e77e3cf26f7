"""The transfer-alignment pages, three per slave (reports/transfer.py's statistics): the
misalignment left after the estimate against the filter's sigma, the time each ship takes to reach
1 arcmin and 1 mrad for good, and the fleet NEES against its chi-square band. A sweep run has the
three per slave and swept value, each over that value's ships alone (tr.value_runs), for the first
MAX_SWEEP_VALUES values (transfer_<slave>.csv holds every value's)."""

from __future__ import annotations

import numpy as np
from matplotlib.ticker import MaxNLocator

from .. import transfer as tr
from ..draw import AXIS_COLORS, DEG, lean_axes, paragraph, plain, plural, text_table, time_axis
from ..stored import scenario_of

MASTER_WORDS = {
    "ins": "the master INS (its errors reach the slave)",
    "perfect": "a perfect master (the truth of the master point)",
}
MATCHING_WORDS = {
    "velocity": "velocity matching (the lever-arm compensated velocity)",
    "velocity+attitude": "velocity-plus-attitude matching",
    "velocity+rate": "velocity-plus-angular-rate matching (the slave's body rate against the "
    "master's)",
}
MAX_SWEEP_VALUES = 8  # a sweep run: the values with pages of their own (the first ones)


def log_axes(ax) -> None:
    """draw.lean_axes for a log y axis (whose locator takes no nbins): grid, small ticks, at most
    ~5 time ticks."""
    ax.grid(True, lw=0.3, alpha=0.6)
    ax.tick_params(labelsize=7)
    ax.xaxis.set_major_locator(MaxNLocator(5, steps=[1, 2, 2.5, 5, 10]))


def _vec(values, scale: float, unit: str, digits: int = 3, axes: str = "") -> str:
    """Three values as one 'per axis' or as a tuple (then followed by `axes`, as "N, E, D")."""
    values = [v / scale for v in values]
    unit = f" {unit}" if unit else ""
    if all(v == values[0] for v in values):
        return f"{values[0]:.{digits}g}{unit} per axis"
    return (
        "("
        + ", ".join(f"{v:.{digits}g}" for v in values)
        + f"){unit}"
        + (f" {axes}" if axes else "")
    )


def _range(lo: int, hi: int) -> str:
    return f"{lo}" if lo == hi else f"{lo} to {hi}"


def dof_words(st: dict) -> str:
    """The NEES's degrees of freedom of `nees_statistics`' "nees": the one count after t = 0, or
    its range."""
    return f"{st['dof']}" if st["dof"] is not None else _range(*st["dof_range"])


def flexure_words(spec, modelled: bool) -> list[str]:
    """What the world's dynamic flexure has (the Gauss-Markov part, the sea-driven bend about y)
    and what the filter models of it."""
    flex = spec.flexure
    world = []
    if flex is not None and flex.gauss_markov:
        world.append(
            f"Gauss-Markov {_vec(flex.sigma, tr.ARCMIN, 'arcmin')}, correlation time "
            f"{_vec(flex.correlation_time, 1.0, 's')}"
        )
    if flex is not None and flex.sea_sigma > 0.0:
        world.append(f"a sea-driven bend about y of {flex.sea_sigma / tr.ARCMIN:.3g} arcmin rms")
    elif flex is not None and flex.bending_stiffness > 0.0:
        world.append(
            f"a sea-driven bend about y from the hull's bending stiffness (EI "
            f"{flex.bending_stiffness:.3g} N m^2)"
        )
    words = [("dynamic flexure: " + ", plus ".join(world)) if world else "no dynamic flexure"]
    if modelled and flex is not None:
        sigma, w0, zeta = flex.model()
        words.append(
            f"the filter's flexure model (6 states, second-order Gauss-Markov): sigma "
            f"{_vec(sigma, tr.ARCMIN, 'arcmin')}, w0 {_vec(w0, 1.0, 'rad/s')}, zeta "
            f"{_vec(zeta, 1.0, '', 2)}"
        )
    elif world:
        words.append("the flexure not modelled by the filter (no flexure states)")
    return words


def master_state_words(transfer) -> str:
    """The master's velocity error as filter states ("" where it is white noise)."""
    if transfer is None or not transfer.master_states:
        return ""
    return (
        "; the master's velocity error modelled by 3 first-order Gauss-Markov states (sigma "
        f"{_vec(transfer.master_velocity_sigma, 1e-3, 'mm/s', axes='N, E, D')}, correlation time "
        f"{transfer.master_velocity_correlation_time:g} s)"
    )


def header(fig, run, slave: dict, what: str) -> float:
    """Title (slave, matching, master, states) and the slave's configuration; returns the y below
    it."""
    name = slave["name"]
    spec, transfer = tr.slave_spec(run, name)
    matching = transfer.matching if transfer is not None else "n/a"
    master = transfer.master if transfer is not None else "n/a"
    states = tr.state_count(slave)
    dof = tr.dof_summary(run.t, tr.state_dof(run, slave))
    nonzero = f"{dof['single']}" if dof["single"] is not None else _range(*dof["range"])
    value = getattr(run, "label", None)  # a sweep value's ships (tr.ValueRun)
    plain(
        fig,
        0.05,
        0.965,
        f"Transfer alignment of slave '{name}': {what}"
        + (f" · value {run.index + 1} of {run.count}" if value is not None else ""),
        fontsize=13,
        weight="bold",
    )
    swept = (
        f"Sweep value {run.index + 1} of {run.count}: {', '.join(run.keys)} = {value}, ships "
        f"{run.ship0} to {run.ship1 - 1} alone (every statistic here is over this value's ships). "
        if value is not None
        else ""
    )
    plain(
        fig,
        0.05,
        0.945,
        f"{matching} matching · master: {master} · {plural(run.ships, 'ship')} · "
        f"{plural(states, 'filter state')}"
        + ("" if nonzero == f"{states}" else f", {nonzero} of nonzero variance"),
        fontsize=9,
        color="0.25",
    )
    link = (
        f"Link: {MATCHING_WORDS.get(matching, matching + ' matching')} every "
        f"{transfer.interval:g} s from {MASTER_WORDS.get(master, master)}"
        f"{master_state_words(transfer)}."
        if transfer is not None
        else "The stored scenario has no [transfer] table."
    )
    words = []
    if spec is not None:
        words.append(f"lever arm ({', '.join(f'{v:g}' for v in spec.lever_arm)}) m from the master")
        words.append(f"mounting misalignment {_vec(spec.mounting_sigma, DEG, 'deg')} (1 sigma)")
        if any(spec.static_flexure):
            words.append(f"static flexure {_vec(spec.static_flexure, tr.ARCMIN, 'arcmin')}")
        words += flexure_words(spec, bool(slave["flexure_states"]))
    slave_words = (" Slave: " + "; ".join(words) + ".") if words else ""
    return paragraph(fig, 0.05, 0.93, swept + link + slave_words, width=118)


def misalignment_page(fig, run, slave: dict) -> bool:
    name = slave["name"]
    ms = tr.misalignment_statistics(run, name)
    y = header(fig, run, slave, "misalignment")
    y = paragraph(
        fig,
        0.05,
        y,
        "Per slave axis: solid, the fleet RMS of the misalignment left after the filter's "
        "estimate (error/mis: the rotation from the estimated to the true constant "
        "misalignment, exact, not linearized); dashed, the fleet median of the filter's 1-sigma "
        "(sigma/mis); dotted, 3 x that median sigma. A consistent filter keeps 99.7% of the "
        "ships' |error| within 3 x their own sigma on each axis; each panel's title counts the "
        "ships beyond it at the last epoch. Log scale, arcmin. "
        f"Over {plural(ms['ships'], 'ship')}"
        + (
            f" ({plural(ms['nonfinite'], 'ship')} with a non-finite error or sigma left out)."
            if ms["nonfinite"]
            else "."
        ),
        width=118,
    )
    t, tlabel, _ = time_axis(run.t)
    top, bottom = y - 0.01, 0.06
    h = (top - bottom) / 3
    for k, a in enumerate(tr.AXES):
        ax = fig.add_axes([0.11, top - (k + 1) * h + 0.045, 0.84, h - 0.075])
        rms, sig = ms[a]["rms"] / tr.ARCMIN, ms[a]["sigma"] / tr.ARCMIN
        color = AXIS_COLORS[k]
        ax.plot(t, rms, color=color, lw=1.2, label="fleet RMS of the error")
        ax.plot(t, sig, "--", color="0.2", lw=0.9, label="median filter sigma")
        ax.plot(t, 3 * sig, ":", color="0.2", lw=0.9, label="3 x median filter sigma")
        ax.set_yscale("log")
        outside = ms[a]["outside"][-1]
        ax.set_title(
            f"mis_{a}: at t = {run.t[-1]:g} s RMS {rms[-1]:.3g} arcmin, median sigma "
            f"{sig[-1]:.3g} arcmin; ships beyond 3 x their own sigma: "
            f"{int(round(outside * ms['ships']))} of {ms['ships']}",
            fontsize=8,
        )
        ax.set_ylabel(f"mis_{a} (arcmin)", fontsize=8)
        ax.set_xlabel(tlabel, fontsize=8)
        log_axes(ax)
        if k == 0:
            ax.legend(fontsize=7, loc="upper right")
    return True


def _time(value: float, missing: str) -> str:
    return missing if not np.isfinite(value) else f"{value:g} s"


def accuracy_page(fig, run, slave: dict) -> bool:
    name = slave["name"]
    acc = tr.accuracy(run, name)
    ships = int(acc.finite.sum())
    y = header(fig, run, slave, "time to accuracy")
    dt = float(np.median(np.diff(run.t))) if run.t.size > 1 else 0.0
    y = paragraph(
        fig,
        0.05,
        y,
        "For each ship, the first epoch from which the misalignment left after the estimate "
        "stays below 1 arcmin (0.29 mrad) and below 1 mrad (3.44 arcmin) at every later epoch of "
        f"the run (to the {dt:g} s output interval; 'stays' is known only to the end of the run, "
        f"t = {acc.t_end:g} s): norm = |error/mis| over the three axes, x, y, z = each axis. "
        "Curves: the fraction of the ships that have reached it by each time (a curve that ends "
        "below 1: ships that do not reach it within the run). Table: the median and p95 are the "
        "times by which 50% and 95% of the ships have reached it (empirical quantiles, ships "
        "that never do ranked last); where fewer do, the table says so. Per ship: "
        f"transfer_{name}.csv."
        + (
            f" {plural(int((~acc.finite).sum()), 'ship')} with a non-finite error left out."
            if not acc.finite.all()
            else ""
        ),
        width=118,
    )
    t, tlabel, per = time_axis(run.t)
    for j, (label, _, _) in enumerate(tr.THRESHOLDS):
        ax = fig.add_axes([0.09 + j * 0.48, y - 0.33, 0.38, 0.28])
        for part, color in zip(tr.PARTS, ("black",) + AXIS_COLORS):
            times = acc.times[(label, part)][acc.finite]
            reached = np.sort(times[np.isfinite(times)]) / per
            frac = np.arange(1, reached.size + 1) / max(ships, 1)
            xs = np.concatenate([[t[0]], reached, [t[-1]]])
            ys = np.concatenate([[0.0], frac, [frac[-1] if frac.size else 0.0]])
            lw = 1.4 if part == "norm" else 0.9
            ax.step(xs, ys, where="post", color=color, lw=lw, label=part)
        ax.set_xlim(t[0], t[-1])
        ax.set_ylim(0, 1.05)
        ax.set_title(f"below {label} for good", fontsize=9)
        ax.set_xlabel(tlabel, fontsize=8)
        ax.set_ylabel("fraction of the ships", fontsize=8)
        lean_axes(ax)
        ax.legend(fontsize=7, loc="best")
    rows = []
    for label, _, _ in tr.THRESHOLDS:
        for part in tr.PARTS:
            r = acc.row(label, part)
            rows.append(
                [
                    label,
                    part,
                    f"{r['reached']} of {r['ships']}",
                    _time(r["p50"], "< 50% reach it"),
                    _time(r["p95"], "< 95% reach it"),
                    f"{r['never']}",
                ]
            )
    text_table(
        fig,
        0.09,
        y - 0.40,
        ["accuracy", "part", "ships reaching it", "median", "p95", "never within the run"],
        rows,
        [0.11, 0.08, 0.17, 0.15, 0.15, 0.18],
        fontsize=8,
        aligns="llrrrr",
    )
    return True


def _band_words(key: str, st: dict) -> str:
    tb, ab = st["bands"]["transient"], st["bands"]["after"]

    def missing(b):
        return f", {b['missing']} without a finite NEES" if b["missing"] else ""

    first = (
        f"in the first minute (0 < t <= {tr.TRANSIENT_S:g} s; t = 0, the initial covariance, "
        f"not counted) {tb['inside']} of {tb['epochs']} epochs inside, {tb['above']} above, "
        f"{tb['below']} below{missing(tb)}"
    )
    if ab["epochs"]:
        after = (
            f"after it {100 * ab['fraction']:.1f}% of {ab['epochs']} epochs inside "
            f"({ab['above']} above, {ab['below']} below{missing(ab)})"
        )
    elif ab["missing"]:
        after = f"after it no epoch with a finite NEES ({ab['missing']} without)"
    else:
        after = "the run ends within the first minute: no epochs after it"
    return f"{key}: {first}; {after}."


def nonfinite_words(ns: dict) -> str:
    parts = []
    for key in ("nees", "nees_mis"):
        st = ns[key]
        if not st["nonfinite"]:
            continue
        times = st["nonfinite_t"]
        shown = ", ".join(f"{v:g}" for v in times[:4]) + (" ..." if times.size > 4 else "")
        empty = int(np.sum(st["ships_at"] == 0))
        parts.append(
            f"{key} is not finite at {plural(st['nonfinite'], 'value')} (ship, epoch) at "
            f"{plural(times.size, 'epoch')} (t = {shown} s"
            + (f"; at {plural(empty, 'epoch')} for every ship" if empty else "")
            + ")"
        )
    if not parts:
        return ""
    return (
        "; ".join(parts)
        + ". There each epoch's mean is over the ships finite at it, against the band of that "
        "many ships; an epoch without any is not drawn or counted."
    )


def master_words(run) -> str:
    """For a master "ins": the master's own errors beside what the filter is told of them (its
    velocity error as white noise or as Gauss-Markov states, its attitude error in the attitude
    rows or only in the start, its gyro noise in the rate rows); "" for a perfect master."""
    values = tr.master_note_values(run)
    spec = scenario_of(run).transfer
    if values is None or spec is None:
        return ""
    arcsec = tr.ARCMIN / 60.0
    link_v = max(spec.link_velocity_noise[:2])
    if spec.master_states:
        told_v = max(spec.master_velocity_sigma[:2])
        told = "the sigma of those states"
        velocity = (
            "the master's velocity error as 3 first-order Gauss-Markov states (sigma "
            f"{_vec(spec.master_velocity_sigma, 1.0, 'm/s', axes='N, E, D')}, correlation time "
            f"{spec.master_velocity_correlation_time:g} s"
            + (
                "; an axis of sigma 0 has no variance and no part in the NEES"
                if min(spec.master_velocity_sigma) <= 0.0
                else ""
            )
            + f"), with the link's noise ({link_v:.3g} m/s per horizontal axis) as white "
            "measurement noise"
        )
    else:
        told_v = max(
            np.hypot(a, b)
            for a, b in zip(spec.link_velocity_noise[:2], spec.master_velocity_sigma[:2])
        )
        told = "what the filter is told"
        velocity = (
            "the master's velocity error only as white measurement noise, no states "
            f"({told_v:.3g} m/s per horizontal axis, link noise and master_velocity_sigma)"
        )
    if spec.matching == "velocity+attitude":
        told_a = max(
            np.hypot(a, b) for a, b in zip(spec.link_attitude_noise, spec.master_attitude_sigma)
        )
        attitude = (
            "its attitude error as white noise of the attitude rows, no states "
            f"({told_a / arcsec:.3g} arcsec per axis, link noise and master_attitude_sigma)"
        )
    else:
        attitude = (
            "its attitude error, without attitude rows, only in the start's attitude variance, "
            "no states (the slave starts from the master's attitude: master_attitude_sigma "
            f"{max(spec.master_attitude_sigma) / arcsec:.3g} arcsec)"
        )
    parts = [velocity, attitude]
    if spec.matching == "velocity+rate":
        parts.append(
            "its gyro's white noise in the rate rows' noise (with the slave's), no states for its "
            "gyro bias"
        )
    text = (
        "The master is the ship's INS: the slave is aligned to its solution, so the true errors "
        "of the slave's states (against the truth) carry the master's own errors. The filter "
        "models " + "; ".join(parts) + f". The master's own error at t = {run.t[-1]:g} s, "
        f"fleet RMS: velocity {values['vel_n']:.3g} m/s north, {values['vel_e']:.3g} m/s east; "
        f"attitude {values['att_n'] / arcsec:.3g}, {values['att_e'] / arcsec:.3g}, "
        f"{values['att_d'] / arcsec:.3g} arcsec (N, E, D)."
    )
    if max(values["vel_n"], values["vel_e"]) > 3 * told_v:
        text += (
            f" That velocity error is more than 3 x {told}: a NEES above the band then includes "
            "that mismatch of the tuning."
        )
    return text


def transient_words(run, slave: dict, ns: dict) -> str:
    """Words on the first minute, only where the run shows it: the fleet mean above the band in the
    first minute and inside after it (at least 95% of the epochs, none above), with an initial
    misalignment of 0.25 deg or more, the linearization transient of the filter (its model is
    first order in the misalignment it starts from)."""
    spec, _ = tr.slave_spec(run, slave["name"])
    if spec is None or max(spec.mounting_sigma) < 0.25 * DEG:
        return ""
    shown = []
    for key in ("nees", "nees_mis"):
        tb, ab = ns[key]["bands"]["transient"], ns[key]["bands"]["after"]
        if tb["above"] == 0 or not ab["epochs"] or ab["above"] or ab["fraction"] < 0.95:
            return ""
        st = ns[key]
        first = (run.t > 0) & (run.t <= tr.TRANSIENT_S)
        with np.errstate(invalid="ignore"):
            above = run.t[first & (st["mean"] > st["hi_at"])]
        shown.append(f"{key} until t = {above.max():g} s")
    return (
        "The fleet mean is above the band early in the first minute ("
        + ", ".join(shown)
        + ") and inside it after: the linearization transient of a filter that starts from a "
        f"{max(spec.mounting_sigma) / DEG:.3g} deg (1 sigma) initial misalignment, which its "
        "first-order error model does not describe until the estimate has taken most of it out."
    )


def nees_page(fig, run, slave: dict) -> bool:
    ns = tr.nees_statistics(run, slave)
    y = header(fig, run, slave, "consistency (NEES)")
    st = ns["nees"]
    n, states = st["ships"], st["states"]
    dof = dof_words(st)
    zero = tr.zero_variance_states(run, slave)
    rule = (
        f"over its states of nonzero variance (nees: of its {plural(states, 'state')} the "
        "kernel's NEES leaves out those whose variance is 0"
        + (f", here {', '.join(zero)}" if zero else ", here none")
        + ": dof = the count of states whose stored sigma is > 0, "
        + (
            f"{dof} at every ship and epoch after t = 0"
            if st["dof"] is not None
            else f"from {dof} over the ships and epochs after t = 0, each epoch's band that of "
            "the sum of its ships' dof"
        )
        + (
            f", {_range(*st['dof_t0'])} at t = 0"
            if st["dof_t0"] is not None and st["dof_t0"] != st["dof_range"]
            else ""
        )
        + ")"
    )
    fleet = (
        f"dof {dof}"
        if st["dof"] is not None
        else f"at t = {run.t[-1]:g} s, dof {st['dof_last']:.4g} on average over the ships"
    )
    text = (
        "NEES = e^T P^-1 e per ship and epoch (e: the true error of the filter's states), "
        f"{rule} and over its 3 misalignment states (nees_mis, their 3 x 3 block "
        f"of P), averaged over {plural(n, 'ship')}. A consistent filter's fleet mean lies in the "
        f"two-sided {100 * tr.LEVEL:g}% chi-square band of the mean of {n} (chi-square of "
        f"{n} x dof degrees of freedom, divided by {n}) at each epoch with probability "
        f"{tr.LEVEL:g}: "
        f"nees [{st['lo']:.4g}, {st['hi']:.4g}] ({fleet}), nees_mis "
        f"[{ns['nees_mis']['lo']:.4g}, {ns['nees_mis']['hi']:.4g}] (dof 3). "
        + " ".join(_band_words(k, ns[k]) for k in ("nees", "nees_mis"))
    )
    extra = nonfinite_words(ns)
    if extra:
        text += " " + extra
    y = paragraph(fig, 0.05, y, text, width=118)
    for note in (master_words(run), transient_words(run, slave, ns)):
        if note:
            y = paragraph(fig, 0.05, y, note, width=118, color="tab:blue")
    t, tlabel, _ = time_axis(run.t)
    top, bottom = y - 0.005, 0.06
    h = (top - bottom) / 2
    for k, key in enumerate(("nees", "nees_mis")):
        st = ns[key]
        ax = fig.add_axes([0.11, top - (k + 1) * h + 0.045, 0.84, h - 0.08])
        ax.fill_between(
            t, st["lo_at"], st["hi_at"], color="0.85", lw=0, label=f"{100 * tr.LEVEL:g}% band"
        )
        if st["dof"] is not None:
            ax.axhline(st["dof"], color="0.4", lw=0.8, label=f"dof = {st['dof']}")
        else:
            ax.plot(t, st["dof_at"], color="0.4", lw=0.8, label="dof (mean of the ships)")
        ax.plot(t, st["mean"], color="tab:red", lw=1.0, label=f"fleet-mean {key}")
        shown = np.concatenate(
            [st["mean"][np.isfinite(st["mean"])], [v for v in (st["lo"], st["hi"]) if v > 0]]
        )
        if shown.size and shown.min() > 0 and shown.max() / shown.min() > 20:  # wide: log scale
            ax.set_yscale("log")
        ab = st["bands"]["after"]
        states = (
            f"{plural(st['states'], 'state')}, dof {dof_words(st)}"
            if key == "nees" and dof_words(st) != f"{st['states']}"
            else f"{plural(st['states'], 'state')}"
        )
        ax.set_title(
            f"{key}: {states}"
            + (
                f"; after the first minute {100 * ab['fraction']:.1f}% of the epochs inside"
                if ab["epochs"]
                else "; no epochs after the first minute"
                if not ab["missing"]
                else "; no finite NEES after the first minute"
            ),
            fontsize=8,
        )
        ax.set_ylabel(key, fontsize=8)
        ax.set_xlabel(tlabel, fontsize=8)
        lean_axes(ax) if ax.get_yscale() == "linear" else log_axes(ax)
        ax.legend(fontsize=7, loc="upper right")
    return True


def transfer_pages(run) -> list:
    """Three pages per slave, in the order of the scenario's slaves ([] without slaves); a sweep
    run's three per slave and value (the first MAX_SWEEP_VALUES), each over that value's ships."""
    pages = []
    views = tr.value_runs(run)[:MAX_SWEEP_VALUES]
    for slave in tr.slaves(run):
        for view in views:
            tag = f"_value{view.index}" if view is not run else ""
            for kind, draw in (
                ("misalignment", misalignment_page),
                ("accuracy", accuracy_page),
                ("nees", nees_page),
            ):

                def page(fig, run, stats=None, slave=slave, draw=draw, view=view) -> bool:
                    return draw(fig, view, slave)

                page.__name__ = f"transfer_{kind}_page_{slave['name']}{tag}"
                pages.append(page)
    return pages
