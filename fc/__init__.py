"""The flight controller, in layers, lowest first (DESIGN.md):

- ``fc.model``: conventions and the vehicle: frames, the state and setpoint layouts, Table 1,
  the rotors' allocation, the atmosphere;
- ``fc.control``: the control laws (``controllers``), the altitude law, the mixer, the envelope,
  the estimator, and the tick that turns (state, setpoint) into rotor commands
  (``flight_controller``); pure math, no I/O;
- ``fc.process``: the ``fc`` process: the autopilot (modes, failsafes, parameters, telemetry),
  the GCS and plant links, the loop and its clock;
- ``fc.kernels``: how the kernels of the two lower layers are compiled (numba just in time,
  ahead of time, or plain Python).
"""
