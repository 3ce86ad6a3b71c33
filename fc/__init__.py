"""The flight controller, in layers, lowest first (DESIGN.md):

- ``fc.model``: conventions and the vehicle: frames, the state and setpoint layouts, Table 1,
  the rotors' allocation, the atmosphere;
- ``fc.estimation``: the state estimator (an error-state EKF in the manner of PX4's EKF2,
  derived and generated; the complementary filter kept for comparison); pure math, no I/O;
- ``fc.control``: the control laws (``controllers``), the altitude law, the mixer, the envelope,
  and the tick that turns (state, setpoint) into rotor commands (``flight_controller``); pure
  math, no I/O;
- ``fc.process``: the ``fc`` process: the autopilot (modes, failsafes, parameters, telemetry),
  the GCS and plant links, the loop and its clock;
- ``fc.kernels``: how the kernels of the two lower layers are compiled (numba just in time,
  ahead of time, or plain Python).
"""
