"""Sensor geometry: the table of sensor positions (channel, x_m, y_m, z_m) in metres.

The default is the paper's set-up: eight sensors on the wall of the 140 mm cylinder
(radius 70 mm), two rings of four, the upper ring rotated by 45 degrees. The cylinder axis
is the z axis through (x, y) = (0, 0); z is the height above the bottom of the bead
packing (0 .. 0.1 m for the default sample height of 0.1 m).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

from aekit.errors import InputError, ParameterError

__all__ = ["SENSOR_COLUMNS", "default_sensors", "read_sensors", "sensor_table"]

SENSOR_COLUMNS = ("channel", "x_m", "y_m", "z_m")

DEFAULT_RADIUS_M = 0.07
DEFAULT_RING_Z_M = (0.025, 0.075)


def default_sensors(
    radius_m: float = DEFAULT_RADIUS_M,
    ring_z_m: tuple[float, ...] = DEFAULT_RING_Z_M,
    per_ring: int = 4,
    ring_rotation_deg: float = 45.0,
) -> pd.DataFrame:
    """Sensors on a cylinder wall in rings.

    Parameters
    ----------
    radius_m : float
        Cylinder radius in metres (default 0.07: the paper's 140 mm diameter).
    ring_z_m : tuple of float
        Height of each ring in metres (default 0.025 and 0.075: quarter and three quarters of
        a 0.1 m packing).
    per_ring : int
        Sensors per ring, equally spaced in azimuth (default 4).
    ring_rotation_deg : float
        Azimuth offset of ring ``i`` is ``i * ring_rotation_deg`` degrees (default 45).

    Returns
    -------
    DataFrame
        Columns channel (1-based int), x_m, y_m, z_m; channels numbered ring by ring.
    """
    if not radius_m > 0:
        raise ParameterError(f"radius_m: must be > 0, got {radius_m}")
    if per_ring < 1 or not ring_z_m:
        raise ParameterError("per_ring and ring_z_m: need at least one ring of one sensor")
    ring = np.repeat(np.arange(len(ring_z_m)), per_ring)
    slot = np.tile(np.arange(per_ring), len(ring_z_m))
    phi = np.deg2rad(slot * 360.0 / per_ring + ring * ring_rotation_deg)
    return pd.DataFrame(
        {
            "channel": np.arange(1, ring.size + 1, dtype=np.int64),
            "x_m": radius_m * np.cos(phi),
            "y_m": radius_m * np.sin(phi),
            "z_m": np.asarray(ring_z_m, dtype=float)[ring],
        }
    )


def sensor_table(sensors: pd.DataFrame | str | os.PathLike[str] | None) -> pd.DataFrame:
    """Validate a sensor table (or read it from CSV); ``None`` gives :func:`default_sensors`.

    Channels must be distinct integers 1..32767 (the Vallen channel field), coordinates finite
    metres. Returns a new DataFrame sorted by channel with exactly :data:`SENSOR_COLUMNS`.
    """
    if sensors is None:
        return default_sensors()
    if isinstance(sensors, (str, os.PathLike)):
        return read_sensors(sensors)
    name = "sensors"
    missing = [c for c in SENSOR_COLUMNS if c not in sensors.columns]
    if missing:
        raise ParameterError(f"{name}: missing column(s) {', '.join(missing)}")
    if len(sensors) == 0:
        raise ParameterError(f"{name}: the sensor table is empty")
    df = sensors.loc[:, list(SENSOR_COLUMNS)].copy()
    ch = pd.to_numeric(df["channel"], errors="coerce").to_numpy(dtype=float)
    bad = not np.all(np.isfinite(ch)) or np.any(ch != np.round(ch))
    if bad or ch.min() < 1 or ch.max() > 32767:
        raise ParameterError(f"{name}: channel must be integers in 1..32767")
    if len(np.unique(ch)) != ch.size:
        raise ParameterError(f"{name}: duplicate channel numbers")
    df["channel"] = ch.astype(np.int64)
    for col in ("x_m", "y_m", "z_m"):
        v = pd.to_numeric(df[col], errors="coerce").to_numpy(dtype=float)
        if not np.all(np.isfinite(v)):
            raise ParameterError(f"{name}: column {col} must be finite numbers (metres)")
        df[col] = v
    return df.sort_values("channel", ignore_index=True)


def read_sensors(path: str | os.PathLike[str]) -> pd.DataFrame:
    """Read a sensor CSV with columns channel, x_m, y_m, z_m (metres) and validate it."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such sensor table")
    try:
        df = pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not a readable CSV sensor table ({exc})") from exc
    try:
        return sensor_table(df)
    except ParameterError as exc:
        raise InputError(f"{path}: {exc}") from exc
