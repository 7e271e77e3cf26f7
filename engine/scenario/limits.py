"""Limits shared by several tables: values that no vessel reaches, and the sampling floor.

A scenario beyond them is refused with the key that set it (the messages say which limit), so that
a typing slip (1e300 m/s, a 1 ms roll period) is an error and not a silent NaN or alias."""

from __future__ import annotations

MAX_HEIGHT = 10e3  # m
POLE_LIMIT_DEG = 89.0  # NED mechanization (tan L, 1/cos L) breaks down near the poles
# Beyond any vessel the models describe (the seed paper's accelerating case reaches 2185 m/s at 1.5
# m/s^2):
MAX_SPEED = 3000.0  # m/s, over ground, at any segment end, and the linear oscillations' peak
MAX_ACCELERATION = 100.0  # m/s^2 (about 10 g): along track, a turn's centripetal, oscillations
MAX_RATE = 10.0  # rad/s (573 deg/s): a turn's rate and the peak rate of an angular channel
MIN_UPDATES_PER_PERIOD = 10  # a motion sampled fewer times a period is not represented by it
MAX_LEVER_ARM = 500.0  # m, beyond any hull: the IMU's and every aiding sensor's lever arm
