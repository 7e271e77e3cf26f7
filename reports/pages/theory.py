"""The theory page: the fleet's Monte Carlo sample sigma against the linear theory's sigma with the
chi-square band of its sample size (theory.chi2_band)."""

from __future__ import annotations


import numpy as np


from fleetins.engine.physics.linear_error import CHANNELS

from ..theory import chi2_band, compare
from ..validation import sample_sigma
from ..draw import ARCSEC, time_axis


# channel -> (factor from SI, unit label)
CHANNEL_DISPLAY = {
    **{
        ch: (1.0 / ARCSEC, "arcsec")
        for ch in ("att_n", "att_e", "att_d", "roll", "pitch", "heading")
    },
    **{ch: (1.0, "m/s") for ch in ("vel_n", "vel_e", "vel_d")},
    **{ch: (1.0, "m") for ch in ("pos_n", "pos_e", "pos_d")},
}


def draw_theory_page(
    fig, t, sample_sigma, sigma_pred, n_ships, channels=CHANNELS, level: float = 0.99
):
    """Grid of MC sample sigma vs predicted sigma with the chi-square band, one panel per
    channel."""
    channels = [ch for ch in channels if ch in sample_sigma and ch in sigma_pred]
    t = np.asarray(t, float)
    summary = compare(sample_sigma, sigma_pred, n_ships, level, t=t)
    ncols = 3 if len(channels) > 4 else max(len(channels), 1)
    nrows = int(np.ceil(len(channels) / ncols)) or 1
    axes = fig.subplots(nrows, ncols, squeeze=False, sharex=True)
    th, tlabel, _ = time_axis(t)
    for ax, ch in zip(axes.flat, channels):
        _draw_channel(ax, th, ch, sample_sigma[ch], sigma_pred[ch], n_ships, level, summary[ch])
    if channels:
        axes.flat[0].legend(fontsize=7, loc="upper left")
    for ax in list(axes.flat)[len(channels) :]:
        ax.set_visible(False)
    for col in range(ncols):  # the lowest drawn panel of each column carries the time axis
        shown = [ax for ax in axes[:, col] if ax.get_visible()]
        if shown:
            shown[-1].set_xlabel(tlabel, fontsize=8)
            shown[-1].tick_params(labelbottom=True)
    fig.suptitle(
        f"Monte Carlo sample sigma ({n_ships} ships) vs linear covariance, {100 * level:g}% "
        "chi-square band",
        fontsize=11,
    )
    fig.text(
        0.5,
        0.945,
        "If the fleet's errors are normal with the predicted sigma, the sample std lies in the "
        f"band with probability {level:g} at each epoch;\n'inside' counts the epochs (t > 0) "
        "where it does",
        ha="center",
        va="top",
        fontsize=7,
        color="0.3",
    )
    fig.subplots_adjust(left=0.09, right=0.98, top=0.9, bottom=0.07, hspace=0.3, wspace=0.35)
    return fig


def _draw_channel(ax, t, ch, sample, pred, n_ships, level, summary):
    scale, unit = CHANNEL_DISPLAY.get(ch, (1.0, ""))
    lo, hi = chi2_band(n_ships, np.asarray(pred, float), level)
    ax.fill_between(t, lo * scale, hi * scale, color="tab:blue", alpha=0.2, lw=0, label="band")
    ax.plot(t, np.asarray(pred, float) * scale, color="tab:blue", lw=1.2, label="predicted")
    ax.plot(t, np.asarray(sample, float) * scale, color="tab:red", lw=0.9, label="MC sample")
    frac = summary["fraction_inside"]
    ax.set_title(f"{ch}: {'n/a' if np.isnan(frac) else f'{100 * frac:.1f}%'} inside", fontsize=9)
    ax.set_ylabel(f"sigma [{unit}]", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(alpha=0.3)
    ax.locator_params(nbins=5)


def theory_page(fig, run, stats=None) -> bool:
    """Monte Carlo sample sigma against the linear theory's sigma with its chi-square band (fleets
    of >= 2)."""
    if stats is None or stats.finite_ships < 2:
        return False
    pred = stats.prediction
    if pred is None:
        return False
    channels = [ch for ch in CHANNELS if ch not in stats.held]
    draw_theory_page(
        fig,
        run.t,
        sample_sigma(run, stats),
        pred.sigma_dict(),
        stats.finite_ships,
        channels=channels,
    )
    return True
