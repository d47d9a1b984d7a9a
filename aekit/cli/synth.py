"""``aekit synth``: a model catalog becomes synthetic recorder files with ground truth."""

from __future__ import annotations

import sys

from aekit.cli._common import FMT, positive_float, positive_int


def register(sub):
    p = sub.add_parser(
        "synth",
        help="turn a model catalog into synthetic 8-channel recorder files",
        description="Write recorder files (Vallen .tradb by default) and truth.parquet from a "
        "catalog written by 'aekit simulate'. The output size is stated before writing; "
        "runs over --max-bytes are refused.",
        formatter_class=FMT,
    )
    p.add_argument("catalog", help="catalog table written by 'aekit simulate'")
    p.add_argument("-o", "--output", required=True, help="output directory")
    p.add_argument("--snr-db", type=float, default=20.0,
                   help="SNR of a unit source at the reference distance (70 mm), dB "
                   "(peak / noise rms); sets the noise level")
    p.add_argument("--fs", type=positive_float, default=10e6,
                   help="sampling rate, Hz (must divide 1e7 for tradb, 1e6 for mseed)")
    p.add_argument("--format", choices=("tradb", "mseed"), default="tradb",
                   help="recorder file format")
    p.add_argument("--mode", choices=("triggered", "continuous"), default="triggered",
                   help="transient records with pretrigger, or continuous streams")
    p.add_argument("--seed", type=int, default=None, help="random seed (default: fresh entropy)")
    p.add_argument("--sensors", default=None,
                   help="sensor CSV (channel,x_m,y_m,z_m); default 8 sensors on the 70 mm wall")
    p.add_argument("--threshold-db", type=float, default=None,
                   help="recorder threshold, dB_AE (default: 5 noise rms)")
    p.add_argument("--record-samples", type=positive_int, default=4096,
                   help="samples per record")
    p.add_argument("--pretrigger-samples", type=int, default=1024,
                   help="pretrigger samples per record")
    p.add_argument("--events-per-file", type=positive_int, default=None,
                   help="split the run into files of this many events (default: one file)")
    p.add_argument("--wave-speed", type=positive_float, default=1600.0, help="wave speed, m/s")
    p.add_argument("--kappa", type=float, default=5.0,
                   help="amplitude attenuation, nepers per metre")
    p.add_argument("--max-bytes", type=positive_float, default=2 * 1024**3,
                   help="refuse runs whose recorder files would exceed this size, bytes")
    p.add_argument("--overwrite", action="store_true",
                   help="replace recorder files already in the output directory")
    p.add_argument("--dry-run", action="store_true",
                   help="state the output size and exit without writing")
    return p


def run(args) -> int:
    from aekit.synth import synthesize

    def say(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    truth = synthesize(
        args.catalog,
        args.output,
        sensors=args.sensors,
        snr_db=args.snr_db,
        fs=args.fs,
        format=args.format,
        mode=args.mode,
        seed=args.seed,
        wave_speed_m_s=args.wave_speed,
        kappa_per_m=args.kappa,
        record_samples=args.record_samples,
        pretrigger_samples=args.pretrigger_samples,
        threshold_db=args.threshold_db,
        events_per_file=args.events_per_file,
        max_bytes=args.max_bytes,
        overwrite=args.overwrite,
        dry_run=args.dry_run,
        log_fn=say,
    )
    meta = truth.attrs["metadata"]
    if args.dry_run:
        print(f"dry run: nothing written ({meta['plan']['n_records']} records planned)")
        return 0
    d = meta["derived"]
    print(
        f"wrote {meta['plan']['n_records']} records in {len(meta['files'])} file(s), "
        f"truth.parquet ({len(truth)} rows, {int(truth['recorded'].sum())} recorded) and "
        f"sensors.csv to {args.output}; noise rms {d['noise_rms_v'] * 1e6:.3g} uV, "
        f"threshold {d['threshold_v'] * 1e6:.3g} uV"
    )
    return 0
