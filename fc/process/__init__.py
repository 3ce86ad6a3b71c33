"""The flight-controller process: the autopilot (modes, failsafes, parameters, telemetry), the
GCS and plant links, the loop, and what users give it (profiles, command-line values)."""
