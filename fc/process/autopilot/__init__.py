"""The autopilot (``Autopilot``, in ``core``) and the parts it is made of, one module each."""

from fc.process.autopilot.base import (
    ATT_IGNORE_ATTITUDE,
    ATT_IGNORE_PITCH_RATE,
    ATT_IGNORE_ROLL_RATE,
    ATT_IGNORE_THRUST,
    ATT_IGNORE_YAW_RATE,
    COMPONENT_ID,
    FTP_ERR_FILE_NOT_FOUND,
    POS_IGNORE_AZ,
    POS_IGNORE_VZ,
    POS_IGNORE_Z,
    POS_PLACE,
    POS_VERTICAL_ONLY,
    SYSTEM_ID,
    SensorInput,
)
from fc.process.autopilot.core import Autopilot

__all__ = [
    "ATT_IGNORE_ATTITUDE",
    "ATT_IGNORE_PITCH_RATE",
    "ATT_IGNORE_ROLL_RATE",
    "ATT_IGNORE_THRUST",
    "ATT_IGNORE_YAW_RATE",
    "COMPONENT_ID",
    "FTP_ERR_FILE_NOT_FOUND",
    "POS_IGNORE_AZ",
    "POS_IGNORE_VZ",
    "POS_IGNORE_Z",
    "POS_PLACE",
    "POS_VERTICAL_ONLY",
    "SYSTEM_ID",
    "Autopilot",
    "SensorInput",
]
