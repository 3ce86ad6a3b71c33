"""The flight controller: pure math at the bottom, the tick above it, the process on top.

Layers inside this package, lowest first:
- ``frames``, ``vehicle``, ``allocation``, ``reference``: conventions, parameters, rotor geometry;
- ``controllers``, ``mixer``: the control laws and the rotor mixer, I/O-free;
- ``flight_controller``: the tick that turns (sensor sample, setpoint, time) into rotor commands.
"""
