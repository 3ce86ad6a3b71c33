"""The one pressure/altitude convention of the project: the ISA troposphere (ICAO standard)."""

import math

SEA_LEVEL_HPA = 1013.25
_K = 2.25577e-5
_N = 5.25588


def pressure_hpa(altitude_m: float) -> float:
    """Static pressure (hPa) at ``altitude_m`` above mean sea level."""
    return SEA_LEVEL_HPA * (1.0 - _K * altitude_m) ** _N


def pressure_altitude_m(pressure: float) -> float:
    """Altitude (m) at which the ISA has static pressure ``pressure`` (hPa); NaN for a pressure no
    atmosphere has (not finite, or not above zero), which a broken sensor can report."""
    if not (0.0 < pressure < math.inf):
        return math.nan
    return (1.0 - (pressure / SEA_LEVEL_HPA) ** (1.0 / _N)) / _K
