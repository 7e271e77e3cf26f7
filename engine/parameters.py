"""Former home of the per-ship draws and of the packing into the kernels' structs, now
engine/physics/draws.py and engine/build/: the moved names re-exported for the modules that still
import them from here (to be removed once they import from their new homes)."""

from .build.config import build_config
from .build.imu import _sensor_terms, build_imu
from .build.motion import (
    LOBATTO5_ERROR,
    LOBATTO5_LIMIT,
    build_motion,
    fastest_rate,
    lever_arm_start,
    mean_model,
    motion_kind,
    piece_table,
    segment_table,
    truth_rule,
)
from .build.sea import _set_sea, _set_sea_cache, sea_knot_subs
from .physics.draws import (
    DRAW_BLOCK,
    N_SENSOR_TERM_DRAWS,
    SENSOR_TERM_DRAWS,
    draw_dispersion,
    draw_initial_errors,
    draw_outages,
    draw_sensors,
    drawn_in_blocks,
    oscillation_terms,
    sensor_term_fields,
    ship_ids,
)

__all__ = [
    "DRAW_BLOCK",
    "LOBATTO5_ERROR",
    "LOBATTO5_LIMIT",
    "N_SENSOR_TERM_DRAWS",
    "SENSOR_TERM_DRAWS",
    "_sensor_terms",
    "_set_sea",
    "_set_sea_cache",
    "build_config",
    "build_imu",
    "build_motion",
    "draw_dispersion",
    "draw_initial_errors",
    "draw_outages",
    "draw_sensors",
    "drawn_in_blocks",
    "fastest_rate",
    "lever_arm_start",
    "mean_model",
    "motion_kind",
    "oscillation_terms",
    "piece_table",
    "sea_knot_subs",
    "segment_table",
    "sensor_term_fields",
    "ship_ids",
    "truth_rule",
]
