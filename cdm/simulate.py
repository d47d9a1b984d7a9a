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

import functools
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
_CHUNK = 1 << 17  # events per chunk of the catalog build (temporaries stay in cache)
_PACK_MIN = 1 << 16  # below this many events three plain gathers are cheaper than packing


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


@functools.lru_cache(maxsize=8)
def _lattice_sites(n: int, radius_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The n lattice sites of :func:`lattice_positions` before shuffling (cached, read-only)."""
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
    x, y = x * scale, y * scale
    x.flags.writeable = False
    y.flags.writeable = False
    return x, y


def lattice_positions(n: int, radius_m: float, rng: np.random.Generator
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Positions (m) of n lines: a random map of line ids onto a square lattice in a disk.

    Lattice pitch 2R / sqrt(4n/pi) (n sites per disk area); the n sites closest to the centre
    are used (the few outside radius R are pulled onto the rim) and shuffled.
    """
    x, y = _lattice_sites(int(n), float(radius_m))
    perm = rng.permutation(n)
    return x[perm], y[perm]


def _power(x: np.ndarray, alpha: float) -> np.ndarray:
    """x^alpha with cheap exact forms for the common exponents (Hertz 1.5, linear 1)."""
    if alpha == 1.0:
        return x.copy()
    if alpha == 1.5:
        return x * np.sqrt(x)
    if alpha == 2.0:
        return x * x
    return x**alpha


def _use_tables(params: Params, n: int) -> bool:
    return params.finite_K and params.K <= 1_000_000 and n > 4 * params.K


def force_jump(params: Params, x: np.ndarray, k: np.ndarray, s: np.ndarray,
               tables: bool | None = None) -> np.ndarray:
    """Force jump of a line (N): E0 a^k (a^s - 1) x^alpha, a^s - 1 by expm1 (a close to 1).

    For finite K and many events the factors a^k and a^s - 1 come from tables over 0..K
    (small, cache resident), which is cheaper than two transcendentals per event; ``tables``
    forces the choice (the two forms may differ in the last bit).
    """
    ln_a = params.ln_a
    if tables is None:
        tables = _use_tables(params, k.size)
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        if tables:
            a_k, a_s1 = _jump_tables(ln_a, int(params.K))
            out = _power(x, params.alpha)
            out *= a_k[k]
            out *= a_s1[s]
        else:
            out = np.exp(k * ln_a + params.alpha * np.log(x)) * np.expm1(s * ln_a)
        out *= params.E0
    return out


@functools.lru_cache(maxsize=8)
def _jump_tables(ln_a: float, K: int) -> tuple[np.ndarray, np.ndarray]:
    """a^k and a^s - 1 for k, s = 0..K (cached: one simulate call reuses them per chunk)."""
    idx = np.arange(K + 1)
    with np.errstate(over="ignore"):
        return np.exp(idx * ln_a), np.expm1(idx * ln_a)


def time_order(eps: np.ndarray, return_sorted: bool = False, out: np.ndarray | None = None):
    """Permutation that sorts strains (>= 0), identical to a stable argsort, but faster.

    numpy's argsort costs ~5x its int64 sort (which has a SIMD path): pack the event index
    into the low mantissa bits of each strain (the bits of a positive float64 order like an
    int64), sort the int64 keys, read the indices back, and finish with a stable argsort of
    the then nearly sorted strains (timsort: linear on sorted runs). ``out`` receives the
    sorted strains when given (``return_sorted`` then returns it).
    """
    n = eps.size
    if n < 2 or not (eps >= 0).all():
        idx = np.argsort(eps, kind="stable")
        if not return_sorted:
            return idx
        return idx, np.take(eps, idx, out=out)
    ib = int(n - 1).bit_length()
    mask = np.int64((1 << ib) - 1)
    key = np.ascontiguousarray(eps, dtype=np.float64).view(np.int64) & ~mask
    key |= np.arange(n, dtype=np.int64)
    key.sort()
    idx = np.bitwise_and(key, mask, out=key)  # in place: no second index array
    e = np.take(eps, idx, out=out)
    if (e[1:] < e[:-1]).any():  # keys tied on the high bits: fix the few local inversions
        fix = np.argsort(e, kind="stable")
        idx = idx[fix]
        e[...] = e[fix]
    return (idx, e) if return_sorted else idx


# catalog layout: two blocks (int64 and float64 columns), each column one contiguous row, so
# the DataFrame is built without a copy (pandas >= 3 takes blocks as they are)
_INT_ROWS = ("event_id", "line_id", "k_before", "s")
_FLOAT_ROWS = ("eps", "time_s", "eps_star", "df_n", "amp_src", "x_m", "y_m", "z_m")


def _pack(cols: tuple[np.ndarray, ...]) -> tuple[np.ndarray | None, list[int]]:
    """Non-negative int64 columns bit-packed into one int64 (None if they do not fit).

    Random gathers dominate the cost of big catalogs; packing makes three of them one.
    """
    bits = [max(int(c.max()).bit_length(), 1) if c.size else 1 for c in cols]
    if sum(bits) > 63 or any(c.size and c.min() < 0 for c in cols):
        return None, bits
    packed = cols[0].astype(np.int64, copy=True)
    shift = bits[0]
    for c, nb in zip(cols[1:], bits[1:], strict=True):
        packed |= c.astype(np.int64, copy=False) << np.int64(shift)
        shift += nb
    return packed, bits


def _catalog_frame(ints: np.ndarray, floats: np.ndarray) -> pd.DataFrame:
    n = ints.shape[1]
    try:
        from pandas.api.internals import create_dataframe_from_blocks
    except ImportError:  # pandas < 3: one array per column, no consolidation copy
        cols = dict(zip(_INT_ROWS, ints, strict=True)) | dict(zip(_FLOAT_ROWS, floats,
                                                                   strict=True))
        return pd.DataFrame({c: cols[c] for c in CATALOG_COLUMNS}, copy=False)
    columns, at_int, at_float = _catalog_layout()
    return create_dataframe_from_blocks([(ints, at_int), (floats, at_float)],
                                        index=pd.RangeIndex(n), columns=columns)


@functools.cache
def _catalog_layout() -> tuple[pd.Index, np.ndarray, np.ndarray]:
    """Column Index (built once: a str Index costs ~30 us) and the two blocks' placements."""
    where = {c: i for i, c in enumerate(CATALOG_COLUMNS)}
    return (pd.Index(CATALOG_COLUMNS), np.array([where[c] for c in _INT_ROWS]),
            np.array([where[c] for c in _FLOAT_ROWS]))


def _catalog(params: Params, ev: dict[str, np.ndarray], b: np.ndarray, births: str,
             pos: np.ndarray, zrng: np.random.Generator, height_m: float, t_per_eps: float,
             gamma: float) -> pd.DataFrame:
    """Time-ordered catalog DataFrame from the engine's raw events (which it consumes).

    Works in chunks of _CHUNK events in time order, writing each column straight into its
    row of the output blocks: temporaries stay small and cache resident, and the peak memory
    is the catalog plus two arrays of the raw events (fresh memory is slow to touch).
    """
    n = ev["eps"].size
    raw = (ev.pop("line"), ev.pop("k_before"), ev.pop("s"))
    packed, bits = _pack(raw) if n > _PACK_MIN else (None, [])
    if packed is not None:
        raw = None  # the packed copy replaces them: free the memory now
    ints = np.empty((4, n), dtype=np.int64)
    floats = np.empty((8, n))
    order, _ = time_order(ev.pop("eps"), return_sorted=True, out=floats[0])
    recompute = births == "stratified" and params.beta > 0 and n > params.N0
    tables = _use_tables(params, n)  # one choice per catalog, not per chunk
    masks = [np.int64((1 << nb) - 1) for nb in bits]
    with np.errstate(over="ignore", invalid="ignore"):
        for c0 in range(0, n, _CHUNK):
            c1 = min(c0 + _CHUNK, n)
            o = order[c0:c1]
            event_id, line, k, s = ints[:, c0:c1]
            eps, t, eps_star, df_n, amp, x, y, z = floats[:, c0:c1]
            if packed is not None:
                g = packed[o]
                shift = 0
                for col, nb, m in zip((line, k, s), bits, masks, strict=True):
                    np.bitwise_and(g >> np.int64(shift) if shift else g, m, out=col)
                    shift += nb
            else:
                for col, src in zip((line, k, s), raw, strict=True):
                    np.take(src, o, out=col)
            event_id[:] = np.arange(c0, c1, dtype=np.int64)
            np.multiply(eps, t_per_eps, out=t)
            if recompute:  # cheaper than a random gather from b for big catalogs
                np.log1p(-(line + 0.5) / params.N0, out=eps_star)
                eps_star *= -params.beta
            else:
                np.take(b, line, out=eps_star)
            df_n[:] = force_jump(params, np.maximum(eps - eps_star, 0.0), k, s, tables=tables)
            amp[:] = s
            if gamma != 1.0:
                amp **= gamma
            p = pos[line]
            x[:] = p.real
            y[:] = p.imag
            zrng.random(out=z)
            z *= height_m
    return _catalog_frame(ints, floats)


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
    b = make_births(params, births, child_rng(ss, "births") if births == "random" else None)
    rng = child_rng(ss, "engine")
    if method == "records":
        ev = run_records(params, b, eps_max, rng)
    elif method == "matrix":
        ev = run_matrix(params, b, eps_max, rng)
    else:
        ev = run_stepped(params, b, eps_max, rng, d_eps)
    px, py = lattice_positions(params.N0, radius_m, child_rng(ss, "layout"))
    df = _catalog(params, ev, b, births, px + 1j * py, child_rng(ss, "z"),
                  height_m, height_m / speed_m_s, gamma)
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
