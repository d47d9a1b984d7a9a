"""Simulation sweeps: many ``cdm.simulate`` runs as tasks, one catalog each plus a summary.

A sweep is a list of runs: every parameter set (the Cartesian product of a grid such as
``{"K": [10, 87], "beta": [0, 0.01]}``, or the rows of a table) times ``replicates``. Run ``i``
gets child seed ``i`` spawned from one :class:`numpy.random.SeedSequence`, so each catalog
depends only on the root seed and its run index — never on the number of workers or on the
order in which runs finish.

Output under ``out_dir``:

- ``runs/run_00000.parquet`` ...: the catalog of each run (table metadata: parameters, root
  entropy and spawn key, eps_max, method, and the run's summary statistics);
- ``summary.csv``: one row per run — run_id, replicate, the swept parameters, seed (root
  entropy), spawn_key, n_events, n_restructurings, mean_size, max_size, exponent,
  exponent_sigma, exponent_xmin, exponent_n_tail, fit_note (why a fit gave NaN), catalog, error;
- ``summary.json``: sweep settings, versions, counts, elapsed time.

Runs whose catalog is complete and was made for the same parameters and seed are reused, so an
interrupted sweep resumes (with an explicit ``seed``; without one the root entropy is fresh).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from aekit import __version__
from aekit.batch_cli import MAX_RUNS, wants_sweep
from aekit.batch_exec import Executor
from aekit.errors import InputError, NotAvailableError, ParameterError
from aekit.tables import read_metadata, read_table, versions, write_json, write_table

__all__ = [
    "MAX_RUNS",
    "SweepSummary",
    "parse_sweep",
    "read_sweep_table",
    "run_sweep",
    "sweep_runs",
    "wants_sweep",
]

_STATS = ("n_events", "n_restructurings", "mean_size", "max_size", "exponent",
          "exponent_sigma", "exponent_xmin", "exponent_n_tail")


@dataclass
class SweepSummary:
    """What :func:`run_sweep` did: the summary table, counts and timing."""

    table: pd.DataFrame
    n_runs: int
    n_failed: int
    n_resumed: int
    seed_entropy: int | str
    outputs: dict[str, str]
    elapsed_s: float
    backend: str = "local"

    @property
    def exit_code(self) -> int:
        """0 when every run succeeded, 3 when some failed."""
        return 3 if self.n_failed else 0

    def line(self) -> str:
        resumed = f", {self.n_resumed} resumed" if self.n_resumed else ""
        n_ev = int(self.table["n_events"].fillna(0).sum()) if len(self.table) else 0
        return (f"{self.n_runs} run(s) ({self.n_failed} failed{resumed}): {n_ev} events in "
                f"{self.elapsed_s:.1f} s [{self.backend}], root seed {self.seed_entropy}")


# --------------------------------------------------------------------------- run lists


def _value(text: str) -> Any:
    """CLI value: int, float, 'inf', or the string itself."""
    t = text.strip()
    if t.lower() in ("inf", "infinity"):
        return math.inf
    for conv in (int, float):
        try:
            return conv(t)
        except ValueError:
            continue
    return t


def parse_sweep(specs: Iterable[str]) -> dict[str, list[Any]]:
    """Parse ``["K=10,87,inf", "beta=0,0.01"]`` into ``{"K": [10, 87, inf], "beta": [0, 0.01]}``."""
    grid: dict[str, list[Any]] = {}
    for spec in specs:
        name, sep, values = str(spec).partition("=")
        name = name.strip()
        vals = [v for v in values.split(",") if v.strip()]
        if not sep or not name or not vals:
            raise ParameterError(f"--sweep: expected PARAM=v1,v2,..., got {spec!r}")
        if name in grid:
            raise ParameterError(f"--sweep: parameter {name} given twice")
        grid[name] = [_value(v) for v in vals]
    return grid


def read_sweep_table(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """Parameter sets from a CSV/Parquet table: one row per set, one column per parameter."""
    df = read_table(path)
    if len(df) == 0 or df.shape[1] == 0:
        raise InputError(f"{path}: sweep table has no parameter sets")
    rows = []
    for rec in df.to_dict(orient="records"):
        rows.append({str(k): _value(v) if isinstance(v, str) else _py(v) for k, v in rec.items()})
    return rows


def _py(v: Any) -> Any:
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and v.is_integer() and abs(v) < 2**53:
        return int(v)
    return v


def _apply(base: Any, changes: Mapping[str, Any]) -> Any:
    """``base.replace(**changes)``; ``m`` is a shortcut for a Weibull modulus."""
    ch = dict(changes)
    if "m" in ch:
        from cdm import Weibull

        ch["disorder"] = Weibull(float(ch.pop("m")))
    if not ch:
        return base
    return base.replace(**ch)


def sweep_runs(
    grid: Mapping[str, Sequence[Any]] | Sequence[Mapping[str, Any]] | pd.DataFrame | None,
    replicates: int = 1,
) -> list[dict[str, Any]]:
    """The runs of a sweep: parameter changes per run, replicates innermost.

    ``grid`` is a mapping (Cartesian product, first parameter varying slowest), a sequence of
    mappings or a DataFrame (one parameter set per row), or None (the base parameters only).
    """
    if int(replicates) < 1:
        raise ParameterError(f"replicates: must be >= 1, got {replicates}")
    if grid is None:
        sets: list[dict[str, Any]] = [{}]
    elif isinstance(grid, pd.DataFrame):
        sets = [{str(k): _py(v) for k, v in r.items()} for r in grid.to_dict(orient="records")]
    elif isinstance(grid, Mapping):
        names = list(grid)
        for n in names:
            if isinstance(grid[n], (str, bytes)) or len(grid[n]) == 0:
                raise ParameterError(f"sweep: parameter {n} needs a non-empty list of values")
        sets = [dict(zip(names, combo, strict=True))
                for combo in itertools.product(*(list(grid[n]) for n in names))]
    else:
        sets = [dict(s) for s in grid]
    if not sets:
        raise ParameterError("sweep: no parameter sets")
    return [
        {"params": s, "replicate": r} for s in sets for r in range(int(replicates))
    ]


# --------------------------------------------------------------------------- worker side


def _default_simulate():
    try:
        from cdm import simulate
    except ImportError as exc:
        raise NotAvailableError("sweep: cdm.simulate has not landed yet") from exc
    return simulate


def _fit_sizes(sizes: np.ndarray, K: float) -> dict[str, float]:
    """Discrete power-law exponent of event sizes via aekit.fit (NaN when unavailable)."""
    nan = {"exponent": math.nan, "exponent_sigma": math.nan, "exponent_xmin": math.nan,
           "exponent_n_tail": math.nan}
    try:
        from aekit.fit import fit_power_law
    except ImportError:
        return nan
    try:
        # sizes live on 1..K and follow 1/s over the whole loading: fit that whole range
        xmax = None if not math.isfinite(K) else float(K)
        res = fit_power_law(sizes, discrete=True, xmin=1, xmax=xmax)
    except Exception as exc:  # the fit is a summary statistic: never lose the run to it
        text = str(exc).strip().splitlines()
        return {**nan, "fit_note": f"{type(exc).__name__}: {text[0][:200] if text else ''}"}
    return {
        "exponent": float(getattr(res, "alpha", math.nan)),
        "exponent_sigma": float(getattr(res, "sigma", math.nan)),
        "exponent_xmin": float(getattr(res, "xmin", math.nan)),
        "exponent_n_tail": float(getattr(res, "n_tail", math.nan)),
    }


def _stats(catalog: pd.DataFrame, K: float, fit: bool) -> dict[str, Any]:
    s = catalog["s"].to_numpy() if "s" in catalog.columns else np.zeros(0)
    out: dict[str, Any] = {
        "n_events": len(catalog),
        "n_restructurings": int(s.sum()) if s.size else 0,
        "mean_size": float(s.mean()) if s.size else math.nan,
        "max_size": int(s.max()) if s.size else 0,
    }
    if fit and s.size:
        out.update(_fit_sizes(s, K))
    else:
        out.update({k: math.nan for k in _STATS[4:]})
    return out


def _valid_run(path: Path, key: str) -> dict[str, Any] | None:
    try:
        meta = read_metadata(path)
    except InputError:
        return None
    run = meta.get("run")
    if isinstance(run, dict) and run.get("key") == key and isinstance(run.get("stats"), dict):
        # the JSON metadata keeps NaN / inf as strings: restore the numbers
        return {k: float(v) if v in ("nan", "inf", "-inf") else v
                for k, v in run["stats"].items()}
    return None


def run_one(group: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Worker side: simulate each run of the group (or reuse its catalog), return its row."""
    out = []
    for spec in group:
        path = Path(spec["catalog"])
        stats = _valid_run(path, spec["key"])
        row = {"run_id": spec["run_id"], "computed": stats is None, "error": ""}
        if stats is None:
            try:
                simulate = spec["simulate"] or _default_simulate()
                params = _apply(spec["base"], spec["params"])
                seed = np.random.SeedSequence(spec["entropy"], spawn_key=tuple(spec["spawn_key"]))
                kw = dict(spec.get("simulate_kw") or {})
                if spec["method"] is not None:
                    kw["method"] = spec["method"]
                catalog = simulate(params, spec["eps_max"], seed=seed, **kw)
                stats = _stats(catalog, params.K, spec["fit"])
                meta = {
                    **dict(catalog.attrs.get("metadata") or {}),  # the engine's own record
                    "params": params.to_dict(),
                    "seed": {"entropy": str(spec["entropy"]),
                             "spawn_key": list(spec["spawn_key"])},
                    "eps_max": spec["eps_max"],
                    "method": spec["method"],
                    "run": {"key": spec["key"], "run_id": spec["run_id"], "stats": stats},
                }
                write_table(catalog, path, metadata=meta)
            except Exception as exc:  # a failing run is reported in its row, never fatal
                row["error"] = f"{type(exc).__name__}: {str(exc).strip().splitlines()[0][:300]}"
                stats = {k: math.nan for k in _STATS}
        row.update(stats)
        out.append(row)
    return out


def _lost(spec: dict[str, Any], exc: BaseException) -> dict[str, Any]:
    return {"run_id": spec["run_id"], "computed": True,
            "error": f"{type(exc).__name__}: worker lost", **{k: math.nan for k in _STATS}}


def _run_key(spec: dict[str, Any], params_dict: dict[str, Any], sim_name: str) -> str:
    ident = {"params": params_dict, "eps_max": spec["eps_max"], "method": spec["method"],
             "entropy": str(spec["entropy"]), "spawn_key": list(spec["spawn_key"]),
             "simulate": sim_name, "simulate_kw": spec["simulate_kw"], "fit": spec["fit"],
             "aekit": __version__}
    return hashlib.sha256(json.dumps(ident, sort_keys=True, default=str).encode()).hexdigest()


# --------------------------------------------------------------------------- driver


def run_sweep(
    base_params: Any,
    grid: Mapping[str, Sequence[Any]] | Sequence[Mapping[str, Any]] | pd.DataFrame | None,
    out_dir: str | os.PathLike[str],
    *,
    replicates: int = 1,
    eps_max: float = 0.1,
    seed: int | np.random.SeedSequence | None = None,
    method: str | None = None,
    workers: int = 1,
    scheduler: Any = None,
    scheduler_file: str | None = None,
    progress: bool | None = None,
    yes: bool = False,
    max_runs: int = MAX_RUNS,
    fit: bool = True,
    simulate: Callable[..., pd.DataFrame] | None = None,
    simulate_kw: Mapping[str, Any] | None = None,
) -> SweepSummary:
    """Run a sweep of ``cdm.simulate`` and write one catalog per run plus a summary table.

    Parameters
    ----------
    base_params : cdm.Params
        Parameters every run starts from; each run applies its changes with ``.replace``
        (``m`` sets ``disorder=Weibull(m)``).
    grid : mapping, sequence of mappings, DataFrame or None
        Parameter values: a mapping gives the Cartesian product, a table one set per row.
    out_dir : path
        Output directory (runs/, summary.csv, summary.json).
    replicates : int
        Runs per parameter set (different child seeds).
    eps_max : float
        Final strain of every run (dimensionless).
    seed : int or SeedSequence, optional
        Root seed; run i uses child i of ``SeedSequence(seed).spawn(n_runs)``. None draws
        fresh entropy (reported in the summary so that the sweep can be repeated).
    method : str, optional
        Monte Carlo engine of ``cdm.simulate`` (its default when None).
    workers, scheduler, scheduler_file, progress
        As in :func:`aekit.process`: in-process by default, dask when asked.
    yes : bool
        Allow more than ``max_runs`` runs.
    fit : bool
        Fit the discrete power-law exponent of the sizes with ``aekit.fit`` (xmin 1, xmax K).
    simulate : callable, optional
        Replaces ``cdm.simulate`` (same signature; a module-level function).
    simulate_kw : mapping, optional
        Further keyword arguments of ``cdm.simulate`` for every run (d_eps, births, ...).

    Returns
    -------
    SweepSummary
        The summary table, counts and ``exit_code`` (3 when some runs failed).
    """
    t_start = time.perf_counter()
    if not (isinstance(eps_max, (int, float)) and eps_max > 0 and math.isfinite(eps_max)):
        raise ParameterError(f"eps_max: must be a positive finite strain, got {eps_max!r}")
    if isinstance(grid, Mapping) and not yes and int(replicates) >= 1:
        # count before building: a 1e9-run grid must be refused at once, not after minutes
        n = int(replicates) * math.prod(
            len(v) for v in grid.values() if not isinstance(v, (str, bytes)))
        if n > max_runs:
            raise ParameterError(
                f"sweep: {n} runs exceed {max_runs}; pass --yes (yes=True) to run them all")
    runs = sweep_runs(grid, replicates)
    if len(runs) > max_runs and not yes:
        raise ParameterError(
            f"sweep: {len(runs)} runs exceed {max_runs}; pass --yes (yes=True) to run them all"
        )
    # validate every parameter set here, so a typo fails at once and names the set
    resolved = []
    for r in runs:
        try:
            resolved.append(_apply(base_params, r["params"]))
        except ParameterError as exc:
            raise ParameterError(f"sweep set {r['params']}: {exc}") from exc
    root = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    children = root.spawn(len(runs))
    out = Path(out_dir)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    sim_name = "cdm.simulate" if simulate is None else (
        f"{simulate.__module__}.{simulate.__qualname__}")
    specs = []
    for i, (r, p, child) in enumerate(zip(runs, resolved, children, strict=True)):
        spec = {
            "run_id": i, "base": base_params, "params": r["params"], "eps_max": float(eps_max),
            "method": method, "entropy": child.entropy, "spawn_key": list(child.spawn_key),
            "fit": bool(fit), "simulate": simulate, "simulate_kw": dict(simulate_kw or {}),
            "catalog": str(out / "runs" / f"run_{i:05d}.parquet"),
        }
        spec["key"] = _run_key(spec, p.to_dict(), sim_name)
        specs.append(spec)

    executor = Executor(workers, scheduler, scheduler_file, progress)
    if executor.backend == "dask":
        # a few tasks per worker, so that thousands of short runs do not pay per-task overhead
        size = max(1, math.ceil(len(specs) / (8 * max(executor.workers, 2))))
        groups = [specs[i : i + size] for i in range(0, len(specs), size)]
    else:
        groups = [[s] for s in specs]
    results = {r["run_id"]: r for r in executor.run(run_one, groups, _lost, unit="run",
                                                     desc="aekit sweep")}

    swept = list(dict.fromkeys(k for r in runs for k in r["params"]))
    rows = []
    for spec, r in zip(specs, runs, strict=True):
        res = results[spec["run_id"]]
        row = {"run_id": spec["run_id"], "replicate": r["replicate"]}
        row.update({k: r["params"].get(k, math.nan) for k in swept})
        row.update({"seed": str(spec["entropy"]),
                    "spawn_key": ".".join(map(str, spec["spawn_key"]))})
        row.update({k: res.get(k, math.nan) for k in _STATS})
        row["fit_note"] = res.get("fit_note", "")
        row["catalog"] = "" if res["error"] else os.path.relpath(spec["catalog"], out)
        row["error"] = res["error"]
        rows.append(row)
    table = pd.DataFrame(rows)
    for k in swept:  # e.g. K = [10, inf]: keep one column type
        if table[k].map(lambda v: isinstance(v, (int, float))).all():
            table[k] = table[k].astype(float) if table[k].map(
                lambda v: isinstance(v, float)).any() else table[k].astype("int64")
    n_failed = int((table["error"] != "").sum())
    n_resumed = sum(1 for r in results.values() if not r["computed"])
    outputs = {"summary": str(write_table(table, out / "summary.csv"))}
    elapsed = time.perf_counter() - t_start
    vers = versions()
    if executor.dask_version:
        vers["distributed"] = executor.dask_version
    outputs["summary_json"] = str(out / "summary.json")
    write_json(
        {
            "aekit": __version__,
            "base_params": base_params.to_dict() if hasattr(base_params, "to_dict")
            else str(base_params),
            "grid": grid if isinstance(grid, Mapping) else (
                None if grid is None else pd.DataFrame(grid).to_dict(orient="records")),
            "replicates": int(replicates),
            "eps_max": float(eps_max),
            "method": method,
            "seed": str(root.entropy),
            "backend": executor.backend,
            "workers": executor.cluster_workers or executor.workers,
            "versions": vers,
            "counts": {"runs": len(specs), "failed": n_failed, "resumed": n_resumed},
            "outputs": outputs,
            "elapsed_s": elapsed,
        },
        out / "summary.json",
    )
    return SweepSummary(table=table, n_runs=len(specs), n_failed=n_failed, n_resumed=n_resumed,
                        seed_entropy=root.entropy if isinstance(root.entropy, int)
                        else str(root.entropy), outputs=outputs, elapsed_s=elapsed,
                        backend=executor.backend)


# --------------------------------------------------------------------------- CLI adapter


def cli_run(args: Any) -> int:
    """``aekit simulate --sweep ...``: run the sweep, print one line, return the exit code."""
    from aekit.cli.simulate import _params

    if args.sweep and args.sweep_table:
        raise ParameterError("--sweep and --sweep-table: give one of them, not both")
    if args.scheduler and args.workers > 1:
        raise ParameterError("--workers and --scheduler: give one of them, not both")
    base = _params(args)  # the preset with --N0/--K/--beta applied, as for a single run
    grid = parse_sweep(args.sweep) if args.sweep else read_sweep_table(args.sweep_table)
    out = Path(args.output)
    if out.suffix.lower() in (".parquet", ".csv") and not out.is_dir():
        raise ParameterError(f"-o {out}: a sweep writes a directory, not one catalog file")
    simulate_kw = {k: v for k, v in (
        ("d_eps", getattr(args, "d_eps", None)), ("births", getattr(args, "births", None)),
        ("height_m", getattr(args, "height", None)), ("gamma", getattr(args, "gamma", None)),
    ) if v is not None}
    res = run_sweep(
        base, grid, out, replicates=args.replicates, eps_max=args.eps_max, seed=args.seed,
        method=args.method, workers=args.workers, scheduler=args.scheduler,
        scheduler_file=args.scheduler_file, yes=args.yes, simulate_kw=simulate_kw,
    )
    print(f"aekit simulate: {res.line()} -> {out}")
    return res.exit_code
