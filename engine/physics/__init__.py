"""Host-side twins of the physics: numpy only, no Warp, imported by the engine and the reports
alike.

- `constants`: WGS-84, Earth rate, normal gravity, standard gravity (the kernels wrap these same
  floats);
- `earth`: radii, normal gravity and their derivatives along latitude and height;
- `attitude`: skew matrices, quaternion/DCM/Euler conversions, the Euler-error Jacobian;
- `philox`: Philox4x32-10 and the random-number domains, bit-identical to the kernels' generator;
- `linear_error`: the linear SINS error model and its covariance propagation along a truth profile;
- `choices`: the closed choices (strapdown algorithm, vertical channel, velocity model) as IntEnums
  used by scenario validation, the kernels and the replay;
- `channels`: the output channel table (kernel buffer rows, store names, units);
- `sensor_model`: which datasheet terms a sensor triad uses, and the exact discrete coefficients of
  its Gauss-Markov and random-walk bias states.
"""
