"""State estimation, without I/O: what the flight controller flies on when it does not get the
plant's truth.

- ``ekf``: the error-state extended Kalman filter (EST_TYPE 1, the default), in the manner of
  PX4's EKF2; its equations are derived in ``derivation`` and generated into ``generated``.
- ``mahony``: the complementary filter (EST_TYPE 0), kept for comparison.
- ``alignment``: where both start, the attitude of a vehicle at rest.
- ``estimator``: the interface the autopilot uses, for either.
"""
