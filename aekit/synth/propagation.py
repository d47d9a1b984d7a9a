"""Source-to-sensor propagation: distances, arrival times (int ns) and peak amplitudes (V).

Model (spec cdm.md section 9, no more than the scene needs): straight rays at one wave
speed v, geometric spreading 1/r and exponential attenuation exp(-kappa r). The volt scale
is set by a reference: a unit source (amp_src = 1) at the reference distance r_ref has the
peak amplitude ``ref_amplitude_v`` at the sensor, so that

    A_ij = ref_amplitude_v * amp_src_i * (r_ref / r_ij) * exp(-kappa (r_ij - r_ref)).

Distances below ``min_distance_m`` (a source right at a sensor face: the sensor aperture and
the bead size, 5 mm, make 1/r meaningless there) are clamped for the amplitude only; the
travel time uses the true distance.
"""

from __future__ import annotations

import numpy as np

from aekit.errors import ParameterError

__all__ = ["amplitudes_v", "distances_m", "travel_ns"]


def distances_m(sources: np.ndarray, sensors: np.ndarray) -> np.ndarray:
    """Euclidean distances in metres, shape (n_sources, n_sensors).

    Parameters
    ----------
    sources, sensors : ndarray, shape (n, 3) and (m, 3)
        Positions (x, y, z) in metres.
    """
    src = np.asarray(sources, dtype=float)
    sen = np.asarray(sensors, dtype=float)
    diff = src[:, None, :] - sen[None, :, :]
    return np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))


def travel_ns(dist_m: np.ndarray, wave_speed_m_s: float) -> np.ndarray:
    """Travel times r / v rounded to integer nanoseconds (int64)."""
    if not wave_speed_m_s > 0:
        raise ParameterError(f"wave_speed_m_s: must be > 0, got {wave_speed_m_s}")
    return np.rint(np.asarray(dist_m, dtype=float) / wave_speed_m_s * 1e9).astype(np.int64)


def amplitudes_v(
    amp_src: np.ndarray,
    dist_m: np.ndarray,
    *,
    ref_amplitude_v: float,
    ref_distance_m: float,
    kappa_per_m: float,
    min_distance_m: float,
) -> np.ndarray:
    """Peak amplitude at each sensor in volts, shape (n_sources, n_sensors).

    Parameters
    ----------
    amp_src : ndarray, shape (n,)
        Source amplitudes (dimensionless, the catalog's amp_src).
    dist_m : ndarray, shape (n, m)
        Source-sensor distances in metres.
    ref_amplitude_v : float
        Peak in volts of a unit source at ``ref_distance_m``.
    ref_distance_m : float
        Reference distance in metres.
    kappa_per_m : float
        Amplitude attenuation coefficient in nepers per metre (>= 0).
    min_distance_m : float
        Distances are clamped to at least this for the spreading and attenuation terms.
    """
    if not ref_amplitude_v > 0:
        raise ParameterError(f"ref_amplitude_v: must be > 0 volts, got {ref_amplitude_v}")
    if not ref_distance_m > 0:
        raise ParameterError(f"ref_distance_m: must be > 0 m, got {ref_distance_m}")
    if not kappa_per_m >= 0:
        raise ParameterError(f"kappa_per_m: must be >= 0 (nepers per metre), got {kappa_per_m}")
    if not min_distance_m > 0:
        raise ParameterError(f"min_distance_m: must be > 0 m, got {min_distance_m}")
    r = np.maximum(np.asarray(dist_m, dtype=float), min_distance_m)
    a = np.asarray(amp_src, dtype=float)[:, None]
    return ref_amplitude_v * a * (ref_distance_m / r) * np.exp(-kappa_per_m * (r - ref_distance_m))
