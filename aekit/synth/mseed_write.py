"""MiniSEED writer for synthetic records, only where the format round-trips.

MiniSEED v2 stores record start times to 1 us: at 2, 5 or 10 MHz ObsPy reads a written
trace back split into pieces (spec signals.md section 1). This writer therefore accepts only
sampling rates that divide 1 MHz, so that every sample time is a whole number of
microseconds, and each file is read back and compared (samples, sampling rate, start time
to the nanosecond) before it is renamed into place: by :func:`aekit.io.write.write` when it
is installed, else here.

Traces: network ``AE``, station ``SYN``, location empty, channel code = the channel number
in three digits (``001``; aekit's reader takes the channel number from those digits);
samples float32 volts (FLOAT32 encoding), equal to what the ``.tradb`` of the same run
decodes to (int16 counts times the same LSB).
Triggered mode writes one trace per record; continuous mode one trace per channel.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

import numpy as np

from aekit.errors import OutputError, ParameterError

__all__ = ["MseedWriter", "channel_code", "check_mseed_rate"]


def check_mseed_rate(fs: float) -> int:
    """Return fs as int if MiniSEED round-trips it (fs divides 1 MHz), else raise."""
    fs_int = round(float(fs)) if np.isfinite(fs) else 0
    if fs_int != fs or fs_int < 1 or 1_000_000 % fs_int:
        raise ParameterError(
            f"fs: MiniSEED stores start times to 1 us and reads {fs:g} Hz traces back split or "
            "shifted; use format='tradb' or a rate that divides 1 MHz (1e6, 500e3, 250e3, ...)"
        )
    return fs_int


def channel_code(channel: int) -> str:
    """SEED channel code of a channel number: ``001`` .. ``999`` (3 characters)."""
    if not 1 <= channel <= 999:
        raise ParameterError(f"channel {channel}: MiniSEED channel codes allow channels 1..999")
    return f"{channel:03d}"


class MseedWriter:
    """Collect records, write one MiniSEED file, verify it by reading back, rename into place.

    Same ``write`` signature as :class:`~aekit.synth.tradb_write.TradbWriter`.
    """

    def __init__(
        self, path: str | os.PathLike[str], lsb_v: float, fs: float, layout: str = "triggered"
    ) -> None:
        self.path = Path(path)
        self.fs = check_mseed_rate(fs)
        self.lsb = np.float32(lsb_v)
        self.layout = layout
        self.tmp = self.path.with_name(f".{self.path.stem}.{os.getpid()}.tmp.mseed")
        self._pieces: list[tuple[int, int, np.ndarray]] = []  # (channel, start_sample, volts)
        self.n_written = 0

    def write(self, start_sample, trai, channel, pretrigger, threshold_counts, counts) -> None:
        """Keep the records (float32 volts); they are written at :meth:`close`."""
        volts = np.multiply(counts, self.lsb, dtype=np.float32)
        for s, c, row in zip(np.asarray(start_sample).tolist(), np.asarray(channel).tolist(),
                             volts, strict=True):
            self._pieces.append((int(c), int(s), row))
        self.n_written += len(volts)

    def _traces(self) -> list[tuple[int, int, np.ndarray]]:
        if self.layout != "continuous":
            return self._pieces
        out = []  # consecutive chunks of a channel become one trace
        for c in sorted({p[0] for p in self._pieces}):
            parts = sorted((p for p in self._pieces if p[0] == c), key=lambda p: p[1])
            out.append((c, parts[0][1], np.concatenate([p[2] for p in parts])))
        return out

    def close(self) -> Path:
        from obspy import Stream, Trace, UTCDateTime, read

        traces = self._traces()
        ns_per_sample = 1_000_000_000 // self.fs
        st = Stream()
        for c, s, data in traces:
            tr = Trace(data=np.ascontiguousarray(data, dtype=np.float32))
            tr.stats.network, tr.stats.station, tr.stats.channel = "AE", "SYN", channel_code(c)
            tr.stats.sampling_rate = float(self.fs)
            tr.stats.starttime = UTCDateTime(ns=s * ns_per_sample)
            st.append(tr)
        # libmseed returns the records of one trace id together when reading: write them in
        # (id, start) order so that the read-back comes in the written order
        st.traces.sort(key=lambda t: (t.id, t.stats.starttime.ns))
        try:
            from aekit.io.write import write as checked_write
        except ImportError:  # the reader's checked writer has not landed: check here
            checked_write = None
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if checked_write is not None:
            checked_write(st, self.path, "MSEED", encoding="FLOAT32")
            return self.path
        try:
            st.write(str(self.tmp), format="MSEED", encoding="FLOAT32")
            back = read(str(self.tmp), format="MSEED")
        except OSError as exc:
            self.abort()
            raise OutputError(f"{self.path}: cannot write MiniSEED ({exc})") from exc
        back.traces.sort(key=lambda t: (t.id, t.stats.starttime.ns))
        ok = len(back) == len(st) and all(
            a.stats.starttime.ns == b.stats.starttime.ns
            and a.stats.sampling_rate == b.stats.sampling_rate
            and a.stats.channel == b.stats.channel
            and np.array_equal(a.data, b.data)
            for a, b in zip(st, back, strict=True)
        )
        if not ok:
            self.abort()
            raise OutputError(
                f"{self.path}: MiniSEED read back differs from what was written "
                f"({len(back)} traces for {len(st)}); not written"
            )
        os.replace(self.tmp, self.path)
        return self.path

    def abort(self) -> None:
        with contextlib.suppress(OSError):
            self.tmp.unlink()

    def __enter__(self) -> MseedWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
