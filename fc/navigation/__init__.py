"""Navigation: where the vehicle should be, turned into what the attitude/altitude law flies.

- ``position_control``: the horizontal position loop (position P, velocity PID, a tilt-limited
  acceleration, the attitude that gives it), PX4's mc_pos_control and ArduPilot's AC_PosControl
  in one shape;
- ``targets``: what the loop is asked for (a position, a velocity, an acceleration, a heading),
  and the frames MAVLink names them in;
- ``navigator``: holds, go-to, return-to-launch and missions as a sequence of targets;
- ``mission``: a mission's items, checked.

No I/O: the autopilot (``fc.process.autopilot``) feeds it the estimate and the ground station's
requests and reads back one target per tick, as ``fc.control`` holds the law without I/O.
"""
