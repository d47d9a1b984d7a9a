"""Building ``tr.stats`` entries cheaply."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from obspy.core import AttribDict


def plain_attribdict(items: Mapping[str, Any]) -> AttribDict:
    """``AttribDict(items)`` for items with plain values (numbers, strings, None).

    A plain AttribDict keeps its items in ``__dict__``; its constructor sets them one by one
    through ``__setitem__`` and its checks (~6.5 us for the 8 fields of ``stats.aekit``,
    ~1.3 us this way: once per trace, 800 times per triggered file). Mapping values would be
    converted to AttribDicts by the constructor: they go through it.
    """
    if type(AttribDict.defaults) is not dict or AttribDict.defaults or AttribDict.readonly \
            or any(isinstance(v, Mapping) for v in items.values()):
        return AttribDict(items)
    out = AttribDict.__new__(AttribDict)
    out.__dict__.update(items)
    return out
