"""Compensated (Kahan) summation, shared by the truth's and the navigation's position and state
sums: a long sum of small increments keeps the low-order bits that plain float64 addition would
drop."""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.func
def compensated_add(s: wp.float64, c: wp.float64, x: wp.float64):
    """Kahan-compensated s += x with running residue c (s - c is the exact sum to rounding); returns
    (s, c)."""
    y = x - c
    t = s + y
    return t, (t - s) - y
