"""Physical constants, defined once. The kernels wrap these same Python floats in `wp.constant`."""

import math

WGS84_A = 6378137.0  # m, semi-major axis
WGS84_F = 1.0 / 298.257223563  # flattening
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)  # first eccentricity squared
EARTH_RATE = 7.292115e-5  # rad/s, WGS-84 angular velocity
GAMMA_E = 9.7803253359  # m/s^2, normal gravity at the equator (Somigliana)
SOMIGLIANA_K = 0.00193185265241  # Somigliana's constant k
GRAVITY_M = 0.00344978650684  # m = w^2 a^2 b / GM (height term of normal gravity)
G0 = 9.80665  # m/s^2, standard gravity: unit conversions (g, mg, ug)
MEAN_EARTH_RADIUS = 6371000.0  # m, for the Schuler frequency
SCHULER_RATE = math.sqrt(G0 / MEAN_EARTH_RADIUS)  # rad/s (period 84.4 min)
