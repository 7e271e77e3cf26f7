"""Shards as Dask tasks: `fleetins run ... --workers N` (local cluster) or `--scheduler ADDRESS`
(existing one).

Each task is `compute_shard(run_dir, shard, device)`: a pure function of the stored scenario, seed
and the shard's ship range that writes its own Zarr region and its completion marker. Nothing but
the run path and the shard index travels to the workers; results travel back only as small dicts. A
task whose worker dies is rescheduled by the scheduler (`retries`), and because a shard is
deterministic and writes whole chunks, a re-run rewrites the same bytes. The client process holds
the run's lock for the whole run; the workers write under it.

Security: Dask's comms deserialise with pickle, so a scheduler and its workers can run any code on
the client and the other way round: connect only to a scheduler you trust. A plain `tcp://` address
has neither encryption nor authentication; a `tls://` scheduler is reached with the TLS settings of
`connect(security=...)` (`--tls-ca-file`, `--tls-cert`, `--tls-key`) or of the Dask configuration
(`distributed.comm.tls.*`). The local cluster of `--workers` listens on 127.0.0.1 only and has no
dashboard."""

from __future__ import annotations

import logging
import time
from pathlib import Path

from .devices import load_kernels
from .errors import RunError
from .progress import Progress
from .runner import RunInterrupted, scenario_for, simulate_shard
from .store import RunWriter

SCHEDULER_TIMEOUT = 10.0  # s to reach a scheduler before giving up
LOCAL_HOST = "127.0.0.1"


def compute_shard(
    run_dir: str, shard: int, device: str = "cpu", threads: int | None = None
) -> dict:
    """Worker-side task. Opens the store itself; skips a shard that another attempt already
    completed."""
    writer = RunWriter(run_dir)
    if writer.marker(shard).exists():
        return {"shard": shard, "skipped": True}
    sc = scenario_for(writer.meta, run_dir)
    load_kernels([device])
    return simulate_shard(sc, writer, shard, device)


def security(ca_file: str | None = None, cert: str | None = None, key: str | None = None):
    """Dask TLS settings from files (None when none is given: then Dask's configuration applies)."""
    given = {"--tls-ca-file": ca_file, "--tls-cert": cert, "--tls-key": key}
    if not any(given.values()):
        return None
    for option, path in given.items():
        if path is not None and not Path(path).is_file():
            raise RunError(f"{option} {path}: no such file")
    if not ca_file or not cert:
        raise RunError(
            "--tls-ca-file and --tls-cert are both needed for a TLS scheduler (--tls-key when "
            "the key "
            "is not in the certificate file)"
        )
    from distributed.security import Security

    return Security(
        tls_ca_file=ca_file, tls_client_cert=cert, tls_client_key=key, require_encryption=True
    )


def check_options(workers: int | None, scheduler: str | None) -> None:
    if workers is not None and scheduler:
        raise RunError(
            "--workers and --scheduler: give one (a local cluster, or an existing scheduler)"
        )
    if workers is not None and workers < 1:
        raise RunError(
            f"--workers {workers}: must be >= 1 (leave it out to run the shards in this process)"
        )
    if scheduler is not None and not scheduler.strip():
        raise RunError("--scheduler: empty address")


def connect(
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    security_=None,
    timeout: float = SCHEDULER_TIMEOUT,
):
    """(client, cluster or None): a local cluster of `workers` single-threaded processes on
    127.0.0.1, or a client of the scheduler at `scheduler` (refused after `timeout` s)."""
    check_options(workers, scheduler)
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError as exc:  # pragma: no cover - dask is a declared dependency
        raise RunError(f"--workers/--scheduler need dask.distributed ({exc})") from None
    if scheduler:
        try:
            client = Client(scheduler, timeout=timeout, security=security_)
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise RunError(
                f"--scheduler {scheduler}: cannot connect within {timeout:g} s ({reason})"
            ) from None
        return client, None
    # one single-threaded worker process per requested worker: Warp's CPU launch is serial per
    # thread
    cluster = LocalCluster(
        n_workers=workers or 1,
        threads_per_worker=1,
        processes=True,
        host=LOCAL_HOST,
        dashboard_address=None,
        silence_logs=logging.ERROR,
    )
    return Client(cluster), cluster


def complete_run_dask(
    run,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    device: str | None = None,
    progress: bool = True,
    retries: int = 3,
    client=None,
    security_=None,
) -> Path:
    """Compute the missing shards of a run as Dask tasks and mark it complete. `run` is a run
    directory (its lock is taken for the call) or a RunWriter that holds it; `client` an already
    connected client (else one is made by `connect` and closed at the end)."""
    if isinstance(run, RunWriter):
        return _complete(run, workers, scheduler, device, progress, retries, client, security_)
    check_options(workers, scheduler)
    with RunWriter(Path(run).resolve(), lock=True) as writer:
        return _complete(writer, workers, scheduler, device, progress, retries, client, security_)


def _complete(
    writer: RunWriter, workers, scheduler, device, progress, retries, client, security_
) -> Path:
    from dask.distributed import as_completed

    run_dir = Path(writer.where).resolve()  # where the held directory is now
    device = device or "cpu"
    todo = sorted(set(range(len(writer.shards))) - writer.done_shards())
    own = client is None
    cluster = None
    if own:
        client, cluster = connect(workers=workers, scheduler=scheduler, security_=security_)
    started = time.perf_counter()
    futures = []
    interrupted = False
    try:
        bar = Progress(
            sum(writer.shards[s][1] - writer.shards[s][0] for s in todo), enabled=progress
        )
        try:
            futures = [
                client.submit(
                    compute_shard,
                    str(run_dir),
                    s,
                    device,
                    key=f"fleetins-shard-{s}-{run_dir}",
                    retries=retries,
                    pure=False,
                )
                for s in todo
            ]
            for fut in as_completed(futures):
                info = fut.result()
                s = info["shard"]
                bar(writer.shards[s][1] - writer.shards[s][0])
        except BaseException:
            client.cancel(futures)
            raise
        finally:
            bar.close()
    except KeyboardInterrupt:
        interrupted = (
            True  # the local cluster's workers end with it; their shards in flight have no marker
        )
    finally:
        if own:
            client.close()
            if cluster is not None:
                cluster.close()
    summary = dict(
        wall_seconds=round(time.perf_counter() - started, 3),
        shards_computed_last=len(todo),
        executor="dask",
        dask_workers=workers,
        dask_scheduler=scheduler,
    )
    if interrupted:
        done = len(writer.done_shards())
        complete = done == len(writer.shards)
        if complete:
            writer.finish(**summary)
        raise RunInterrupted(done, len(writer.shards), complete, "were cancelled")
    writer.finish(**summary)
    return run_dir
