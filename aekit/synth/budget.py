"""Output sizes stated before anything is written, and refusal of absurd requests.

A synthetic run can be asked for terabytes by accident (continuous mode at 10 MHz over a
600 s loading is 96 GB per channel-set). :func:`check` compares the estimate with
``max_bytes`` and with the free space of the output directory and raises
:class:`~aekit.errors.OutputError` before the first byte is written.
"""

from __future__ import annotations

import shutil
from dataclasses import asdict, dataclass, field
from pathlib import Path

from aekit.errors import OutputError

__all__ = ["DEFAULT_MAX_BYTES", "Plan", "check", "human_bytes"]

DEFAULT_MAX_BYTES = 2 * 1024**3  # 2 GiB: generous for tests and demos, far from filling a disk

# bytes per record besides the samples: SQLite row (Time, TRAI, ... ~60 B) and page slack;
# measured ~1.5 % over the raw blobs for 4096-sample records
TRADB_RECORD_OVERHEAD = 120
# MiniSEED: 64-byte header per 4096-byte record of float32 samples
MSEED_RECORD_OVERHEAD = 64


def human_bytes(n: float) -> str:
    """``1234567`` -> ``'1.2 MB'`` (decimal units)."""
    for unit in ("B", "kB", "MB", "GB", "TB"):
        if abs(n) < 1000 or unit == "TB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000.0
    return f"{n:.1f} TB"  # pragma: no cover


@dataclass
class Plan:
    """What a synthesis run will write."""

    mode: str
    format: str
    n_events: int
    n_channels: int
    n_records: int
    samples_per_record: int
    n_files: int
    bytes_estimate: int
    files: list[str] = field(default_factory=list)

    @property
    def total_samples(self) -> int:
        return self.n_records * self.samples_per_record

    def describe(self) -> str:
        """One line: counts and the size estimate."""
        return (
            f"{self.mode} {self.format}: {self.n_events} events x {self.n_channels} channels -> "
            f"{self.n_records} records of {self.samples_per_record} samples in {self.n_files} "
            f"file(s), about {human_bytes(self.bytes_estimate)}"
        )

    def to_dict(self) -> dict:
        d = asdict(self)
        d.pop("files")
        d["total_samples"] = self.total_samples
        return d


def estimate_bytes(fmt: str, n_records: int, samples_per_record: int, n_files: int) -> int:
    """Estimated size on disk in bytes of the recorder files (truth table not included)."""
    if fmt == "tradb":
        per = 2 * samples_per_record + TRADB_RECORD_OVERHEAD
        return n_records * per + n_files * 40_000  # empty database with schema ~ 40 kB
    per = 4 * samples_per_record
    per += MSEED_RECORD_OVERHEAD * (per // (4096 - MSEED_RECORD_OVERHEAD) + 1)
    return n_records * per


def check(plan: Plan, max_bytes: float, out_dir: str | Path) -> None:
    """Refuse a plan larger than ``max_bytes`` or than the free space in ``out_dir``.

    Raises
    ------
    OutputError
        With the estimate and the limit in the message.
    """
    if plan.bytes_estimate > max_bytes:
        raise OutputError(
            f"{out_dir}: this run would write about {human_bytes(plan.bytes_estimate)} "
            f"({plan.describe()}), over max_bytes = {human_bytes(max_bytes)}; "
            "raise max_bytes (--max-bytes) if you mean it, or use fewer events, shorter records "
            "or triggered mode"
        )
    probe = Path(out_dir)
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    try:
        free = shutil.disk_usage(probe).free
    except OSError:
        return
    if plan.bytes_estimate > 0.9 * free:
        raise OutputError(
            f"{out_dir}: this run needs about {human_bytes(plan.bytes_estimate)} but only "
            f"{human_bytes(free)} are free"
        )
