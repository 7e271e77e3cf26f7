"""Experimental variants of the fleet kernels, timed by gpu_variants.py (not used by the engine)."""

import warp as wp
from fleetins.kernels.fleet import (RunConfig, navigate, recording_slot, shared_increments, shared_truth_at_epoch,
                                    write_epoch)
from fleetins.kernels.imu import ImuModel, ship_constants
from fleetins.kernels.strapdown import NavState

wp.set_module_options({"enable_backward": False})


@wp.kernel
def fleet_advance_shared_reload(imu: ImuModel, cfg: RunConfig, nav_states: wp.array(dtype=NavState),
                                step0: wp.int64, n_steps: wp.int32, steps: wp.array2d(dtype=wp.float64),
                                epochs: wp.array2d(dtype=wp.float64), out: wp.array3d(dtype=wp.float64),
                                record_slot: wp.array(dtype=wp.int32), record: wp.array3d(dtype=wp.float64)):
    i = wp.tid()
    nav = nav_states[i]
    ship_global = cfg.ship0 + wp.int64(i)
    slot = recording_slot(cfg, record_slot, i)
    for j in range(n_steps):
        step = step0 + wp.int64(j)
        consts = ship_constants(imu, i, cfg.dt * wp.float64(0.5))
        nav = navigate(imu, consts, cfg, ship_global, step, shared_increments(steps, j), nav, steps[j, 12],
                       steps[j, 13], slot, record, j)
        if (j + 1) % cfg.output_every == 0:
            e = (j + 1) / cfg.output_every - 1
            write_epoch(out, e, i, shared_truth_at_epoch(epochs, e), nav)
    nav_states[i] = nav
