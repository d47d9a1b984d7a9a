"""Vallen ``.tradb`` writer (transient-recorder SQLite database), read back by vallenae.

The database is created by vallenae (``TraDatabase.create``: the schema of vallenae 0.14,
TimeBase 1e7 ticks per second), then one ``tr_params`` row per channel is inserted with SQL
(vallenae has no writer for it; its own tests do the same), then the records.

Records are inserted with one ``executemany`` in a transaction per chunk instead of
``TraDatabase.write``, for two reasons:

- ``TraDatabase.write`` stores ``int(time * timebase)``: the float product truncates, and
  for 6.4 % of the sample indices below 1e6 at 10 MHz (k / 1e7 * 1e7 < k) the record lands
  one tick (100 ns, one sample) early. Here Time is integer sample arithmetic:
  ``trigger_sample * (timebase // fs)``, exact.
- it commits one transaction per record: 2.3-4.1x slower (wall, three runs) than one
  ``executemany`` per chunk for 4096-sample records (benchmarks/bench_synth.py).

Samples are int16 counts of ``TR_mV`` millivolts (DataFormat 0, uncompressed), so vallenae
decodes them to ``counts * TR_mV * 1e-3`` volts (float32).

Threshold: ``Thr`` is stored in units of ``ADC_µV`` = LSB / 16 as ``16 * thr_counts - 1``, so
it reads back 1/16 count below ``thr_counts`` LSB: a sample of ``thr_counts`` counts is at or
above the stored threshold whatever the float rounding of ``TR_mV * 1e-3`` against
``ADC_µV * 1e-6`` (equal in exact arithmetic, not always in binary). The file is written under a
temporary ``.tradb`` name in the target directory and renamed into place when complete.
"""

from __future__ import annotations

import contextlib
import os
import sqlite3
from pathlib import Path

import numpy as np

from aekit.errors import OutputError, ParameterError

__all__ = ["TIMEBASE", "TradbWriter", "ticks_per_sample"]

TIMEBASE = 10_000_000  # ticks per second of vallenae's schema
THR_SUBCOUNTS = 16  # threshold resolution: 1/16 count


def ticks_per_sample(fs: float) -> int:
    """Timebase ticks per sample; fs must divide the 1e7 timebase for exact record times."""
    fs_int = round(float(fs)) if np.isfinite(fs) else 0
    if fs_int != fs or fs_int < 1 or TIMEBASE % fs_int:
        raise ParameterError(
            f"fs: {fs:g} Hz does not divide the .tradb timebase of 1e7 ticks/s "
            "(use e.g. 10e6, 5e6, 2e6, 1e6, 500e3), record times would not be exact"
        )
    return TIMEBASE // fs_int


class TradbWriter:
    """Write one ``.tradb`` database; use as a context manager.

    Parameters
    ----------
    path : path-like
        Target file (must end in ``.tradb``).
    channels : sequence of int
        Channel numbers; each gets a ``tr_params`` row with ID = channel.
    lsb_v : float
        Volts per int16 count (``TR_mV = lsb_v * 1e3``; ``ADC_µV = lsb_v * 1e6 / 16``, the
        unit of the stored threshold).
    fs : float
        Sampling rate in Hz (must divide 1e7).
    layout : {"triggered", "continuous"}
        Stored in ``tr_globalinfo`` under the extra key ``aekit_layout``.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        channels: list[int],
        lsb_v: float,
        fs: float,
        layout: str = "triggered",
    ) -> None:
        from vallenae.io import TraDatabase

        self.path = Path(path)
        if self.path.suffix.lower() != ".tradb":
            raise ParameterError(f"{self.path}: a Vallen transient database must end in .tradb")
        if not lsb_v > 0:
            raise ParameterError(f"lsb_v: must be > 0 volts per count, got {lsb_v}")
        self.ticks = ticks_per_sample(fs)
        self.fs = TIMEBASE // self.ticks
        self.lsb_v = float(lsb_v)
        self.tmp = self.path.with_name(f".{self.path.stem}.{os.getpid()}.tmp.tradb")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with contextlib.suppress(FileNotFoundError):
                self.tmp.unlink()
            TraDatabase.create(str(self.tmp))
            self.con = sqlite3.connect(self.tmp)
        except (OSError, sqlite3.Error) as exc:
            raise OutputError(f"{self.path}: cannot create the database ({exc})") from exc
        mv, uv = self.lsb_v * 1e3, self.lsb_v * 1e6 / THR_SUBCOUNTS
        with self.con:
            self.con.executemany(
                'INSERT INTO tr_params (ID, SetupID, Chan, "ADC_µV", TR_mV) VALUES (?, 1, ?, ?, ?)',
                [(int(c), int(c), uv, mv) for c in channels],
            )
            self.con.execute(
                "INSERT INTO tr_globalinfo (Key, Value) VALUES ('aekit_layout', ?)", (layout,)
            )
        self.n_written = 0

    def write(
        self,
        start_sample: np.ndarray,
        trai: np.ndarray,
        channel: np.ndarray,
        pretrigger: np.ndarray,
        threshold_counts: int,
        counts: np.ndarray,
    ) -> None:
        """Insert records (rows of ``counts``, int16) in one transaction.

        ``start_sample`` is the int64 index of each record's first sample since the start of
        the acquisition. Time is the trigger instant, the time of sample ``pretrigger`` of the
        record (Vallen's convention, the one vallenae's time axis and aekit's reader use):
        Time = (start_sample + pretrigger) * ticks, exactly.
        """
        counts = np.ascontiguousarray(counts, dtype=np.int16)
        n, ns = counts.shape
        time = (np.asarray(start_sample, dtype=np.int64) + np.asarray(pretrigger)) * self.ticks
        rows = zip(
            time.tolist(),
            np.asarray(trai).tolist(),
            np.asarray(channel).tolist(),
            np.asarray(pretrigger).tolist(),
            (counts[i].tobytes() for i in range(n)),
            strict=True,
        )
        sql = (
            "INSERT INTO tr_data (Time, TRAI, Status, ParamID, Chan, Pretrigger, Thr, "
            "SampleRate, Samples, DataFormat, Data) VALUES (?, ?, 0, ?, ?, ?, ?, ?, ?, 0, ?)"
        )
        thr, fs = THR_SUBCOUNTS * int(threshold_counts) - 1, self.fs
        try:
            with self.con:
                self.con.executemany(
                    sql, ((t, r, c, c, p, thr, fs, ns, blob) for t, r, c, p, blob in rows)
                )
        except sqlite3.Error as exc:
            raise OutputError(f"{self.path}: writing records failed ({exc})") from exc
        self.n_written += n

    def close(self) -> Path:
        """Update the global info as vallenae does, close and rename into place."""
        try:
            with self.con:
                self.con.execute(
                    "UPDATE tr_globalinfo SET Value = (SELECT MAX(rowid) FROM tr_data) "
                    "WHERE Key == 'ValidSets'"
                )
                self.con.execute(
                    "UPDATE tr_globalinfo SET Value = (SELECT MAX(TRAI) FROM tr_data) "
                    "WHERE Key == 'TRAI'"
                )
            self.con.close()
            os.replace(self.tmp, self.path)
        except (OSError, sqlite3.Error) as exc:
            self.abort()
            raise OutputError(f"{self.path}: cannot finish the database ({exc})") from exc
        return self.path

    def abort(self) -> None:
        """Close and remove the temporary file (the target is left untouched)."""
        with contextlib.suppress(sqlite3.Error):
            self.con.close()
        with contextlib.suppress(OSError):
            self.tmp.unlink()

    def __enter__(self) -> TradbWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
