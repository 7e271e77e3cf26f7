"""Streaming fleet statistics (fleetins.reports.stats): blocks of epochs within a memory budget give
exactly the numbers of numpy over whole (ships, epochs) arrays."""

from __future__ import annotations

import dataclasses
import tracemalloc

import numpy as np
import pytest

from fleetins.engine.cli import main as cli_main
from fleetins.engine.physics.channels import ERROR_CHANNELS
from fleetins.engine.store import RunWriter, load_run
from fleetins.reports import stats as stats_mod
from fleetins.reports.stats import (
    CHANNELS,
    EPOCH_STATS,
    SAMPLE_SHIPS,
    block_widths,
    epoch_blocks,
    fleet_statistics,
    plan_blocks,
)

from test_reports import meta_for, schuler_fleet, write_run

T = (
    np.arange(121) * 30.0
)  # write_run chunks 121 // 2 = 60 epochs: chunk-wide blocks leave one epoch over
# 37 ships, 2 workers: an epoch of the 3 read buffers takes 3 x 296 bytes, of the 4 compute buffers
# 4 x 296
BUDGETS = {
    "tiny": 1,  # blocks of 2 epochs, the last widened back over its predecessor
    "sub-chunk": 40_000,  # read blocks of 23 epochs, compute blocks of 16 and 7
    "chunk": 296
    * (3 * 60 + 4 * 16),  # read blocks of one chunk, compute blocks of 16 and narrower ones
    "default": None,  # the whole run in one block
}


def damaged_fleet(ships: int = 37) -> dict:
    errors = schuler_fleet(ships, T, seed=4)
    errors["vel_e"][5, 20] = np.nan
    errors["heading"][9, -1] = np.inf
    errors["pos_e"][0, 70] = -np.inf  # ship 0 is not a sample ship: the samples start at ship 1
    errors["att_n"][12] = -0.0  # max |error| +0.0, as np.abs gives
    errors["roll"][13, 3:] = np.nan  # NaN ignored in max |error|
    return errors


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("streaming")
    return {
        "finite": write_run(root / "finite", T, schuler_fleet(37, T), shard_ships=37),
        "damaged": write_run(root / "damaged", T, damaged_fleet(), shard_ships=37),
    }


def numpy_reference(run) -> dict:
    """The statistics written as plain numpy calls over the whole arrays."""
    errors = {ch: run.error[ch] for ch in ERROR_CHANNELS}
    errors["horiz"] = np.hypot(errors["pos_n"], errors["pos_e"])
    finite = np.logical_and.reduce([np.isfinite(x).all(axis=1) for x in errors.values()])
    samples = np.flatnonzero(finite)[:SAMPLE_SHIPS]
    channels = {}
    for ch, x in errors.items():
        kept, a = x[finite], np.abs(x[finite])
        channels[ch] = {
            "mean": kept.mean(axis=0),
            "std": kept.std(axis=0, ddof=1),
            "rms": np.sqrt(np.mean(kept**2, axis=0)),
            "p50": np.percentile(a, 50, axis=0, method="linear"),
            "p95": np.percentile(a, 95, axis=0, method="linear"),
            "p99": np.percentile(a, 99, axis=0, method="linear"),
            "max": a.max(axis=0),
            "final": x[:, -1],
            "maxabs": np.fmax.reduce(np.abs(x), axis=1),
            "samples": x[samples],
        }
    return {"finite": finite, "samples": samples, "channels": channels}


def assert_bits_equal(actual, expected, what):
    actual, expected = np.asarray(actual), np.asarray(expected)
    assert actual.dtype == expected.dtype and actual.shape == expected.shape, what
    np.testing.assert_array_equal(actual, expected, err_msg=what, strict=True)
    assert actual.tobytes() == expected.tobytes(), (
        f"{what}: same values, different bits (sign of 0 or NaN)"
    )


@pytest.mark.parametrize("budget", BUDGETS.values(), ids=BUDGETS.keys())
@pytest.mark.parametrize("name", ["finite", "damaged"])
def test_blocked_statistics_equal_numpy_exactly(runs, name, budget):
    run = load_run(runs[name])
    stats, expected = fleet_statistics(run, memory_budget=budget), numpy_reference(run)
    assert_bits_equal(stats.finite, expected["finite"], "finite")
    assert_bits_equal(stats.sample_ships, expected["samples"], "sample_ships")
    assert stats.finite_ships == (37 if name == "finite" else 33)
    for ch in CHANNELS:
        for field in EPOCH_STATS + ("final", "maxabs", "samples"):
            assert_bits_equal(
                getattr(stats[ch], field), expected["channels"][ch][field], f"{name} {ch}.{field}"
            )


def test_block_plans_of_the_budgets(runs):
    run = load_run(runs["finite"])
    plans = {
        key: plan_blocks(run, budget or stats_mod.DEFAULT_MEMORY_BUDGET, 2)
        for key, budget in BUDGETS.items()
    }
    widths = {key: [b.stop - b.start for b in plan.read] for key, plan in plans.items()}
    assert widths["tiny"] == [2] * 61 and plans["tiny"].read[-1] == slice(119, 121)
    assert widths["sub-chunk"] == [23] * 5 + [6] and plans["sub-chunk"].compute == 16
    assert [p.stop - p.start for p, _ in plans["sub-chunk"].parts(slice(0, 23))] == [16, 7]
    assert widths["chunk"] == [60, 60, 2] and plans["chunk"].compute == 16
    assert widths["default"] == [121]


@pytest.mark.parametrize(
    "ships,epochs,chunk",
    [
        (37, 121, 60),
        (100_000, 1451, 128),
        (10_000, 1451, 1451),
        (40_000, 1451, 1451),
        (3, 1, 1),
        (5, 2, 1),
    ],
)
def test_blocks_fit_the_budget_and_cover_every_epoch(ships, epochs, chunk):
    for budget in (1, 10_000, 1 << 20, 64 << 20, 512 << 20, 8 << 30):
        read, compute = block_widths(ships, epochs, chunk, budget, reads=3, computes=4)
        if read >= chunk and read < epochs:
            assert read % chunk == 0
        if budget >= 8 * ships * (3 + 4) * 2:  # room for blocks of the minimum width
            assert 8 * ships * (3 * read + 4 * compute) <= budget
        for width in (read, compute):
            blocks = epoch_blocks(epochs, width)
            assert blocks[0].start == 0 and blocks[-1].stop == epochs
            assert all(b.start <= a.stop < b.stop for a, b in zip(blocks, blocks[1:]))
            assert min(b.stop - b.start for b in blocks) >= min(2, epochs)


def test_default_budget_reads_a_100k_ship_cpu_run_in_chunk_blocks():
    """The runner's CPU stores chunk 128 epochs."""
    read, compute = block_widths(
        100_000, 1451, 128, stats_mod.DEFAULT_MEMORY_BUDGET, reads=3, computes=4
    )
    assert (read, compute) == (128, 16)


def test_results_do_not_depend_on_budget_or_workers(runs):
    run = load_run(runs["damaged"])
    reference = fleet_statistics(run)
    for budget, workers in ((40_000, 1), (BUDGETS["chunk"], 2), (10_000_000, 1)):
        stats = fleet_statistics(run, workers=workers, memory_budget=budget)
        for ch in CHANNELS:
            for field in dataclasses.fields(stats[ch]):
                assert_bits_equal(
                    getattr(stats[ch], field.name), getattr(reference[ch], field.name), field.name
                )
        assert_bits_equal(stats.diverged, reference.diverged, "diverged")


def noise_run(run_dir, ships: int, epochs: int, *, shard_ships: int, epoch_chunk: int):
    t = np.arange(epochs) * 10.0
    writer = RunWriter.create(
        run_dir, meta_for(ships, t), t=t, shard_ships=shard_ships, epoch_chunk=epoch_chunk
    )
    rng = np.random.default_rng(3)
    for shard, (a, b) in enumerate(writer.shards):
        writer.write_epochs(
            a, 0, {"error": {ch: rng.standard_normal((b - a, epochs)) for ch in ERROR_CHANNELS}}
        )
        writer.mark_done(shard, {})
    writer.finish()
    return load_run(run_dir)


def test_memory_is_bounded_by_the_budget_not_by_the_run(tmp_path):
    """Peak traced allocations stay below one (ships, epochs) channel (the whole-array code held up
    to five): the 3 MiB of buffers, Zarr's few decoded chunks and the per-ship results."""
    ships, epochs = 6000, 240
    run = noise_run(tmp_path / "run", ships, epochs, shard_ships=2000, epoch_chunk=8)
    tracemalloc.start()
    try:
        fleet_statistics(run, memory_budget=3 << 20)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 8 * ships * epochs, peak


def test_memory_option_of_the_report_commands(runs, tmp_path, capsys, monkeypatch):
    import fleetins.reports.generate as generate

    budgets = []

    def spy(run, **kwargs):
        budgets.append(kwargs["memory_budget"])
        return fleet_statistics(run, **kwargs)

    monkeypatch.setattr(generate, "fleet_statistics", spy)
    assert (
        cli_main(["report", str(runs["finite"]), "--out", str(tmp_path / "cli"), "--memory", "3"])
        == 0
    )
    assert budgets == [3 << 20] and (tmp_path / "cli" / "report.pdf").exists()
    assert cli_main(["report", str(runs["finite"]), "--memory", "0"]) == 2
    assert "--memory" in capsys.readouterr().err
    assert generate.parse_args([str(runs["finite"]), "--memory", "64"]).memory == 64 << 20
    assert generate.parse_args([str(runs["finite"])]).memory is None
    for bad in ("0", "-5", "1.5"):
        with pytest.raises(SystemExit):
            generate.parse_args([str(runs["finite"]), "--memory", bad])
    with pytest.raises(ValueError, match="memory budget"):
        fleet_statistics(load_run(runs["finite"]), memory_budget=0)


def test_a_runaway_free_vertical_channel_is_flagged_diverged():
    """A free vertical channel 111 km off (the issue's case) is a diverged ship in the report, as in
    the engine."""
    from fleetins.reports.stats import ChannelStats, diverged_ships

    n = 4
    channels = {}
    for ch in CHANNELS:
        c = ChannelStats.__new__(ChannelStats)
        c.maxabs = np.zeros(n)
        c.final = np.zeros(n)
        channels[ch] = c
    channels["pos_d"].maxabs[2] = 111e3
    channels["horiz"].final[:] = 1.0
    assert list(np.flatnonzero(diverged_ships(channels, np.ones(n, bool)))) == [2]


def test_divergence_is_judged_over_the_whole_run_not_against_the_final_epoch():
    """An aided fleet whose error comes back to 0.4 m at the end after 30 m in an outage is not
    diverged (the issue's ferry: 18 of 20 normal ships were flagged against 1000 x the median final
    error); a ship past 100 x the linear theory's largest 2DRMS is."""
    from fleetins.reports.stats import ChannelStats, diverged_ships, theory_diverged

    n = 20
    channels = {}
    for ch in CHANNELS:
        c = ChannelStats.__new__(ChannelStats)
        c.maxabs = np.zeros(n)
        c.final = np.zeros(n)
        channels[ch] = c
    channels["horiz"].final[:] = 0.4e-3  # tiny final errors, normal ones mid-run
    channels["horiz"].maxabs[:] = np.linspace(20.0, 30.0, n)
    assert not diverged_ships(channels, np.ones(n, bool)).any()
    theory = np.linspace(0.0, 5.0, 50)  # largest 2DRMS 5 m: limit 500 m
    horiz = channels["horiz"].maxabs.copy()
    horiz[4] = 501.0
    assert np.flatnonzero(theory_diverged(horiz, theory)).tolist() == [4]
    assert not theory_diverged(horiz, np.zeros(50)).any()  # an error-free theory judges nothing
