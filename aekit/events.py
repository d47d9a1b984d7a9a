"""Events: hits associated across channels with the Vallen VisualAE event-builder rules.

Rules (as in vallenae's ``EventBuilder``, which the tests use as the reference):

- Hits are taken in time order (onset_ns, then channel). Hits on unused channels are dropped.
- A hit opens an event if its channel is *normal* and the last listed hit seen before it is
  more than FHCDT (first-hit channel discrimination time) earlier. Every listed hit that
  could open an event resets this timer, so a burst of activity opens only after a quiet gap;
  a hit on a *guard* channel (or a *combined* one, which acts as guard when it would come
  first) never opens an event and inhibits the next FHCDT.
- A hit joins the open event while it is within DT1X of the event's first hit and within
  DTNX of the event's previous hit; otherwise the event closes and the hit may open the next.
- A second hit on a channel already in the event closes the event; that hit is discarded (it
  belongs to neither event) but still resets the FHCDT timer. With
  ``allow_multiple_hits_per_channel`` it joins instead.
- Crosstalk: hits on *all* channels of the run within ``crosstalk_tol_s`` of each other
  (an electrical pick-up arrives at the same instant everywhere, ObsPy issue 1710) are
  flagged; the event holding them is flagged too. ``reject_crosstalk`` drops them before the
  association.

Speed: the state machine is sequential only inside a *cluster* of hits whose gaps are all
below ``max(min(DT1X, DTNX), FHCDT)`` — a longer gap closes any event and satisfies FHCDT, so
the state resets. Clusters are advanced in lockstep (hit k of every cluster at once, numpy
over clusters), so the Python loop runs over the position in a cluster (about the number of
channels), not over hits. When fewer than ``_TAIL`` clusters remain active (a rare long
cluster, e.g. continuous emission), their remaining hits run through a scalar loop, which is
cheaper than numpy calls on a handful of elements. Measured: benchmarks/bench_events.py.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
import pandas as pd

from aekit.errors import InputError, ParameterError
from aekit.features import _ranges, amplitude_db

__all__ = ["EVENT_COLUMNS", "associate", "build_events", "channel_functions"]

EVENT_COLUMNS = [
    "event_id",
    "onset_ns",
    "onset_s",
    "n_channels",
    "first_channel",
    "channels",
    "amplitude_v",
    "amplitude_db",
    "energy_eu",
    "crosstalk",
]

UNUSED, NORMAL, GUARD, COMBINED = 0, 1, 2, 3  # VisualAE channel functions (vallenae values)
_NAMES = {"unused": UNUSED, "normal": NORMAL, "guard": GUARD, "combined": COMBINED}
_REASONS = np.array(["", "dt1x", "dtnx", "duplicate", "end"], dtype=object)
_TAIL = 16  # below this many active clusters the scalar loop is faster than numpy calls


def _distinct(a: np.ndarray) -> np.ndarray:
    """Sorted distinct values (sort-based: numpy 2's hashing np.unique is slower here)."""
    b = np.sort(np.asarray(a))
    keep = np.ones(len(b), dtype=bool)
    keep[1:] = b[1:] != b[:-1]
    return b[keep]


def _n_distinct(group: np.ndarray, value: np.ndarray, n_groups: int) -> np.ndarray:
    """Number of distinct ``value`` per ``group`` (both non-negative ints)."""
    if len(group) == 0:
        return np.zeros(n_groups, np.int64)
    pairs = _distinct(group.astype(np.int64) * (int(value.max()) + 1) + value)
    return np.bincount(pairs // (int(value.max()) + 1), minlength=n_groups)


def _dense_channels(ch: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distinct channel numbers and each hit's index among them (O(n) for small numbers)."""
    if len(ch) and ch.min() >= 0 and ch.max() < 1 << 20:
        uniq = np.flatnonzero(np.bincount(ch))
        lut = np.zeros(int(ch.max()) + 1, np.int64)
        lut[uniq] = np.arange(len(uniq))
        return uniq.astype(np.int64), lut[ch]
    uniq = _distinct(ch)
    return uniq, np.searchsorted(uniq, ch)


def channel_functions(
    channels: Mapping[int, Any] | Iterable[int] | None, present: np.ndarray
) -> dict[int, int]:
    """Channel -> function code (0 unused, 1 normal, 2 guard, 3 combined) for ``present``.

    ``None``: every channel normal. An iterable: those normal, the rest unused. A mapping:
    values "normal" | "guard" | "combined" | "unused" (or vallenae ``ChannelFunction``);
    channels not listed are unused.
    """
    present = [int(c) for c in _distinct(present)]
    if channels is None:
        return dict.fromkeys(present, NORMAL)
    if isinstance(channels, Mapping):
        out = dict.fromkeys(present, UNUSED)
        for ch, fn in channels.items():
            if isinstance(fn, str):
                if fn.lower() not in _NAMES:
                    raise ParameterError(
                        f"channels: function of channel {ch} must be one of "
                        f"{', '.join(_NAMES)}, got {fn!r}"
                    )
                code = _NAMES[fn.lower()]
            else:
                code = int(fn)
                if code not in (0, 1, 2, 3):
                    raise ParameterError(f"channels: function code of channel {ch}: {fn!r}")
            out[int(ch)] = code
        return out
    listed = {int(c) for c in channels}
    return {c: (NORMAL if c in listed else UNUSED) for c in present}


def _check(hits: pd.DataFrame, need: Iterable[str]) -> None:
    if not isinstance(hits, pd.DataFrame):
        raise InputError(f"hits: expected a DataFrame, got {type(hits).__name__}")
    missing = [c for c in need if c not in hits.columns]
    if missing:
        raise InputError(f"hits: missing column(s) {', '.join(missing)}")


def _ns(name: str, seconds: float) -> int:
    if not (seconds is not None and np.isfinite(seconds) and seconds >= 0):
        raise ParameterError(f"{name}: must be a non-negative number of seconds, got {seconds!r}")
    return round(seconds * 1e9)


# ----------------------------------------------------------------------------- crosstalk
def crosstalk_flags(t_ns: np.ndarray, chan: np.ndarray, tol_ns: int, n_channels: int) -> np.ndarray:
    """Flag hits that are part of a group spanning all ``n_channels`` within ``tol_ns``.

    ``t_ns`` sorted. Groups are chains of gaps <= tol whose total span is also <= tol.
    """
    n = len(t_ns)
    out = np.zeros(n, dtype=bool)
    if n == 0 or n_channels < 2:
        return out
    new = np.ones(n, dtype=bool)
    new[1:] = np.diff(t_ns) > tol_ns
    grp = np.cumsum(new) - 1
    starts = np.flatnonzero(new)
    size = np.diff(np.append(starts, n))
    span = t_ns[starts + size - 1] - t_ns[starts]
    cand = (size >= n_channels) & (span <= tol_ns)  # few groups: count channels only there
    bad = np.zeros(len(starts), dtype=bool)
    if cand.any():
        on = cand[grp]
        g = np.cumsum(cand) - 1
        distinct = _n_distinct(g[grp[on]], chan[on], int(cand.sum()))
        bad[cand] = distinct >= n_channels
    return bad[grp]


# ----------------------------------------------------------------------------- state machine
def _per_cluster_distinct(cidx: np.ndarray, cs: np.ndarray, cl: np.ndarray, n_chan: int):
    """Number of distinct channels in each cluster (bit masks when there are <= 63)."""
    if n_chan <= 63:
        bits = np.left_shift(np.uint64(1), cidx.astype(np.uint64))
        return np.bitwise_count(np.bitwise_or.reduceat(bits, cs)).astype(np.int64)
    return _n_distinct(np.repeat(np.arange(len(cs)), cl), cidx, len(cs))


def _lockstep(
    t: np.ndarray,
    cidx: np.ndarray,
    fn: np.ndarray,
    n_chan: int,
    fhcdt: int,
    dt1x: int,
    dtnx: int,
    allow_multiple: bool,
) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """Event key (index of the opening hit, -1 none) of every hit; (keys, close-reason codes).

    ``t`` sorted int64 ns, ``cidx`` dense channel index, ``fn`` channel function codes.
    """
    n = len(t)
    key_of = np.full(n, -1, dtype=np.int64)
    reason: dict[int, int] = {}  # closes in the scalar tail
    if n == 0:
        return key_of, (np.zeros(0, np.int64), np.zeros(0, np.int64))
    split = max(min(dt1x, dtnx), fhcdt)
    new = np.ones(n, dtype=bool)
    new[1:] = np.diff(t) > split
    cs = np.flatnonzero(new)
    cl = np.diff(np.append(cs, n))
    nc = len(cs)
    # final state of every cluster (time order): the event still open at its end, if any
    open_end = np.zeros(nc, dtype=bool)
    first_end = np.zeros(nc, dtype=np.int64)
    last_end = np.zeros(nc, dtype=np.int64)
    key_end = np.full(nc, -1, dtype=np.int64)
    # fast path: a cluster opened by a normal channel, shorter than DT1X and DTNX, with no
    # repeated channel is one event holding all its hits (the common case: one burst)
    triv = (fn[cs] == NORMAL) & (t[cs + cl - 1] - t[cs] <= min(dt1x, dtnx))
    if not allow_multiple:
        triv &= _per_cluster_distinct(cidx, cs, cl, n_chan) == cl
    ti = np.flatnonzero(triv)
    key_of[_ranges(cs[ti], cs[ti] + cl[ti])] = np.repeat(cs[ti], cl[ti])
    open_end[ti] = True
    first_end[ti] = t[cs[ti]]
    last_end[ti] = t[cs[ti] + cl[ti] - 1]
    key_end[ti] = cs[ti]
    # the rest: hit k of every remaining cluster at once, longest clusters first so that the
    # clusters still active at step k form a prefix
    rest = np.flatnonzero(~triv)
    order = rest[np.argsort(-cl[rest], kind="stable")]
    rcs, rcl = cs[order], cl[order]
    m_total = len(order)
    is_open = np.zeros(m_total, dtype=bool)
    first = np.zeros(m_total, dtype=np.int64)
    last = np.zeros(m_total, dtype=np.int64)
    tls = np.full(m_total, np.iinfo(np.int64).min // 4, dtype=np.int64)  # last listed hit seen
    key = np.full(m_total, -1, dtype=np.int64)
    inev = np.zeros((m_total, n_chan), dtype=bool)  # channels in the open event
    close_keys: list[np.ndarray] = []
    close_codes: list[np.ndarray] = []
    k = 0
    while True:
        m = int(np.searchsorted(-rcl, -k, side="left"))  # clusters with more than k hits
        if m == 0:
            break
        if m < _TAIL:
            state = (is_open, first, last, tls, key, inev)
            _scalar_tail(
                t,
                cidx,
                fn,
                k,
                rcs[:m],
                rcl[:m],
                state,
                key_of,
                reason,
                (fhcdt, dt1x, dtnx),
                allow_multiple,
            )
            break
        h = rcs[:m] + k
        th, ch, fh = t[h], cidx[h], fn[h]
        o = is_open[:m]
        rows = np.arange(m)
        exp1 = o & (th - first[:m] > dt1x)
        exp2 = o & ~exp1 & (th - last[:m] > dtnx)
        closes = exp1 | exp2
        dup = o & ~closes & inev[rows, ch] if not allow_multiple else np.zeros(m, bool)
        join = o & ~closes & ~dup
        ended = closes | dup
        if ended.any():
            close_keys.append(key[:m][ended])
            close_codes.append(np.where(exp1, 1, np.where(exp2, 2, 3))[ended])
        tls[:m] = np.where(ended, last[:m], tls[:m])
        tls[:m] = np.where(dup, th, tls[:m])  # the discarded duplicate still resets FHCDT
        trying = ~o | closes
        prev = tls[:m].copy()
        tls[:m] = np.where(trying, th, tls[:m])
        start = trying & (fh == NORMAL) & (th - prev > fhcdt)
        is_open[:m] = (o & ~ended) | start
        first[:m] = np.where(start, th, first[:m])
        last[:m] = np.where(start | join, th, last[:m])
        key[:m] = np.where(start, h, key[:m])
        sr = rows[start]
        inev[sr] = False
        inev[sr, ch[start]] = True
        inev[rows[join], ch[join]] = True
        mem = start | join
        key_of[h[mem]] = key[:m][mem]
        k += 1
    open_end[order], first_end[order] = is_open, first
    last_end[order], key_end[order] = last, key
    # an event open at the end of a cluster is closed by the next cluster's first hit, which
    # is more than split = max(min(DT1X, DTNX), FHCDT) later: DT1X or DTNX has expired
    oc = np.flatnonzero(open_end)
    nxt = oc + 1
    code = np.full(len(oc), 4, dtype=np.int64)
    has = nxt < nc
    tn = t[cs[nxt[has]]]
    code[has] = np.where(tn - first_end[oc[has]] > dt1x, 1, 2)
    # each event closes once: in the lockstep, in the scalar tail or at its cluster's end
    keys = np.concatenate([*close_keys, np.fromiter(reason, np.int64, len(reason)), key_end[oc]])
    codes = np.concatenate(
        [*close_codes, np.fromiter(reason.values(), np.int64, len(reason)), code]
    )
    return key_of, (keys, codes)


def _scalar_tail(
    t: np.ndarray,
    cidx: np.ndarray,
    fn: np.ndarray,
    k: int,
    cs: np.ndarray,
    cl: np.ndarray,
    state: tuple[np.ndarray, ...],
    key_of: np.ndarray,
    reason: dict[int, int],
    times: tuple[int, int, int],
    allow_multiple: bool,
) -> None:
    """The same state machine, hit by hit, for the few long clusters left (from position k).

    Updates ``state`` (is_open, first, last, tls, key, inev per cluster) in place.
    """
    is_open, first, last, tls, key, inev = state
    fhcdt, dt1x, dtnx = times
    for r in range(len(cs)):
        op, f0, l0, ls, ky = bool(is_open[r]), int(first[r]), int(last[r]), int(tls[r]), int(key[r])
        chans = set(np.flatnonzero(inev[r]).tolist())
        for h in range(int(cs[r]) + k, int(cs[r] + cl[r])):
            th, ch, fh = int(t[h]), int(cidx[h]), int(fn[h])
            trying = not op
            if op:
                code = 1 if th - f0 > dt1x else (2 if th - l0 > dtnx else 0)
                if code == 0 and not allow_multiple and ch in chans:
                    code = 3
                if code:
                    reason[ky] = code
                    op = False
                    ls = l0
                    if code == 3:
                        ls = th
                        continue
                    trying = True
                else:
                    chans.add(ch)
                    l0 = th
                    key_of[h] = ky
            if trying:
                prev, ls = ls, th
                if fh == NORMAL and th - prev > fhcdt:
                    op, f0, l0, ky, chans = True, th, th, h, {ch}
                    key_of[h] = ky
        is_open[r], first[r], last[r], tls[r], key[r] = op, f0, l0, ls, ky


# ----------------------------------------------------------------------------- public
def associate(
    hits: pd.DataFrame,
    *,
    fhcdt_s: float = 200e-6,
    dt1x_s: float = 200e-6,
    dtnx_s: float = 200e-6,
    channels: Mapping[int, Any] | Iterable[int] | None = None,
    allow_multiple_hits_per_channel: bool = False,
    crosstalk_tol_s: float = 1e-6,
    n_channels: int | None = None,
    reject_crosstalk: bool = False,
) -> pd.DataFrame:
    """Assign every hit to an event (or none) with the VisualAE rules.

    Parameters
    ----------
    hits : DataFrame
        Hit table with at least ``channel`` and ``onset_ns`` (int64 ns).
    fhcdt_s, dt1x_s, dtnx_s : float
        First-hit channel discrimination time, maximum time from the first hit, maximum time
        from the previous hit; seconds (converted to integer ns). The defaults (200 us) cover
        the ~100 us travel-time spread of a 140 mm water-filled cylinder.
    channels : None, iterable or mapping
        Channel functions, see :func:`channel_functions`.
    allow_multiple_hits_per_channel : bool
        Keep further hits of a channel in the event instead of closing it.
    crosstalk_tol_s : float
        Hits on all channels within this span (s) are flagged as crosstalk.
    n_channels : int, optional
        Number of channels of the set-up for the crosstalk test (default: distinct channels in
        ``hits``; with one channel nothing is crosstalk).
    reject_crosstalk : bool
        Leave crosstalk hits out of the association (event_id -1).

    Returns
    -------
    DataFrame
        A copy of ``hits`` (same index and order) plus ``event_id`` (int64, numbered in time
        order from 0; -1 not in an event), ``event_rank`` (arrival order in the event, 0 = first
        hit; -1), ``dt_first_ns`` (ns since the event's first hit; -1) and ``crosstalk`` (bool).
    """
    r = _associate(
        hits,
        fhcdt_s,
        dt1x_s,
        dtnx_s,
        channels,
        allow_multiple_hits_per_channel,
        crosstalk_tol_s,
        n_channels,
        reject_crosstalk,
    )
    out = hits.copy()
    inv = np.empty_like(r["order"])
    inv[r["order"]] = np.arange(len(inv))
    out["event_id"] = r["event_id"][inv]
    out["event_rank"] = r["rank"][inv]
    out["dt_first_ns"] = r["dt"][inv]
    out["crosstalk"] = r["crosstalk"][inv]
    return out


def _associate(
    hits: pd.DataFrame,
    fhcdt_s: float,
    dt1x_s: float,
    dtnx_s: float,
    channels: Mapping[int, Any] | Iterable[int] | None,
    allow_multiple: bool,
    crosstalk_tol_s: float,
    n_channels: int | None,
    reject_crosstalk: bool,
) -> dict[str, np.ndarray]:
    """The association on time-sorted arrays: ``order`` (rows of ``hits`` in time order) and,
    in that order, ``t``, ``channel``, ``event_id``, ``rank``, ``dt``, ``crosstalk``; plus
    ``codes``, the close-reason code of every event (by event_id)."""
    _check(hits, ["channel", "onset_ns"])
    fhcdt, dt1x, dtnx = _ns("fhcdt_s", fhcdt_s), _ns("dt1x_s", dt1x_s), _ns("dtnx_s", dtnx_s)
    tol = _ns("crosstalk_tol_s", crosstalk_tol_s)
    t_all = hits["onset_ns"].to_numpy(dtype=np.int64)
    ch_all = hits["channel"].to_numpy(dtype=np.int64)
    dtv = np.diff(t_all)
    if np.all((dtv > 0) | ((dtv == 0) & (np.diff(ch_all) >= 0))):
        order = np.arange(len(t_all))  # already in time order (detect_hits sorts): skip the sort
        t, ch = t_all, ch_all
    else:
        order = np.lexsort((ch_all, t_all))
        t, ch = t_all[order], ch_all[order]
    uniq, cpos = _dense_channels(ch)
    n_tot = int(n_channels) if n_channels is not None else len(uniq)
    xt = crosstalk_flags(t, ch, tol, n_tot)
    funcs = channel_functions(channels, uniq)
    code = np.array([funcs[c] for c in uniq.tolist()], dtype=np.int64)
    fn = code[cpos] if len(ch) else np.zeros(0, np.int64)
    listed = fn != UNUSED
    if reject_crosstalk:
        listed &= ~xt
    sel = np.flatnonzero(listed)
    key_sel, reason = _lockstep(
        t[sel],
        cpos[sel],
        fn[sel],
        max(len(uniq), 1),
        fhcdt,
        dt1x,
        dtnx,
        allow_multiple,
    )
    key = np.full(len(t), -1, np.int64)
    key[sel] = np.where(key_sel >= 0, sel[np.maximum(key_sel, 0)], -1)
    event_id, rank, dt = _number(key, t)
    # close reasons are keyed by the opening hit (index into sel); events number openings
    opening = key[key >= 0]
    opening = opening[np.append(True, np.diff(opening) != 0)] if len(opening) else opening
    codes = np.zeros(len(opening), np.int64)
    kk, vv = reason
    if len(kk):
        codes[np.searchsorted(opening, sel[kk])] = vv
    return {
        "order": order,
        "t": t,
        "channel": ch,
        "event_id": event_id,
        "rank": rank,
        "dt": dt,
        "crosstalk": xt,
        "codes": codes,
    }


def _number(key: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Event ids in time order (keys are opening-hit indices), ranks and time since first."""
    n = len(key)
    event_id = np.full(n, -1, np.int64)
    rank = np.full(n, -1, np.int64)
    dt = np.full(n, -1, np.int64)
    mem = key >= 0
    if not mem.any():
        return event_id, rank, dt
    # member keys are non-decreasing in time order (one open event at a time, clusters
    # disjoint), so runs of equal keys are the events, already numbered in time order
    km = key[mem]
    newev = np.append(True, np.diff(km) != 0)
    opening = km[newev]
    eid = np.cumsum(newev) - 1
    event_id[mem] = eid
    idx = np.flatnonzero(mem)
    starts = np.flatnonzero(newev)  # members of one event are contiguous, in time order
    counts = np.diff(np.append(starts, len(idx)))
    rank[idx] = np.arange(len(idx)) - np.repeat(starts, counts)
    dt[idx] = t[idx] - t[opening[eid]]
    return event_id, rank, dt


def build_events(
    hits: pd.DataFrame,
    *,
    fhcdt_s: float = 200e-6,
    dt1x_s: float = 200e-6,
    dtnx_s: float = 200e-6,
    channels: Mapping[int, Any] | Iterable[int] | None = None,
    allow_multiple_hits_per_channel: bool = False,
    crosstalk_tol_s: float = 1e-6,
    n_channels: int | None = None,
    reject_crosstalk: bool = False,
) -> pd.DataFrame:
    """Events table from a hits table (parameters as :func:`associate`).

    Returns
    -------
    DataFrame
        Contract columns :data:`EVENT_COLUMNS`: event_id, onset_ns (first hit, int64 ns),
        onset_s (first hit's onset_s, or seconds since the first hit of the table when the
        hits have no onset_s), n_channels (distinct channels), first_channel, channels
        (arrival order, e.g. "3,1,2"), amplitude_v (max over the hits, V), amplitude_db,
        energy_eu (sum, eu), crosstalk (any hit flagged); plus n_hits, signal_strength_vs
        (sum, V s, when the hits have it), dt_ns (ns since the first hit in arrival order,
        e.g. "0,370,4200"), duration_ns (last minus first hit) and close_reason ("dt1x",
        "dtnx", "duplicate" or "end").
    """
    _check(hits, ["channel", "onset_ns", "amplitude_v", "energy_eu"])
    r = _associate(
        hits,
        fhcdt_s,
        dt1x_s,
        dtnx_s,
        channels,
        allow_multiple_hits_per_channel,
        crosstalk_tol_s,
        n_channels,
        reject_crosstalk,
    )
    # members in time order are grouped by event (event ids never interleave) and ranked
    mem = np.flatnonzero(r["event_id"] >= 0)
    eid = r["event_id"][mem]
    n_ev = int(eid[-1]) + 1 if len(eid) else 0
    if n_ev == 0:
        return _empty_events("signal_strength_vs" in hits.columns)
    rows = r["order"][mem]  # rows of hits
    counts = np.bincount(eid, minlength=n_ev)
    offs = np.cumsum(counts) - counts
    t = r["t"][mem]
    ch = r["channel"][mem]
    amp = hits["amplitude_v"].to_numpy(float)[rows]
    en = hits["energy_eu"].to_numpy(float)[rows]
    xt = r["crosstalk"][mem]
    if "onset_s" in hits.columns:
        onset_s = hits["onset_s"].to_numpy(float)[rows[offs]]
    else:
        onset_s = (t[offs] - t[offs].min()) / 1e9
    uniq, cpos = _dense_channels(ch)
    if len(uniq) <= 63:  # distinct channels per event from OR-ed bit masks, O(n)
        bits = np.left_shift(np.uint64(1), cpos.astype(np.uint64))
        distinct = np.bitwise_count(np.bitwise_or.reduceat(bits, offs)).astype(np.int64)
    else:
        distinct = _n_distinct(eid, ch, n_ev)
    out = {
        "event_id": np.arange(n_ev, dtype=np.int64),
        "onset_ns": t[offs],
        "onset_s": onset_s,
        "n_channels": distinct.astype(np.int64),
        "first_channel": ch[offs],
        "channels": _join(ch, counts, offs),
        "amplitude_v": np.maximum.reduceat(amp, offs),
        "energy_eu": np.add.reduceat(en, offs),
        "crosstalk": np.logical_or.reduceat(xt, offs),
        "n_hits": counts.astype(np.int64),
    }
    out["amplitude_db"] = amplitude_db(out["amplitude_v"])
    if "signal_strength_vs" in hits.columns:
        ss = hits["signal_strength_vs"].to_numpy(float)[rows]
        out["signal_strength_vs"] = np.add.reduceat(ss, offs)
    out["dt_ns"] = _join(t - np.repeat(t[offs], counts), counts, offs)
    out["duration_ns"] = t[offs + counts - 1] - t[offs]
    out["close_reason"] = _REASONS[r["codes"]]
    df = pd.DataFrame(out)
    extra = [c for c in df.columns if c not in EVENT_COLUMNS]
    return df[EVENT_COLUMNS + extra]


def _join(
    values: np.ndarray, counts: np.ndarray, offs: np.ndarray
) -> pd.api.extensions.ExtensionArray:
    """Comma-joined decimal values per event ("3,1,2"), for non-negative int64 ``values``.

    Built as one ASCII buffer with vectorised digit arithmetic and handed to Arrow as the
    data of a string array (offsets = bytes per event), i.e. pandas' own "str" storage:
    joining per event in Python, with numpy string ufuncs or through Python str objects was
    the slowest step of event building (3-10x slower at 1e6 hits).
    """
    import pyarrow as pa

    v = np.asarray(values, np.int64)
    if len(counts) == 0:
        return pd.array(np.zeros(0, dtype=object), dtype="str")
    if v.min() < 0:
        raise ParameterError("internal: _join expects non-negative integers")
    nd = np.ones(len(v), np.int64)
    p = 10
    while p <= v.max():  # digits per value
        nd += v >= p
        p *= 10
    width = int(nd.max())
    # one row per value: its digits right-aligned, then a comma (none after an event's last
    # value); a boolean mask keeps the used cells and row-major order yields the text
    cells = np.empty((len(v), width + 1), dtype=np.uint8)
    # digit columns from the right by repeated divmod (int32 when it fits: 2-D int64 floor
    # division was 10x slower)
    rest = v.astype(np.int32) if v.max() < 2**31 else v.copy()
    for j in range(width - 1, -1, -1):
        rest, digit = np.divmod(rest, 10)
        cells[:, j] = digit
    cells[:, :width] += 48
    cells[:, width] = ord(",")
    last = np.zeros(len(v), dtype=bool)
    last[offs + counts - 1] = True
    keep = np.empty((len(v), width + 1), dtype=bool)
    keep[:, :width] = np.arange(width)[None, :] >= (width - nd)[:, None]
    keep[:, width] = ~last
    data = cells[keep]
    nbytes = np.add.reduceat(nd + ~last, offs)  # bytes per event
    ends = np.cumsum(nbytes)
    big = ends[-1] >= 2**31
    off = np.zeros(len(counts) + 1, np.int64 if big else np.int32)
    off[1:] = ends
    kind = pa.LargeStringArray if big else pa.StringArray
    arr = kind.from_buffers(len(counts), pa.py_buffer(off), pa.py_buffer(data))
    return pd.array(arr, dtype="str")


def _empty_events(with_ss: bool) -> pd.DataFrame:
    cols: dict[str, Any] = {
        "event_id": np.int64,
        "onset_ns": np.int64,
        "onset_s": float,
        "n_channels": np.int64,
        "first_channel": np.int64,
        "channels": "str",
        "amplitude_v": float,
        "amplitude_db": float,
        "energy_eu": float,
        "crosstalk": bool,
        "n_hits": np.int64,
    }
    if with_ss:
        cols["signal_strength_vs"] = float
    cols.update({"dt_ns": "str", "duration_ns": np.int64, "close_reason": "str"})
    return pd.DataFrame({c: pd.Series(dtype=d) for c, d in cols.items()})
