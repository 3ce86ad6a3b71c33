"""The vehicle model and its conventions: frames, the state and setpoint layouts, Table 1, the
rotors' allocation, the atmosphere. Pure math, no I/O."""
