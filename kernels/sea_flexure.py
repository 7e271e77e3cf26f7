"""Sea-driven deck flexure of a slave IMU (transfer alignment): building blocks for the kernels, no
I/O.

The hull's quasi-static vertical bending under the ship's own wave components (host side and its
physics: engine/physics/hull_flexure.py) is, per ship, the sum of sinusoids

    angle(t) = sum_j A_j cos(Omega_j t + psi_j)   (rad, about the body y axis: bow up positive),

Omega_j the ship's encounter frequencies (the Motion's sea_omega), psi_j = phi_j + arg H_j its
phases shifted by the bending transfer, A_j = a |H_j| / EI. `sea_flexure_at` evaluates it and its
exact first and second derivatives at any t: the path is smooth (analytic), so the slave's IMU
increments of it can be integrated by quadrature with no knots to respect. It returns the
FlexureSample of kernels/flexure.py (angle, rate, accel) with only the y component nonzero, so
that kernels/transfer.py can add it to the second-order Gauss-Markov part. No draws: the sea's
phases are the randomness (one sea per ship, the same waves as its motion)."""

import numpy as np
import warp as wp

from .flexure import FlexureSample

wp.set_module_options({"enable_backward": False})


@wp.struct
class SeaFlexure:
    """Per (ship, component): amplitude A (rad), phase psi (rad) and encounter frequency Omega
    (rad/s) of the flexure angle about y (engine/physics/hull_flexure.py flexure_amplitudes)."""

    on: wp.int32  # 0: no sea flexure (every sample zero)
    n: wp.int32  # components per ship
    amp: wp.array2d(dtype=wp.float64)
    phase: wp.array2d(dtype=wp.float64)
    omega: wp.array2d(dtype=wp.float64)


@wp.func
def sea_flexure_at(sf: SeaFlexure, ship: wp.int32, t: wp.float64):
    """The sea flexure of `ship` (row of the arrays) at t: angle, rate and angular acceleration
    about y (the exact sum and its derivatives)."""
    zero = wp.float64(0.0)
    angle = wp.float64(0.0)
    rate = wp.float64(0.0)
    accel = wp.float64(0.0)
    if sf.on != 0:
        for j in range(sf.n):
            om = sf.omega[ship, j]
            a = sf.amp[ship, j]
            arg = om * t + sf.phase[ship, j]
            c = wp.cos(arg)
            s = wp.sin(arg)
            angle = angle + a * c
            rate = rate - (a * om) * s
            accel = accel - (a * om * om) * c
    out = FlexureSample()
    out.angle = wp.vec3d(zero, angle, zero)
    out.rate = wp.vec3d(zero, rate, zero)
    out.accel = wp.vec3d(zero, accel, zero)
    return out


def sea_flexure_struct(values, device) -> SeaFlexure:
    """SeaFlexure on `device` (host): `values` the (A, psi, Omega) of flexure_amplitudes (or a dict
    with keys amp, phase, omega), each [ship, comp]; None: off (one dummy component)."""
    sf = SeaFlexure()
    if values is None:
        amp = phase = omega = np.zeros((1, 1))
    elif isinstance(values, dict):
        amp, phase, omega = values["amp"], values["phase"], values["omega"]
    else:
        amp, phase, omega = values
    amp, phase, omega = (
        np.ascontiguousarray(np.asarray(v, dtype=np.float64)) for v in (amp, phase, omega)
    )
    if amp.ndim != 2 or amp.shape != phase.shape or amp.shape != omega.shape:
        raise ValueError(
            f"sea flexure: amp, phase, omega must be [ship, comp] of one shape, got "
            f"{amp.shape}, {phase.shape}, {omega.shape}"
        )
    sf.on = wp.int32(int(values is not None and bool(np.any(amp != 0.0))))
    sf.n = wp.int32(amp.shape[1])
    sf.amp = wp.array(amp, dtype=wp.float64, device=device)
    sf.phase = wp.array(phase, dtype=wp.float64, device=device)
    sf.omega = wp.array(omega, dtype=wp.float64, device=device)
    return sf
