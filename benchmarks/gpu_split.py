"""Per-ship truth split from the navigation on one GPU, kernel only: is it faster than the fused
kernel?

    python benchmarks/gpu_split.py [--ships 131072] [--steps 2000] [--blocks 100,250]

The fused per-ship kernel (`fleet_advance`) holds the truth and the INS of a ship in one thread at
255 registers with spills. The variant here splits every time block of B updates into two launches:
`truth_block` (one thread per ship: the product's true_update for the fleet's kind of motion,
writing each update's true increments, h and v_D, and the epoch truth, to device memory, ship the
fastest index) and the product's advance kernel with its "precomputed" truth stage
(kernels/fleet.py `Variant`), which reads its ship's own truth there. Both come from the product's
code, so the work is the same; only registers and memory traffic differ. Prints one JSON line per
block size: the rates of each half and of the pair, the fused kernel's rate from the same initial
state, and the largest difference between their epoch buffers. `--device cpu` runs it on the CPU.
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import warp as wp

sys.path.insert(0, str(Path(__file__).resolve().parent))

from gpu_check import ROOT, median_rate, started_fleet  # noqa: E402
from fleetins.engine.scenario import load_scenario  # noqa: E402
from fleetins.kernels.fleet import (  # noqa: E402
    PRECOMPUTED,
    SHARED_EPOCH as EPOCH,
    SHARED_STEP as STEP,
    ShipTruth,
    Variant,
    advance_kernel_of,
    true_update_for,
)
from fleetins.kernels.trajectory import Motion, TruthState  # noqa: E402


def truth_block_kernel(kind):
    """truth_block for the fleet's MotionKind: the same truth function as the fused per-ship
    kernel."""
    true_update = true_update_for(kind)

    def truth_block(
        motion: Motion,
        truth_states: wp.array(dtype=TruthState),
        step0: wp.int64,
        n_steps: wp.int32,
        j0: wp.int32,
        output_every: wp.int32,
        hs: wp.float64,
        steps: wp.array3d(dtype=wp.float64),
        epochs: wp.array3d(dtype=wp.float64),
    ):
        i = wp.tid()
        st = truth_states[i]
        for j in range(n_steps):
            step = step0 + wp.int64(j)
            st, inc = wp.static(true_update)(motion, i, st, step, hs)
            for a in range(3):
                steps[j, a, i] = inc.dtheta1[a]
                steps[j, 3 + a, i] = inc.dtheta2[a]
                steps[j, 6 + a, i] = inc.dv1[a]
                steps[j, 9 + a, i] = inc.dv2[a]
            steps[j, 12, i] = st.h
            steps[j, 13, i] = st.node.vel[2]
            if (j0 + j + 1) % output_every == 0:
                e = (j0 + j + 1) / output_every - 1
                epochs[e, 0, i] = st.lat
                epochs[e, 1, i] = st.lon
                epochs[e, 2, i] = st.h
                epochs[e, 3, i] = st.node.sin_lat
                epochs[e, 4, i] = st.node.cos_lat
                for a in range(3):
                    epochs[e, 5 + a, i] = st.node.vel[a]
                    epochs[e, 8 + a, i] = st.node.rpy[a]
        truth_states[i] = st

    return wp.kernel(truth_block, module="unique", enable_backward=False)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--ships", type=int, default=131072)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--blocks", default="100,250")
    ap.add_argument("--device", default="cuda:0")
    a = ap.parse_args()
    sc = load_scenario(ROOT / "scenarios/seed-paper.toml", ships=a.ships, duration=20)
    ships, steps, device = a.ships, a.steps, a.device
    fleet = started_fleet(sc, device, ships, steps, False)
    truth_block = truth_block_kernel(fleet.motion_kind)
    nav_block = advance_kernel_of(Variant(truth=PRECOMPUTED))
    saved = fleet.checkpoint()
    hs = 0.5 * sc.dt
    fused_rate = median_rate(
        lambda r: fleet.advance(0, steps), ships, steps, 3, lambda: fleet.restore(saved)
    )
    fused = fleet.output.epochs.numpy().copy()
    n_epochs = fleet.chunk_epochs
    for block in [int(b) for b in a.blocks.split(",")]:
        step_buf = wp.empty((block, STEP, ships), dtype=wp.float64, device=device)
        epoch_buf = wp.empty((n_epochs, EPOCH, ships), dtype=wp.float64, device=device)

        def half(which):
            for j0 in range(0, steps, block):
                n = min(block, steps - j0)
                if which in ("truth", "both"):
                    wp.launch(
                        truth_block,
                        dim=ships,
                        block_dim=128,
                        device=device,
                        inputs=[
                            fleet.motion,
                            fleet.state.truth,
                            j0,
                            n,
                            j0,
                            sc.output_every,
                            hs,
                            step_buf,
                            epoch_buf,
                        ],
                    )
                if which in ("nav", "both"):
                    own = ShipTruth()
                    own.steps, own.epochs = step_buf, epoch_buf
                    own.epoch0 = j0 // sc.output_every
                    own.to_epoch = sc.output_every - j0 % sc.output_every
                    wp.launch(
                        nav_block,
                        dim=ships,
                        block_dim=128,
                        device=device,
                        inputs=[
                            own,
                            fleet.imu,
                            fleet.config,
                            fleet.state,
                            j0,
                            n,
                            fleet.output,
                            fleet.correction,
                        ],
                    )

        rates = {
            w: median_rate(lambda r, w=w: half(w), ships, steps, 3, lambda: fleet.restore(saved))
            for w in ("truth", "nav", "both")
        }
        split = fleet.output.epochs.numpy()
        print(
            json.dumps(
                {
                    "ships": ships,
                    "steps": steps,
                    "block": block,
                    "fused": fused_rate,
                    "split_truth": rates["truth"],
                    "split_nav": rates["nav"],
                    "split": rates["both"],
                    "split_vs_fused_maxabs": float(np.nanmax(np.abs(split - fused))),
                    "identical": bool(np.array_equal(split, fused)),
                }
            ),
            flush=True,
        )


if __name__ == "__main__":
    main()
