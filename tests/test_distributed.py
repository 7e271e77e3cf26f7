"""Dask shards: a local cluster gives the store a single process gives, bit for bit, and a worker
killed mid-run costs a retry, not data."""

import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from fleetins.engine import load_run, runner
from fleetins.engine.distributed import complete_run_dask
from fleetins.engine.scenario import load_scenario
from fleetins.engine.physics.channels import GROUP_CHANNELS
from fleetins.engine.store import SENSOR_FIELDS

ROOT = Path(__file__).resolve().parent.parent
distributed = pytest.importorskip("dask.distributed")


def scenario(ships=6, duration=10.0):
    return load_scenario(
        ROOT / "scenarios" / "cruise-moderate-sea.toml", ships=ships, duration=duration
    )


def stores_equal(a, b):
    ra, rb = load_run(a), load_run(b)
    for group, channels in GROUP_CHANNELS.items():
        for ch in channels:
            x, y = ra.root[f"{group}/{ch}"][...], rb.root[f"{group}/{ch}"][...]
            assert np.all(np.isfinite(x)), (group, ch)
            assert np.array_equal(x, y), (group, ch)
    for name in SENSOR_FIELDS:
        assert np.array_equal(ra.sensors[name], rb.sensors[name]), name


def test_local_cluster_matches_single_process(tmp_path):
    sc = scenario()
    single = runner.run_fleet(sc, tmp_path / "single", device="cpu", progress=False)
    writer = runner.create_run(
        sc,
        tmp_path / "dask",
        runner.RunRequest(overrides={"ships": 6, "duration": 10.0, "seed": sc.seed}),
        device="cpu",
        shard_ships=2,
    )
    complete_run_dask(writer.run_dir, workers=2, progress=False)
    meta = load_run(tmp_path / "dask").meta
    assert meta["executor"] == "dask" and meta["shards"] == 3
    stores_equal(single, tmp_path / "dask")


def test_killed_worker_shard_is_retried(tmp_path):
    sc = scenario(ships=8, duration=300.0)
    reference = runner.run_fleet(sc, tmp_path / "ref", device="cpu", progress=False)
    writer = runner.create_run(
        sc,
        tmp_path / "run",
        runner.RunRequest(overrides={"ships": 8, "duration": 300.0, "seed": sc.seed}),
        device="cpu",
        shard_ships=1,
    )
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    )
    killed = []
    try:

        def kill_one_worker_mid_run():
            markers = writer.run_dir / "shards"
            deadline = time.time() + 120
            while time.time() < deadline and not list(markers.glob("*.done")):
                time.sleep(0.05)
            with distributed.Client(cluster.scheduler_address) as c:
                pids = c.run(os.getpid)
            pid = sorted(pids.values())[0]
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

        killer = threading.Thread(target=kill_one_worker_mid_run)
        killer.start()
        complete_run_dask(writer.run_dir, scheduler=cluster.scheduler_address, progress=False)
        killer.join()
    finally:
        cluster.close()
    assert killed
    assert len(list((writer.run_dir / "shards").glob("*.done"))) == 8
    stores_equal(reference, writer.run_dir)
