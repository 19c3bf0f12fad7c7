"""Geodetic <-> local NED about home: the flat-earth (equirectangular) approximation.

On a sphere of radius R = :data:`EARTH_RADIUS_M` (WGS-84 equatorial), about the home
position (lat0, lon0), with angles in radians::

    north = (lat - lat0) R
    east  = (lon - lon0) R cos(lat0)

This is the approximation the simulator uses to produce its fixes, so reading them
back with it is exact up to rounding; over the few hundred metres of a pool or lake
run it differs from the ellipsoid by far less than a fix's noise.
"""

from __future__ import annotations

import math

#: Radius of the spherical earth of the flat-earth approximation, m (WGS-84 equatorial).
EARTH_RADIUS_M = 6378137.0


def geodetic_to_ned(
    lat_deg: float, lon_deg: float, home_lat_deg: float, home_lon_deg: float
) -> tuple[float, float]:
    """(north_m, east_m) of (lat, lon) from home: north = dlat R, east = dlon R cos(lat0)."""
    north_m = math.radians(lat_deg - home_lat_deg) * EARTH_RADIUS_M
    east_m = (
        math.radians(lon_deg - home_lon_deg) * EARTH_RADIUS_M * math.cos(math.radians(home_lat_deg))
    )
    return north_m, east_m


def ned_to_geodetic(
    north_m: float, east_m: float, home_lat_deg: float, home_lon_deg: float
) -> tuple[float, float]:
    """(lat_deg, lon_deg) of the point north_m, east_m from home; longitude is not wrapped.

    lat = lat0 + north / R, lon = lon0 + east / (R cos lat0): the inverse of
    :func:`geodetic_to_ned`.
    """
    lat_deg = home_lat_deg + math.degrees(north_m / EARTH_RADIUS_M)
    lon_deg = home_lon_deg + math.degrees(
        east_m / (EARTH_RADIUS_M * math.cos(math.radians(home_lat_deg)))
    )
    return lat_deg, lon_deg
