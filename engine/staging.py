"""Host staging of a shard's epoch chunks and their store writes on a pool of threads.

    device epoch buffer --(async copy, pinned memory on a GPU)--> staging buffer k % 2 --(one task
    per channel: transpose to (ships, epochs), longitude wrap, compression, write)--> store chunk

Two staging buffers: while the writes of store chunk k run, the device computes chunk k + 1 into the
other one; chunk k + 2 waits for the writes of chunk k before it reuses its buffer, so host memory
stays bounded at two chunks. Every channel of a store chunk is one Zarr chunk written whole by one
task, so no two tasks ever touch the same chunk file."""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from .devices import warp
from .physics.channels import OUTPUT_CHANNELS, epoch_channels

_WRAPPED = {
    k for k, ch in enumerate(OUTPUT_CHANNELS) if ch.name == "lon" and ch.group in ("truth", "nav")
}


def wrap_longitude(lon: np.ndarray) -> np.ndarray:
    """Longitudes outside [-pi, pi] wrapped into it, in place; values inside are left bit for
    bit."""
    out = (lon > math.pi) | (lon < -math.pi)
    if out.any():
        lon[out] = np.remainder(lon[out] + math.pi, 2.0 * math.pi) - math.pi
    return lon


def store_block(buf: np.ndarray, c: int) -> np.ndarray:
    """Channel c of a (channels, epochs, ships) buffer as the store's (ships, epochs) block, a new
    array; stored longitudes (truth, nav) are wrapped into [-pi, pi] (the kernels carry them
    unwrapped)."""
    values = np.array(buf[c].T, order="C", copy=True)
    if c in _WRAPPED:
        wrap_longitude(values)
    return values


def write_threads(device: str) -> int:
    """Writer threads of one shard: a GPU shard has the host's cores to itself; CPU shards share
    them with the kernels (one shard per core), so each gets two."""
    return 2 if device == "cpu" else max(2, min(32, os.cpu_count() or 2))


class ChunkStager:
    """The two staging buffers of one shard and the pool that writes their store chunks (see the
    module doc)."""

    def __init__(
        self,
        writer,
        ship0: int,
        shape: tuple[int, int, int],
        device: str,
        threads: int | None = None,
    ):
        wp = warp()
        self.writer, self.ship0 = writer, int(ship0)
        self.channels = [path for path, _ in epoch_channels(writer.meta)]
        pinned = device != "cpu"
        self.arrays = [
            wp.empty(shape, dtype=wp.float64, device="cpu", pinned=pinned) for _ in range(2)
        ]
        self.buffers = [a.numpy() for a in self.arrays]  # views of the (pinned) host memory
        self.pending: list[list] = [[], []]
        self.pool = ThreadPoolExecutor(
            max_workers=threads or write_threads(device), thread_name_prefix="fleetins-store"
        )

    def buffer(self, k: int):
        """(warp array, numpy view) of the staging buffer of store chunk k, once the writes of chunk
        k - 2 that used it are done (their errors raise here)."""
        self._drain(k % 2)
        return self.arrays[k % 2], self.buffers[k % 2]

    def submit(self, k: int, epoch0: int, n_epochs: int) -> None:
        """Write epochs [0, n_epochs) of chunk k's buffer to the store at epoch0, one task per
        channel."""
        buf = self.buffers[k % 2]
        for c, path in enumerate(self.channels[: buf.shape[0]]):
            self.pending[k % 2].append(
                self.pool.submit(self._write, buf, c, path, epoch0, n_epochs)
            )

    def _write(self, buf, c, name, epoch0, n_epochs):
        self.writer.write_channel(name, self.ship0, epoch0, store_block(buf[:, :n_epochs], c))

    def _drain(self, slot: int) -> None:
        futures, self.pending[slot] = self.pending[slot], []
        error = None
        for f in futures:
            exc = f.exception()
            if exc is not None and error is None:
                error = exc
        if error is not None:
            raise error

    def close(self) -> None:
        """Wait for every write; the first error raises."""
        try:
            self._drain(0)
            self._drain(1)
        finally:
            self.pool.shutdown(wait=True)

    def abandon(self) -> None:
        """Drop the writes not yet started (those in progress complete) and end the pool, raising
        nothing."""
        for slot in (0, 1):
            for f in self.pending[slot]:
                f.cancel()
            self.pending[slot] = []
        self.pool.shutdown(wait=True, cancel_futures=True)
