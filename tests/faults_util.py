"""Small valid recorder files of every format aekit reads, and ways to corrupt them.

Used by tests/test_faults_*.py (issue 10). Files are written in a tmp directory per test
session; each holds at least one clear burst so that ``aekit.process`` finds hits in it.
Sampling rate 1 MHz: every ObsPy format here round-trips it exactly (MiniSEED's 1 us start
times included, spec signals.md section 1).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
from obspy import Stream, Trace, UTCDateTime

DATA = Path(__file__).parent / "data" / "vallen"
FS = 1_000_000.0
NPTS = 6000
ONSET = 2500  # samples; the burst onset in every synthetic trace
# one time base with the .tradb example (no absolute start: ns since 1970), so a batch mixing
# formats spans seconds, not decades
START = UTCDateTime(ns=1_000_000_000)
#: format name -> extension of the valid file in the corpus
EXTENSIONS = {
    "MSEED": ".mseed",
    "SAC": ".sac",
    "WAV": ".wav",
    "TSPAIR": ".tspair",
    "SLIST": ".slist",
    "TRADB": ".tradb",
}


def burst_counts(n: int = NPTS, onset: int = ONSET, amp: float = 4000.0, noise: float = 20.0,
                 seed: int = 0, clip: float | None = None) -> np.ndarray:
    """int32 counts: white noise plus a 150 kHz decaying burst starting at ``onset``."""
    rng = np.random.default_rng(seed)
    t = (np.arange(n) - onset) / FS
    burst = np.where(t >= 0, np.exp(-np.maximum(t, 0) / 100e-6)
                     * np.sin(2 * np.pi * 150e3 * np.maximum(t, 0)), 0.0)
    x = amp * burst + noise * rng.standard_normal(n)
    if clip is not None:
        x = np.clip(x, -clip, clip)
    return np.round(x).astype(np.int32)


def trace(data: np.ndarray, channel: int, start: UTCDateTime = START, fs: float = FS) -> Trace:
    tr = Trace(np.asarray(data))
    tr.stats.sampling_rate = fs
    tr.stats.network = "AE"
    tr.stats.station = "T"
    tr.stats.channel = f"{channel:03d}"
    tr.stats.starttime = start
    return tr


def stream(n_channels: int = 8, seed: int = 0, **kw) -> Stream:
    """One continuous trace per channel, channel k's burst a little later (a moving source)."""
    return Stream([trace(burst_counts(onset=ONSET + 7 * k, seed=seed + k, **kw), k + 1)
                   for k in range(n_channels)])


def write_valid(fmt: str, path: Path, seed: int = 0) -> Path:
    """A small valid file of ``fmt`` (``EXTENSIONS`` keys) at ``path``."""
    path = Path(path)
    if fmt == "TRADB":
        shutil.copy(DATA / "sample.tradb", path)  # real recorder output (vallenae example)
    elif fmt == "MSEED":
        stream(8, seed).write(str(path), format="MSEED", reclen=512, encoding="STEIM2")
    elif fmt == "SAC":
        tr = stream(1, seed)[0]
        tr.data = tr.data.astype(np.float32)
        tr.write(str(path), format="SAC")
    elif fmt == "WAV":
        stream(1, seed).write(str(path), format="WAV", framerate=int(FS), width=4)
    elif fmt in ("TSPAIR", "SLIST"):
        stream(1, seed).write(str(path), format=fmt)
    else:  # pragma: no cover - a typo in a test
        raise KeyError(fmt)
    return path


def corpus(directory: Path, seed: int = 0) -> dict[str, Path]:
    """One valid file per format in ``directory``: format -> path."""
    directory.mkdir(parents=True, exist_ok=True)
    return {f: write_valid(f, directory / f"valid_{f.lower()}{ext}", seed)
            for f, ext in EXTENSIONS.items()}


# ----------------------------------------------------------------------------- mutations
MUTATIONS = ("truncate", "bitflip", "overwrite_random", "zero_block", "header_bytes",
             "duplicate_block", "insert_bytes")


def mutate(raw: bytes, kind: str, rng: np.random.Generator) -> bytes:
    """One corruption of ``raw``: what cut downloads, bad disks and wrong tools do to a file."""
    b = bytearray(raw)
    n = len(b)
    if kind == "truncate":
        return bytes(b[: int(rng.integers(1, n))])
    if kind == "bitflip":
        for _ in range(int(rng.integers(1, 16))):
            j = int(rng.integers(n))
            b[j] ^= 1 << int(rng.integers(8))
        return bytes(b)
    if kind == "overwrite_random":
        j = int(rng.integers(n))
        m = min(int(rng.integers(1, 1024)), n - j)
        b[j: j + m] = rng.integers(0, 256, m, dtype=np.uint8).tobytes()
        return bytes(b)
    if kind == "zero_block":
        j = int(rng.integers(n))
        m = min(int(rng.integers(1, 8192)), n - j)
        b[j: j + m] = bytes(m)
        return bytes(b)
    if kind == "header_bytes":  # the first 512 bytes hold every format's header
        for _ in range(int(rng.integers(1, 8))):
            b[int(rng.integers(min(n, 512)))] = int(rng.integers(256))
        return bytes(b)
    if kind == "duplicate_block":
        j = int(rng.integers(n))
        m = min(int(rng.integers(1, 4096)), n - j)
        return bytes(b[: j + m] + b[j:])
    if kind == "insert_bytes":
        j = int(rng.integers(n))
        return bytes(b[:j] + rng.integers(0, 256, int(rng.integers(1, 64)),
                                          dtype=np.uint8).tobytes() + b[j:])
    raise KeyError(kind)  # pragma: no cover
