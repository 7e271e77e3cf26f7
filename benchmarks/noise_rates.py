"""Single-thread cost of one update's white noise on the CPU: the six normal pairs (gyro and
accelerometer, both sub-samples) drawn one stream at a time (`normal_pair` six times) against all
six at once (`normal_lanes6`, whose lanes the compiler vectorizes). Same numbers both ways (checked
here bit for bit).

    python benchmarks/noise_rates.py [--ships 64] [--updates 4000] [--repeats 3]
"""

import argparse
import time

import numpy as np

from fleetins.engine.devices import warp

wp = warp()

from fleetins.kernels.rng import normal_pair  # noqa: E402

try:  # a tree before the native normals (to compare): its Warp-language normal_pair alone
    from fleetins.kernels.rng import normal_lanes6
except ImportError:
    normal_lanes6 = None
vec12d = wp.types.vector(length=12, dtype=wp.float64)

wp.set_module_options({"enable_backward": False})


@wp.kernel
def one_at_a_time(updates: int, key: wp.vec2ui, out: wp.array2d(dtype=wp.float64)):
    i = wp.tid()
    acc = vec12d()
    for k in range(updates):
        for j in range(6):
            p = normal_pair(key, wp.int64(i), wp.int64(k), wp.uint32(j))
            acc[2 * j] += p[0]
            acc[2 * j + 1] += p[1]
    for c in range(12):
        out[i, c] = acc[c]


def six_lanes_kernel():
    @wp.kernel
    def six_lanes(updates: int, key: wp.vec2ui, out: wp.array2d(dtype=wp.float64)):
        i = wp.tid()
        acc = vec12d()
        for k in range(updates):
            acc += normal_lanes6(key, wp.int64(i), wp.int64(k), wp.uint32(0))
        for c in range(12):
            out[i, c] = acc[c]

    return six_lanes


def ns_per_update(kernel, ships, updates, repeats):
    key = wp.vec2ui(0x9E3779B9, 0x7F4A7C15)
    out = wp.zeros((ships, 12), dtype=wp.float64, device="cpu")
    wp.launch(kernel, dim=ships, inputs=[2, key, out], device="cpu")
    best = float("inf")
    for _ in range(repeats):
        t = time.thread_time()
        wp.launch(kernel, dim=ships, inputs=[updates, key, out], device="cpu")
        best = min(best, time.thread_time() - t)
    return best / (ships * updates) * 1e9, out.numpy()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--ships", type=int, default=64)
    ap.add_argument("--updates", type=int, default=4000)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    single, s1 = ns_per_update(one_at_a_time, a.ships, a.updates, a.repeats)
    print(f"six normal pairs per update, one stream at a time: {single:.1f} ns (thread CPU time)")
    if normal_lanes6 is None:
        return 0
    lanes, s2 = ns_per_update(six_lanes_kernel(), a.ships, a.updates, a.repeats)
    same = np.array_equal(s1, s2)
    print(
        f"six normal pairs per update, normal_lanes6       : {lanes:.1f} ns  (same sums bit for "
        f"bit: {same})"
    )
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
