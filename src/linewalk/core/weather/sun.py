"""The sun on the housing: pvlib's clear sky combined by CIGRE TB 601 eq. 9 (pvlib imported here
only)."""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from datetime import datetime

import numpy as np


def clear_sky_irradiance_on_housing_w_per_m2(
    latitude_deg: float,
    longitude_deg: float,
    altitude_m: float,
    times: Sequence[datetime],
    line_azimuth_deg: float,
    albedo: float,
) -> np.ndarray:
    """Clear-sky I_T on a horizontal housing whose axis is across the line [W/m²].

    pvlib gives the sun's apparent elevation and azimuth (``Location.get_solarposition``, NREL
    SPA) and the clear-sky direct normal and diffuse horizontal irradiance
    (``Location.get_clearsky``, Ineichen-Perez with pvlib's Linke turbidity climatology);
    linerate's TB 601 eq. 9 combines them on the cylinder: I_T = DNI·(sin η + F·π/2·sin H_s)
    + DHI·(1 + F·π/2), η the angle between the sun's rays and the housing's axis."""
    import pandas as pd
    import pvlib
    from linerate.equations import solar_angles
    from linerate.equations.cigre601 import solar_heating

    index = pd.DatetimeIndex([pd.Timestamp(t) for t in times]).tz_convert("UTC")
    location = pvlib.location.Location(latitude_deg, longitude_deg, tz="UTC", altitude=altitude_m)
    with warnings.catch_warnings():
        # pvlib's own use of a pandas name pandas 3 deprecates; nothing the caller can change
        warnings.filterwarnings("ignore", message=".*dayofyear is deprecated")
        position = location.get_solarposition(index)
        sky = location.get_clearsky(index, model="ineichen", solar_position=position)
    sin_altitude = np.maximum(np.sin(np.radians(position["apparent_elevation"].to_numpy())), 0.0)
    axis_azimuth = np.radians((line_azimuth_deg + 90.0) % 360.0)
    sin_eta = solar_angles.compute_sin_solar_effective_incidence_angle(
        sin_altitude, np.radians(position["azimuth"].to_numpy()), axis_azimuth
    )
    total = solar_heating.compute_global_radiation_intensity(
        sky["dni"].to_numpy(), sky["dhi"].to_numpy(), albedo, sin_eta, sin_altitude
    )
    return np.asarray(np.maximum(total, 0.0), dtype=float)
