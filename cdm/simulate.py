"""``cdm.simulate``: the model's event catalog, one row per avalanche, time ordered.

Columns (the contract): event_id (int64, 0..n-1), eps, time_s (= eps height / speed),
line_id (int64), eps_star, k_before (int64), s (int64), df_n (force jump of the line, N),
amp_src (source amplitude s^gamma), x_m, y_m (position of the line on the cross-section),
z_m (height of the event, uniform in [0, height_m]). Parameters, seed and options are in
``df.attrs["metadata"]``.

Random streams: one :class:`numpy.random.SeedSequence` from ``seed`` with fixed children for
births, engine, layout and heights, derived without mutating the caller's SeedSequence, so the
same seed (int or SeedSequence) always gives the same catalog bit for bit.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from cdm.engines import make_births, run_matrix, run_records, run_stepped
from cdm.errors import ParameterError
from cdm.params import Params

__all__ = ["METHODS", "catalog_columns", "child_rng", "lattice_positions", "seed_sequence",
           "simulate", "time_order"]

METHODS = ("records", "matrix", "stepped")
CATALOG_COLUMNS = ("event_id", "eps", "time_s", "line_id", "eps_star", "k_before", "s",
                   "df_n", "amp_src", "x_m", "y_m", "z_m")
_STREAMS = {"births": 0, "engine": 1, "layout": 2, "z": 3}


def catalog_columns() -> tuple[str, ...]:
    """Names of the catalog columns, in order."""
    return CATALOG_COLUMNS


def seed_sequence(seed: Any) -> np.random.SeedSequence:
    """SeedSequence from an int, a SeedSequence, a metadata dict or None (fresh entropy)."""
    if isinstance(seed, np.random.SeedSequence):
        return seed
    if seed is None:
        return np.random.SeedSequence()
    if isinstance(seed, dict) and "entropy" in seed:
        ent = seed["entropy"]
        ent = int(ent) if isinstance(ent, str) else ent  # JSON metadata may keep it as text
        return np.random.SeedSequence(ent, spawn_key=tuple(int(k) for k in
                                                           seed.get("spawn_key", ())))
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0:
        return np.random.SeedSequence(int(seed))
    raise ParameterError(f"seed: expected an integer >= 0 or a numpy SeedSequence, got {seed!r}")


def _seed_record(seed: Any, ss: np.random.SeedSequence) -> Any:
    """JSON-able record of the seed that reproduces the catalog."""
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        return int(seed)
    ent = ss.entropy
    ent = [int(e) for e in ent] if isinstance(ent, (list, tuple, np.ndarray)) else int(ent)
    if seed is None:
        return ent
    return {"entropy": ent, "spawn_key": [int(k) for k in ss.spawn_key]}


def child_rng(ss: np.random.SeedSequence, stream: str) -> np.random.Generator:
    """Generator of a named child stream (same as ss.spawn, without mutating ss)."""
    child = np.random.SeedSequence(ss.entropy, spawn_key=(*ss.spawn_key, _STREAMS[stream]),
                                   pool_size=ss.pool_size)
    return np.random.default_rng(child)


def lattice_positions(n: int, radius_m: float, rng: np.random.Generator
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Positions (m) of n lines: a random map of line ids onto a square lattice in a disk.

    Lattice pitch 2R / sqrt(4n/pi) (n sites per disk area); the n sites closest to the centre
    are used (the few outside radius R are pulled onto the rim) and shuffled.
    """
    pitch = 2.0 * radius_m / math.sqrt(4.0 * n / math.pi)
    half = math.ceil(math.sqrt(n / math.pi)) + 3
    g = (np.arange(-half, half) + 0.5) * pitch
    gx, gy = np.meshgrid(g, g, indexing="xy")
    gx, gy = gx.ravel(), gy.ravel()
    r2 = gx * gx + gy * gy
    pick = np.argpartition(r2, n - 1)[:n] if n < r2.size else np.arange(r2.size)
    x, y = gx[pick], gy[pick]
    r = np.sqrt(x * x + y * y)
    scale = np.where(r > radius_m, radius_m / np.where(r > 0, r, 1.0), 1.0)
    perm = rng.permutation(n)
    return x[perm] * scale[perm], y[perm] * scale[perm]


def _gather_ints(order: np.ndarray, *cols: np.ndarray) -> list[np.ndarray]:
    """cols[i][order] for non-negative int64 columns, with one random gather when they fit.

    Random gathers dominate the cost of big catalogs; bit-packing the columns into one
    int64 makes three of them one.
    """
    bits = [max(int(c.max()).bit_length(), 1) if c.size else 1 for c in cols]
    if sum(bits) > 63 or any(c.size and c.min() < 0 for c in cols):
        return [c[order] for c in cols]
    packed = np.zeros(order.size if cols[0].size else 0, dtype=np.int64)
    shift = 0
    for c, b in zip(cols, bits, strict=True):
        packed |= c.astype(np.int64, copy=False) << np.int64(shift)
        shift += b
    g = packed[order]
    out, shift = [], 0
    for b in bits:
        out.append((g >> np.int64(shift)) & np.int64((1 << b) - 1))
        shift += b
    return out


def _power(x: np.ndarray, alpha: float) -> np.ndarray:
    """x^alpha with cheap exact forms for the common exponents (Hertz 1.5, linear 1)."""
    if alpha == 1.0:
        return x.copy()
    if alpha == 1.5:
        return x * np.sqrt(x)
    if alpha == 2.0:
        return x * x
    return x**alpha


def force_jump(params: Params, x: np.ndarray, k: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Force jump of a line (N): E0 a^k (a^s - 1) x^alpha, a^s - 1 by expm1 (a close to 1).

    For finite K the factors a^k and a^s - 1 come from tables over 0..K (small, cache
    resident), which is cheaper than two transcendentals per event.
    """
    ln_a = params.ln_a
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        if params.finite_K and params.K <= 1_000_000 and k.size > 4 * params.K:
            idx = np.arange(int(params.K) + 1)
            out = _power(x, params.alpha)
            out *= np.exp(idx * ln_a)[k]
            out *= np.expm1(idx * ln_a)[s]
        else:
            out = np.exp(k * ln_a + params.alpha * np.log(x)) * np.expm1(s * ln_a)
        out *= params.E0
    return out


def time_order(eps: np.ndarray, return_sorted: bool = False):
    """Permutation that sorts strains (>= 0), identical to a stable argsort, but faster.

    numpy's argsort has no SIMD path on this CPU and costs ~5x its int64 sort: pack the
    event index into the low mantissa bits of each strain (the bits of a positive float64
    order like an int64), sort the int64 keys, read the indices back, and finish with a
    stable argsort of the then nearly sorted strains (timsort: linear on sorted runs).
    """
    n = eps.size
    if n < 2 or not (eps >= 0).all():
        idx = np.argsort(eps, kind="stable")
        return (idx, eps[idx]) if return_sorted else idx
    ib = int(n - 1).bit_length()
    mask = np.int64((1 << ib) - 1)
    key = (np.ascontiguousarray(eps, dtype=np.float64).view(np.int64) & ~mask) | np.arange(
        n, dtype=np.int64)
    key.sort()
    idx = key & mask
    e = eps[idx]
    if (e[1:] < e[:-1]).any():  # keys tied on the high bits: fix the few local inversions
        fix = np.argsort(e, kind="stable")
        idx, e = idx[fix], e[fix]
    return (idx, e) if return_sorted else idx


def _check_positive(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name}: expected a number, got {value!r}") from None
    if not (v > 0 and math.isfinite(v)):
        raise ParameterError(f"{name}: must be a finite number > 0, got {value!r}")
    return v


def simulate(
    params: Params,
    eps_max: float,
    *,
    seed: Any = None,
    method: str | None = None,
    d_eps: float | None = None,
    births: str = "stratified",
    height_m: float = 0.1,
    speed_m_s: float = 1e-3 / 60,
    radius_m: float = 0.07,
    gamma: float = 1.0,
) -> pd.DataFrame:
    """Simulate strain-controlled loading to ``eps_max`` and return the event catalog.

    Parameters
    ----------
    params : Params
    eps_max : float
        Final imposed strain (dimensionless, > 0; inf = full loading, finite K only).
    seed : int, numpy SeedSequence or None
        Same seed -> same catalog bit for bit. None draws fresh entropy (recorded in metadata).
    method : {"records", "matrix", "stepped"}, optional
        Default "records" when tau = a/q = 1 (exact, O(N0 ln K)), else "matrix" (exact,
        O(N0 K)). "stepped" is naive strain stepping with step ``d_eps`` (reference only).
    d_eps : float, optional
        Strain step of "stepped" (default 1e-4).
    births : {"stratified", "random"}
        Birth strains of the lines (stratified quantiles of N(eps) or i.i.d. Exp(beta)).
    height_m, speed_m_s : float
        Sample height (m) and loading speed (m/s): time_s = eps height / speed
        (default 0.1 m at 1 mm/min: eps = 0.1 at 600 s).
    radius_m : float
        Radius (m) of the cross-section the lines are placed on.
    gamma : float
        Source amplitude exponent: amp_src = s^gamma (dimensionless).

    Returns
    -------
    DataFrame
        One row per avalanche, ordered by strain; see the module docstring for columns.
    """
    if not isinstance(params, Params):
        raise ParameterError(f"params: expected cdm.Params, got {type(params).__name__}")
    try:
        eps_max = float(eps_max)
    except (TypeError, ValueError):
        raise ParameterError(f"eps_max: expected a number, got {eps_max!r}") from None
    if not eps_max > 0:
        raise ParameterError(f"eps_max: must be > 0, got {eps_max!r}")
    if math.isinf(eps_max) and not params.finite_K:
        raise ParameterError("eps_max: must be finite when K = inf")
    if method is None:
        method = "records" if params.tau == 1.0 else "matrix"
    if method not in METHODS:
        raise ParameterError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    if method == "stepped":
        d_eps = 1e-4 if d_eps is None else _check_positive("d_eps", d_eps)
    height_m = _check_positive("height_m", height_m)
    speed_m_s = _check_positive("speed_m_s", speed_m_s)
    radius_m = _check_positive("radius_m", radius_m)
    gamma = float(gamma)
    if not math.isfinite(gamma):
        raise ParameterError(f"gamma: must be finite, got {gamma!r}")

    ss = seed_sequence(seed)
    b = make_births(params, births, child_rng(ss, "births"))
    rng = child_rng(ss, "engine")
    if method == "records":
        ev = run_records(params, b, eps_max, rng)
    elif method == "matrix":
        ev = run_matrix(params, b, eps_max, rng)
    else:
        ev = run_stepped(params, b, eps_max, rng, d_eps)

    order, eps = time_order(ev["eps"], return_sorted=True)
    n = eps.size
    line, k, s = _gather_ints(order, ev["line"], ev["k_before"], ev["s"])
    if births == "stratified" and params.beta > 0 and n > params.N0:
        # recomputing is cheaper than a random gather from b for big catalogs
        eps_star = -params.beta * np.log1p(-(line + 0.5) / params.N0)
    else:
        eps_star = b[line]
    xloc = np.maximum(eps - eps_star, 0.0)
    df_n = force_jump(params, xloc, k, s)
    amp = s.astype(float)
    if gamma != 1.0:
        amp **= gamma
    px, py = lattice_positions(params.N0, radius_m, child_rng(ss, "layout"))
    pos = (px + 1j * py)[line]  # one gather for both coordinates (columns are views of it)
    z = child_rng(ss, "z").uniform(0.0, height_m, n)
    df = pd.DataFrame({
        "event_id": np.arange(n, dtype=np.int64),
        "eps": eps,
        "time_s": eps * (height_m / speed_m_s),
        "line_id": line,
        "eps_star": eps_star,
        "k_before": k,
        "s": s,
        "df_n": df_n,
        "amp_src": amp,
        "x_m": pos.real,
        "y_m": pos.imag,
        "z_m": z,
    }, copy=False)  # no consolidation copy of millions of rows
    df.attrs["metadata"] = {
        "params": params.to_dict(),
        "seed": _seed_record(seed, ss),
        "eps_max": eps_max,
        "method": method,
        "d_eps": d_eps,
        "births": births,
        "height_m": height_m,
        "speed_m_s": speed_m_s,
        "radius_m": radius_m,
        "gamma": gamma,
        "n_lines": params.N0,
    }
    return df
