"""Progress and background writing: a one-line progress bar, and store writes on a thread of their
own so that the next time chunk computes meanwhile."""

from __future__ import annotations

import queue
import sys
import threading
import time


class Progress:
    """A one-line progress bar on stderr (ship-steps done of the total)."""

    def __init__(self, total: int, enabled: bool = True, stream=None):
        self.total, self.done, self.enabled = max(1, total), 0, enabled
        self.stream = (
            sys.stderr if stream is None else stream
        )  # the stderr of now, not of the import
        self.start = time.perf_counter()
        self.lock = threading.Lock()
        self.last = 0.0

    def __call__(self, n: int) -> None:
        with self.lock:
            self.done += n
            now = time.perf_counter()
            if self.enabled and (now - self.last > 0.5 or self.done >= self.total):
                self.last = now
                frac = min(1.0, self.done / self.total)
                rate = self.done / max(now - self.start, 1e-9)
                bar = "#" * int(30 * frac)
                self.stream.write(
                    f"\r[{bar:<30}] {100 * frac:5.1f}%  {rate:.3g} ship-steps/s  "
                    f"{now - self.start:6.1f} s"
                )
                self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.enabled = False
            self.stream.write("\n")
            self.stream.flush()


class BackgroundWriter:
    """Writes on a thread of their own, in the order submitted (a shard's recorded increments, whose
    launches can share a Zarr chunk), so that the next chunk computes meanwhile. The queue holds at
    most two pending chunks, which keeps memory bounded; errors surface at `close`. `abandon` (a
    shard that stops or fails) skips what is still queued and ends the thread."""

    def __init__(self):
        self.queue = queue.Queue(maxsize=2)
        self.error = None
        self.abandoned = False
        self.thread = threading.Thread(target=self._work, daemon=True)
        self.thread.start()

    def _work(self):
        while True:
            item = self.queue.get()
            if item is None:
                return
            if self.error is None and not self.abandoned:
                try:
                    item[0](*item[1:])
                except BaseException as exc:  # re-raised in the shard's thread by close()
                    self.error = exc

    def submit(self, fn, *args):
        if self.error is not None:
            raise self.error
        self.queue.put((fn, *args))

    def close(self):
        self.queue.put(None)
        self.thread.join()
        if self.error is not None:
            raise self.error

    def abandon(self):
        """End the thread without the writes still queued (the one in progress completes) and
        without raising."""
        self.abandoned = True
        self.queue.put(None)
        self.thread.join()
