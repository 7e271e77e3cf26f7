"""The mean motion's pieces: segments of constant acceleration and turn rate, and their smooth (C2)
joins.

A scenario's segments define a step profile of along-track acceleration a(t) and turn rate r(t).
With a transition time T > 0 every change of (a, r) between two segments is blended over [b - T/2, b
+ T/2] around the boundary b by the quintic smoothstep S(x) = 10 x^3 - 15 x^4 + 6 x^5 (S, S' and S''
continuous at both ends, so a, r, jerk and angular acceleration are continuous, and the specific
force and body rate are C2 in t). S - 1/2 is odd about x = 1/2, so the blend moves the integral by
nothing: after each transition the speed and the course are exactly those of the step profile. A
change at t = 0 (from the ship's steady initial motion into its first segment) ramps over [0, T]
instead, so it ends a T/2 (and r T/2) short of the step profile.

Each piece is a polynomial in tau = t - t0 of degree <= 6 for the speed and for the course change
(exact integrals of the blended a and r), so the kernel evaluates them analytically. Piece
boundaries are whole multiples of the IMU sub-interval when T and the segment durations are whole
multiples of dt, so the truth quadrature never straddles one."""

from __future__ import annotations

import numpy as np

POLY_COEFFS = (
    7  # degree 6: the speed (course) integral of a quintic-blended acceleration (turn rate)
)
# the integral I(x) = 5/2 x^4 - 3 x^5 + x^6 of the smoothstep S(x) = 10 x^3 - 15 x^4 + 6 x^5
# (ascending powers)
SMOOTHSTEP_INTEGRAL = np.array([0.0, 0.0, 0.0, 0.0, 2.5, -3.0, 1.0])


def step_profile(segments, duration: float):
    """(start, duration, acceleration, turn rate) of each segment that starts inside the run, then a
    straight continuation when the segments end before the run does."""
    out, t = [], 0.0
    for seg in segments:
        if t >= duration:
            break
        moored = seg.kind == "moored"
        out.append(
            (t, seg.duration, 0.0 if moored else seg.acceleration, 0.0 if moored else seg.turn_rate)
        )
        t += seg.duration
    if not out or t < duration:
        out.append((t, max(duration - t, 0.0), 0.0, 0.0))
    return out


def ramp(value0: float, change: float, width: float) -> np.ndarray:
    """Ascending coefficients in tau of the integral over [0, tau] of value0 + change S(tau /
    width)."""
    c = np.zeros(POLY_COEFFS)
    c[1] = value0
    for k in range(4, POLY_COEFFS):
        c[k] += change * SMOOTHSTEP_INTEGRAL[k] * width / width**k
    return c


def smooth_pieces(
    segments, speed0: float, transition: float, duration: float
) -> dict[str, np.ndarray]:
    """Pieces of the blended profile: start times t0, and per piece the speed and course-change
    polynomials (ascending powers of t - t0, shape (pieces, 7)), with the along-track acceleration
    and turn rate at its start. The course polynomial is the change accumulated since t = 0."""
    profile = step_profile(segments, duration)
    T = transition
    ramps = []  # (start, change of a, change of r)
    a_prev, r_prev = 0.0, 0.0
    for t0, _, a, r in profile:
        if a != a_prev or r != r_prev:
            ramps.append((0.0 if t0 == 0.0 else t0 - 0.5 * T, a - a_prev, r - r_prev))
        a_prev, r_prev = a, r
    t0s, speed, course, accel, rate = [], [], [], [], []
    t, v, c, a, r = 0.0, speed0, 0.0, 0.0, 0.0
    end = max(duration, profile[-1][0] + profile[-1][1])
    for start, da, dr in ramps + [(end, 0.0, 0.0)]:
        if start > t:  # steady piece up to the ramp
            t0s.append(t), accel.append(a), rate.append(r)
            speed.append(_linear(v, a)), course.append(_linear(c, r))
            v, c, t = v + a * (start - t), c + r * (start - t), start
        if start >= end:
            break
        t0s.append(t), accel.append(a), rate.append(r)
        sp, co = ramp(a, da, T), ramp(r, dr, T)
        sp[0], co[0] = v, c
        speed.append(sp), course.append(co)
        v, c = v + a * T + 0.5 * da * T, c + r * T + 0.5 * dr * T
        a, r, t = a + da, r + dr, t + T
    return {
        "t0": np.asarray(t0s),
        "speed": np.asarray(speed),
        "course": np.asarray(course),
        "accel": np.asarray(accel),
        "rate": np.asarray(rate),
    }


def _linear(value0: float, slope: float) -> np.ndarray:
    c = np.zeros(POLY_COEFFS)
    c[0], c[1] = value0, slope
    return c


def evaluate(coeffs: np.ndarray, tau, derivative: int = 0) -> np.ndarray:
    """A piece polynomial (ascending powers) or its derivative at tau."""
    p = np.polynomial.Polynomial(coeffs)
    return p.deriv(derivative)(tau) if derivative else p(tau)
