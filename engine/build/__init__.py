"""Scenario -> kernel structs: one module per subsystem, named as the sections of the scenario and
the modules of kernels/ (mujoco_warp io.py `put_model`: conversion only, the scenario is validated
before it gets here).

- motion: the trajectory model (kernels/trajectory.py Motion) and the MotionKind its per-ship truth
  kernels are compiled for; sea: the [sea] part of it;
- imu: the sensor model (kernels/imu.py ImuModel);
- aiding: the aiding sources' structs (kernels/aiding.py);
- navigation: the estimator, the alignment and the damping loops;
- config: RunConfig and `updates`, the one rule that turns seconds into update counts.

The per-ship draws they pack come from engine/physics/draws.py."""
