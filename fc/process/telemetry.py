"""Telemetry streams of the GCS link: the one table of default rates (DESIGN.md, near PX4's SITL
link). Each is changed at run time by MAV_CMD_SET_MESSAGE_INTERVAL."""

STREAM_RATES_HZ: dict[str, float] = {
    "HEARTBEAT": 1.0,
    "ATTITUDE": 50.0,
    "SIM_STATE": 25.0,  # the plant's truth (a simulator's privilege, as ArduPilot's SITL sends it), with a
    # sensing profile: ground stations and `gcs report --plot` draw it beside the estimate
    "ATTITUDE_QUATERNION": 50.0,
    "ATTITUDE_TARGET": 50.0,
    "LOCAL_POSITION_NED": 50.0,
    "POSITION_TARGET_LOCAL_NED": 10.0,
    "SERVO_OUTPUT_RAW": 10.0,
    "SYS_STATUS": 1.0,  # with the battery's voltage, current and what remains
    "BATTERY_STATUS": 1.0,  # the plant's power module (fc.process.power), as ArduPilot's default rate
    "SYSTEM_TIME": 1.0,
    "NAMED_VALUE_FLOAT": 1.0,  # loop health: LOOP_HZ, JITTER_P99, OVERRUNS; and in simulation the
    # estimator's error against the truth: EST_ATT (deg, geodesic), EST_ALT (m, estimate - truth)
    "EXTENDED_SYS_STATE": 1.0,  # the landed state
    "GPS_RAW_INT": 5.0,  # the plant's fix, with a profile that has a GPS (fc.process.position)
    "GLOBAL_POSITION_INT": 5.0,  # the vehicle on a map; MAVSDK's telemetry.position()
    "MISSION_CURRENT": 1.0,  # the mission's current item (fc.process.missions), as ArduPilot streams it
    "HOME_POSITION": 0.5,  # as PX4's GCS link; also sent at arming and when asked (REQUEST_MESSAGE)
    "ESTIMATOR_STATUS": 1.0,  # the EKF's flags, test ratios and accuracies (a sensing profile only)
    "EKF_STATUS_REPORT": 1.0,  # ArduPilot's form of the same, which MAVProxy and QGroundControl show
    "ORBIT_EXECUTION_STATUS": 2.0,  # while in CIRCLE (DO_ORBIT): the circle, which QGroundControl draws
    "NAMED_VALUE_INT": 1.0,  # GCS_RX: datagrams read on the GCS link; and refused input so far,
    # one per reason that has any (fc.process.refusals.REASONS)
}
