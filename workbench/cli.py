"""``railbench`` command line: thin typed commands that call library code."""

from __future__ import annotations

import math
import os
from enum import Enum
from pathlib import Path
from typing import Annotated

import typer

from .errors import DivergenceError, RailbenchInputError

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="railbench: vertical vehicle-track coupled dynamics on single and double Timoshenko rails.")


class Arch(str, Enum):
    """Taichi backends (help lists the choices)."""
    cpu = "cpu"
    cuda = "cuda"


class ExportFormat(str, Enum):
    csv = "csv"
    npz = "npz"
    mat = "mat"
    netcdf = "netcdf"


def _version(value: bool) -> None:
    if value:
        from . import __version__
        typer.echo(f"railbench {__version__}")
        raise typer.Exit()


@app.callback()
def _main(version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                                help="print the version and exit")] = False) -> None:
    """railbench: vertical vehicle-track coupled dynamics on single and double Timoshenko rails."""


def _fail(msg: str, code: int = 2) -> None:
    typer.echo(f"error: {msg}", err=True)
    raise typer.Exit(code)


@app.command()
def simulate(
    config: Annotated[Path, typer.Argument(help="run configuration (TOML)")],
    out: Annotated[Path, typer.Option("--out", help="result file (HDF5) to write")],
    arch: Annotated[Arch, typer.Option(help="Taichi backend")] = Arch.cpu,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="replace an existing result file")] = False,
    workers: Annotated[int, typer.Option(help="worker processes (0 = one per core, at most one per variant; one "
                                         "when the run is too short to pay for starting workers)")] = 0,
    quiet: Annotated[bool, typer.Option("--quiet", help="no progress bar")] = False,
    allow_large: Annotated[bool, typer.Option("--allow-large", help="lift the step-count and output-memory limits "
                                              "(docs/reliability.md)")] = False,
) -> None:
    """Run every variant of CONFIG as one batch and write a self-describing HDF5 file."""
    arch = Arch(arch).value
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from .inputs.config import dumps_toml, load_config
    from .engine.runner import prepare, run_batch
    from .schema.files import check_target
    from .schema.store import write_result
    try:
        if arch not in ("cpu", "cuda"):
            raise RailbenchInputError("--arch", arch, "allowed: one of 'cpu', 'cuda'")
        if workers < 0:
            raise RailbenchInputError("--workers", workers, "allowed: an integer >= 0 (0 = one per core)")
        check_target(out, overwrite)
        variants, doc = load_config(config)
        batch = prepare(variants, allow_large=allow_large)
        if arch == "cuda":
            from .engine.runtime import init_taichi
            init_taichi("cuda")
    except RailbenchInputError as exc:
        _fail(str(exc))
    except (RuntimeError, ValueError, ArithmeticError) as exc:    # model set-up failed: say so, no traceback
        _fail(f"could not set up the model: {exc}", code=1)
    from .engine.runner import suggested_workers
    n_workers = min(workers, batch.V) if workers > 0 else suggested_workers(batch)   # what run_batch uses
    if arch != "cpu":
        n_workers = 1
    rail = batch.variants[0].rail
    from .engine.families import family_of
    disc = family_of(rail).describe(rail, batch.geom.n_modes)
    typer.echo(f"{batch.V} variant(s), {rail.model}, L = {batch.geom.length_m:.1f} m, "
               f"{disc}, dt = {batch.dt_s:.3g} s, {batch.n_steps} steps, "
               f"{n_workers} worker(s)", err=True)
    try:
        if quiet:
            result = run_batch(batch, arch=arch, workers=n_workers)
        else:
            from rich.console import Console
            with Progress(TextColumn("[bold]simulate"), BarColumn(), TextColumn("{task.percentage:>5.1f} %"),
                          TimeElapsedColumn(), TimeRemainingColumn(), transient=False,
                          console=Console(stderr=True)) as prog:
                task = prog.add_task("steps", total=batch.n_steps)
                result = run_batch(batch, arch=arch, workers=n_workers,
                                   progress=lambda c: prog.update(task, advance=c))
    except DivergenceError as exc:
        _fail(str(exc) + "; no file written", code=3)
    try:
        path = write_result(result, out, doc, dumps_toml(doc), overwrite=overwrite)
    except RailbenchInputError as exc:
        _fail(str(exc))
    typer.echo(f"wrote {path} ({result.wall_s:.1f} s)")


@app.command()
def inspect(
    file: Annotated[Path, typer.Argument(help="result file (HDF5)")],
) -> None:
    """Summarise a result file and check it against the schema (exit 1 if it does not conform:
    every problem is listed with the HDF5 object it concerns)."""
    from .schema.check import check_file
    from .schema.store import summary
    if not file.is_file():
        _fail(f"FILE = {str(file)!r}: must be an existing result file")
    problems = check_file(file)
    if not problems:
        try:
            text = summary(file)
        except RailbenchInputError as exc:
            _fail(str(exc))
        typer.echo(text)
        typer.echo("schema check    OK")
        return
    typer.echo("schema check    FAILED")
    for p in problems:
        typer.echo(f"  - {p}")
    raise typer.Exit(1)


@app.command()
def receptance(
    config: Annotated[Path, typer.Argument(help="run configuration (TOML); its first variant's rail and track")],
    out: Annotated[Path, typer.Option("--out", help="receptance file (HDF5) to write")],
    fmin: Annotated[float, typer.Option("--fmin", help="lowest frequency [Hz]")] = 10.0,
    fmax: Annotated[float, typer.Option("--fmax", help="highest frequency [Hz]")] = 2000.0,
    df: Annotated[float, typer.Option("--df", help="frequency step [Hz] of the linear grid")] = 5.0,
    per_decade: Annotated[int, typer.Option("--per-decade", help="log-spaced grid with this many points per "
                                            "decade (0: the linear grid of --df)")] = 0,
    models: Annotated[str, typer.Option(help="comma-separated rail models, or 'all'")] = "all",
    bays: Annotated[int, typer.Option(help="sleeper bays of the finite tracks (driven in the middle)")] = 120,
    plot: Annotated[Path | None, typer.Option("--plot", help="also draw magnitude and phase (PNG)")] = None,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="replace existing files")] = False,
) -> None:
    """Point and transfer receptance of the track (no vehicle) for every rail model, with the
    pinned-pinned, rail-on-pad and sleeper-on-ballast resonances and the EN 15461 decay rate."""
    from .inputs.config import dumps_toml, load_config
    from .analysis.receptance import models_for, receptance_study, select_models
    from .schema.files import check_target
    from .schema.store import write_receptance
    try:
        from .analysis.receptance import check_grid
        check_grid(fmin, fmax, df, bays, ("--fmin", "--fmax", "--df", "--bays", "--per-decade"), per_decade)
        check_target(out, overwrite)
        if plot is not None:
            check_target(plot, overwrite, "--plot")
        variants, doc = load_config(config)
        cfg = variants[0]
        names = select_models(models, models_for(cfg.rail), "--models")
    except RailbenchInputError as exc:
        _fail(str(exc))
    from .analysis.receptance import frequency_grid
    freqs = frequency_grid(fmin, fmax, df, per_decade)
    typer.echo(f"{len(names)} model(s), {len(freqs)} frequencies, {bays} bays", err=True)
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
    with Progress(TextColumn("[bold]receptance"), BarColumn(), TextColumn("{task.completed}/{task.total} models"),
                  TextColumn("{task.description}"), TimeElapsedColumn(), console=Console(stderr=True)) as prog:
        task = prog.add_task(names[0], total=len(names))

        def step(name):
            i = names.index(name)
            prog.update(task, advance=1, description=names[i + 1] if i + 1 < len(names) else "done")
        results, resonances, bands, decay = receptance_study(cfg.rail, cfg.track, cfg.vehicle, names, freqs, bays,
                                                             residual=cfg.contact.residual_flexibility,
                                                             progress=step)
    path = write_receptance(results, resonances, bands, decay, out, doc, dumps_toml(doc), overwrite=overwrite)
    for r, res in zip(results, resonances):
        typer.echo(f"{r.model:>24}: pinned-pinned {res['pinned_pinned_peak_Hz']:7.1f} Hz "
                   f"(estimate {res['pinned_pinned_estimate_Hz']:.1f}), anti-resonance "
                   f"{res['pinned_pinned_antiresonance_Hz']:7.1f} Hz, rail on pad {res['rail_on_pad_peak_Hz']:6.1f} Hz, "
                   f"sleeper on ballast {res['sleeper_on_ballast_peak_Hz']:5.1f} Hz")
    typer.echo(f"wrote {path}")
    if plot is not None:
        from .report.receptance_plot import plot_receptance
        typer.echo(f"wrote {plot_receptance(results, resonances, plot)}")


@app.command()
def compare(
    file: Annotated[Path, typer.Argument(help="result file (HDF5): a study file or a railbench simulate file")],
    baseline: Annotated[str | None, typer.Option(help="baseline MODEL (a level of the study's model axis or a "
                                                 "rail.model) or a variant label; default: the study's")] = None,
    output: Annotated[str, typer.Option(help="signal to analyse in bands (see workbench.analysis.compare.SIGNALS)")] = "wheel_rail_force",
    wheel: Annotated[int | None, typer.Option(help="wheel 1..4 (1 = leading); default: the study's, else 1")] = None,
    store: Annotated[bool, typer.Option("--store", help="add /comparison/<output> to FILE itself (atomically: "
                                        "a complete copy is renamed over it)")] = False,
    out: Annotated[Path | None, typer.Option("--out", help="write a copy of FILE with /comparison/<output> "
                                             "here instead (FILE is left unchanged)")] = None,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="replace an existing --out file, or with "
                                            "--store an existing /comparison/<output> in FILE")] = False,
) -> None:
    """Band levels (0-200 Hz, 200-1000 Hz, pinned-pinned, third octaves) and time-domain metrics per
    variant, differences to the baseline model in dB and %. Printed only; with --store also stored
    under /comparison in FILE, with --out in a copy of FILE (FILE is never changed unless --store)."""
    from rich.console import Console

    from .analysis.compare import SIGNALS, compare_file, rich_tables
    from .schema.results import load
    from .schema.files import check_target, check_writable_folder
    from .schema.store import check_no_comparison, store_comparison
    try:
        if store and out is not None:
            raise RailbenchInputError("--out", str(out), "allowed: either --store (add /comparison to FILE) or "
                                      "--out (write a copy with it), not both")
        if output not in SIGNALS:
            raise RailbenchInputError("--output", output, "allowed: one of " + ", ".join(SIGNALS))
        if wheel is not None and not 1 <= wheel <= 4:
            raise RailbenchInputError("--wheel", wheel, "allowed: 1 <= wheel <= 4")
        if not file.is_file():
            raise RailbenchInputError("FILE", str(file), "must be an existing railbench result file (HDF5)")
        if out is not None:
            check_target(out, overwrite)
            if out.resolve() == file.resolve():
                raise RailbenchInputError("--out", str(out), "allowed: a file other than FILE (use --store to add "
                                          "/comparison to FILE itself)")
        if store:
            check_writable_folder(file.parent, "--store", file)
            check_no_comparison(file, output, overwrite)
        ds = compare_file(load(file), output, baseline, None if wheel is None else wheel - 1)
    except RailbenchInputError as exc:
        _fail(str(exc))
    import shutil
    console = Console(width=shutil.get_terminal_size((160, 24)).columns)   # piped: wide, never cut
    for t in rich_tables(ds):
        console.print(t)
    if store or out is not None:
        try:
            path = store_comparison(file, ds, out=out, overwrite=overwrite)
        except RailbenchInputError as exc:
            _fail(str(exc))
        typer.echo(f"stored /comparison/{output} in {path}")


@app.command()
def report(
    file: Annotated[Path, typer.Argument(help="result file (HDF5)")],
    out: Annotated[Path, typer.Option("--out", help="folder for the HTML and PDF report")] = Path("results/report"),
    overwrite: Annotated[bool, typer.Option("--overwrite", help="replace an existing report")] = False,
) -> None:
    """Model-comparison report (self-contained HTML and PDF) from the HDF5 file alone."""
    from .report.report import write_report
    try:
        if not file.is_file():
            raise RailbenchInputError("FILE", str(file), "must be an existing railbench result file (HDF5)")
        paths = write_report(file, out, overwrite=overwrite)      # checks --out, then the file, then works
    except RailbenchInputError as exc:
        _fail(str(exc))
    typer.echo(f"report: {paths['html']}")
    typer.echo(f"        {paths['pdf']}")


@app.command()
def export(
    file: Annotated[Path, typer.Argument(help="result file (HDF5)")],
    format: Annotated[ExportFormat, typer.Option("--format", help="file format")] = ExportFormat.csv,
    out: Annotated[Path, typer.Option("--out", help="folder to write into")] = Path("results/export"),
    overwrite: Annotated[bool, typer.Option("--overwrite", help="replace existing exported files")] = False,
) -> None:
    """Time histories, the variant table and receptances as CSV (header with units), NPZ, MATLAB
    (.mat) or netCDF-4 (.nc, every group with named dimensions and units)."""
    format = ExportFormat(format).value
    from .schema.export import export as do_export
    try:
        if not file.is_file():
            raise RailbenchInputError("FILE", str(file), "must be an existing railbench result file (HDF5)")
        paths = do_export(file, format, out, overwrite=overwrite)  # checks --out, then the file, then works
    except RailbenchInputError as exc:
        _fail(str(exc))
    typer.echo(f"wrote {len(paths)} file(s) under {out}")


# ------------------------------------------------------------------------------------------
# Studies
# ------------------------------------------------------------------------------------------
study_app = typer.Typer(no_args_is_help=True, help="Studies: many variants from one TOML file in studies/.")
app.add_typer(study_app, name="study")


@study_app.command("list")
def study_list() -> None:
    """The studies shipped in studies/."""
    from .studies.study import list_studies, load_study
    for name in list_studies():
        try:
            s = load_study(name)
            typer.echo(f"{name:<22} {len(s.variants):>4} variant(s)  {s.kind:<10} {s.title}")
        except RailbenchInputError as exc:
            typer.echo(f"{name:<22}  INVALID: {exc}")


@study_app.command("show")
def study_show(
    name: Annotated[str, typer.Argument(help="study name (in studies/) or path to a study TOML")],
    quick: Annotated[bool, typer.Option("--quick", help="the reduced size (\\[size.quick])")] = False,
) -> None:
    """The expanded variant table (every swept value, with units), the batches and a cost estimate."""
    from .studies.study import batches, estimate, load_study, sleeper_passing_notes, variant_columns
    from .studies.study_run import check_study
    try:
        s = load_study(name, "quick" if quick else "full")
        check_study(s, allow_large=True)        # what study run refuses (sizes are shown, not limited, here)
    except RailbenchInputError as exc:
        _fail(str(exc))
    typer.echo(f"study {s.name} ({s.kind}, size {s.size}): {s.title}")
    if s.description:
        typer.echo(f"  {s.description}")
    import shutil

    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table
    cols = {k: v for k, v in variant_columns(s).items() if not k.startswith("levels/")}
    table = Table(header_style="bold", show_edge=False, pad_edge=False)
    table.add_column("#", justify="right")
    table.add_column("label", overflow="fold")
    for k, (_, u) in cols.items():          # one column per swept path, its unit in the header
        table.add_column(escape(f"{k} [{u}]"), justify="right", overflow="fold")
    for i, v in enumerate(s.variants):
        table.add_row(str(i), escape(v.label), *(escape(_short(c[0][i])) for c in cols.values()))
    Console(width=shutil.get_terminal_size((160, 24)).columns).print(table)
    if s.kind == "receptance":
        typer.echo(f"receptance study: {len(s.variants)} rail definition(s); cost: seconds")
        return
    typer.echo("batches:")
    total = 0.0
    bl = {b.name: b for b in batches(s)}
    for row in estimate(s):
        total += row["core_s"]
        typer.echo(f"  {row['batch']}: {row['variants']} x {row['rail_model']}, {row['dof']} DOFs, "
                   f"~{row['steps_guess']} steps, ~{row['core_s']:.0f} core-s  "
                   f"[{', '.join(v.label for v in bl[row['batch']].variants)}]")
    cores = max(1, os.cpu_count() or 1)
    loads = [0.0] * cores                       # batches run one per worker: longest first
    for c in sorted((r["core_s"] for r in estimate(s)), reverse=True):
        loads[loads.index(min(loads))] += c
    typer.echo(f"estimated cost: ~{total:.0f} core-seconds, ~{max(loads):.0f} s on {cores} worker(s) "
               "(rough: from rates measured on a 2-core machine)")
    for note in sleeper_passing_notes(s):
        typer.echo(note)


def _short(x) -> str:
    text = f"{x:g}" if isinstance(x, float) else str(x)
    return text if len(text) <= 38 else "..." + text[-35:]


@study_app.command("run")
def study_run(
    name: Annotated[str, typer.Argument(help="study name (in studies/) or path to a study TOML")],
    out: Annotated[Path, typer.Option("--out", help="folder for <study>.h5 (and its .parts cache)")] = Path("results"),
    arch: Annotated[Arch, typer.Option(help="Taichi backend")] = Arch.cpu,
    workers: Annotated[int, typer.Option(help="worker processes (0 = one per core)")] = 0,
    scheduler: Annotated[str | None, typer.Option(help="dask.distributed scheduler ADDRESS")] = None,
    dask: Annotated[str | None, typer.Option("--dask", help="'local': start a dask LocalCluster on loopback")] = None,
    quick: Annotated[bool, typer.Option("--quick", help="the reduced size (\\[size.quick])")] = False,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="replace a result of a changed study")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", help="no progress bars")] = False,
    allow_large: Annotated[bool, typer.Option("--allow-large", help="lift the step-count and output-memory limits "
                                              "(docs/reliability.md)")] = False,
) -> None:
    """Run the missing batches of a study and write <out>/<study>.h5 (resumable: finished batches
    are kept and recognised by the hash of their inputs)."""
    arch = Arch(arch).value
    path = _run_study_cli(name, out, arch, workers, scheduler, dask, quick, overwrite, quiet, allow_large)
    typer.echo(f"wrote {path}")


INTERRUPTED = "interrupted; finished batches are kept; run the same command again to continue"


def _run_study_cli(name, out, arch, workers, scheduler, dask, quick, overwrite, quiet, allow_large=False) -> Path:
    from .studies.study import load_study
    from .engine.executor import WorkerLostError
    from .studies.study_run import StudyDivergedError, run_study
    try:
        if arch not in ("cpu", "cuda"):
            raise RailbenchInputError("--arch", arch, "allowed: one of 'cpu', 'cuda'")
        if dask is not None and dask != "local":
            raise RailbenchInputError("--dask", dask, "allowed: 'local' (use --scheduler ADDRESS for a cluster)")
        if dask is not None and scheduler is not None:
            raise RailbenchInputError("--scheduler", scheduler, "give either --scheduler or --dask local, not both")
        if arch == "cuda":
            from .engine.runtime import cuda_available
            if not cuda_available():
                raise RailbenchInputError("--arch", arch, "allowed: 'cpu' here: no CUDA device is present")
        s = load_study(name, "quick" if quick else "full")
    except RailbenchInputError as exc:
        _fail(str(exc))
    sched = "local" if dask == "local" else scheduler
    rep = _BarReporter(quiet)
    try:
        with rep:
            res = run_study(s, out, arch=arch, workers=workers, scheduler=sched, overwrite=overwrite, reporter=rep,
                            allow_large=allow_large)
    except RailbenchInputError as exc:
        _fail(str(exc))
    except StudyDivergedError as exc:
        _fail(str(exc), code=3)
    except WorkerLostError as exc:
        _fail(f"{exc}; {INTERRUPTED}", code=130)
    except KeyboardInterrupt:
        _fail(INTERRUPTED, code=130)
    nb = len([c for c in res.computed if c != "receptance"])
    rec = " and the receptance" if "receptance" in res.computed else ""
    typer.echo(f"{s.name}: {nb} batch(es){rec} computed, {len(res.reused)} reused, {res.wall_s:.1f} s", err=True)
    return res.path


class _BarReporter:
    """rich progress: one bar per batch and an overall one."""

    def __init__(self, quiet: bool):
        self.quiet = quiet
        self.prog = None
        self.tasks: dict = {}

    def __enter__(self):
        if not self.quiet:
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
            from rich.console import Console
            self.prog = Progress(TextColumn("{task.description:<44}"), BarColumn(),
                                 TextColumn("{task.percentage:>5.1f} %"), TimeElapsedColumn(),
                                 console=Console(stderr=True))        # stdout stays for results
            self.prog.__enter__()
        return self

    def __exit__(self, *exc):
        if self.prog is not None:
            self.prog.__exit__(*exc)

    def start(self, batches_, todo) -> None:
        if self.prog is None or not todo:
            return
        self.overall = self.prog.add_task("[bold]all batches", total=len(todo))
        for b in todo:
            desc = f"{b.name} ({len(b.variants)} x {b.variants[0].config.rail.model})"
            self.tasks[b.index] = self.prog.add_task(desc, total=1.0)

    def batch_progress(self, b, done, total) -> None:
        if self.prog is not None and total:
            self.prog.update(self.tasks[b.index], completed=min(1.0, done / total))

    def batch_done(self, b, ok, note="") -> None:
        if self.prog is not None:
            self.prog.update(self.tasks[b.index], completed=1.0)
            self.prog.update(self.overall, advance=1)
        if not ok:
            typer.echo(f"batch {b.name} failed: {note}", err=True)

    def message(self, text: str) -> None:
        if self.prog is not None:
            self.prog.console.print(text)
        else:
            typer.echo(text, err=True)


PAPER_STUDIES = ("paper-harmonic", "paper-polygon", "paper-random", "receptance-models")


def _fit_tables(doc: dict) -> list:
    """The fit document (workbench.studies.fit_run) as rich Tables: sensitivity, web scans, best fit."""
    from rich.markup import escape
    from rich.table import Table

    from .studies.fit_run import goal_of
    out = []
    t = Table(title="Sensitivity: each claim's change per decade of each parameter (others at the range centre)",
              title_justify="left", header_style="bold")
    for c in ("parameter", "claim", "per decade", "span across range", "paper"):
        t.add_column(c, justify="left" if c in ("parameter", "claim") else "right")
    for r in doc["sensitivity"]:
        t.add_row(escape(f"{r['parameter']} [{r['unit']}]"), escape(r["target"]),
                  escape(f"{r['per_decade']:+.3g} {r['slope_unit']}"), f"{r['span']:.3g} {r['target_unit']}",
                  goal_of(r)[1])
    out.append(t)
    names = [x["name"] for x in doc["targets"]]
    for sc in doc["scans"]:
        t = Table(title=f"Web scan, {sc['web_kind']} web: the claims against the web stiffness", title_justify="left",
                  header_style="bold")
        t.add_column("k_web [N/m²]", justify="right")
        t.add_column("cut-on [Hz]", justify="right")
        for n in names:
            t.add_column(escape(n), justify="right")
        t.add_column("misfit", justify="right")
        for k, f, ours, m in zip(sc["stiffness_N_per_m2"], sc["web_cut_on_Hz"], sc["ours"], sc["misfit"]):
            t.add_row(f"{k:.3g}", f"{f:.0f}", *[f"{y:+.3g} {x['unit']}" if math.isfinite(y) else "–"
                                                for y, x in zip(ours, doc["targets"])], f"{m:.3g}")
        out.append(t)
    fit = doc.get("fit")
    if fit:
        t = Table(title=f"Best fit after {fit['generations']} generation(s) ({fit['n_evaluations']} members): "
                        f"misfit {fit['misfit']:.3g}", title_justify="left", header_style="bold")
        for c in ("claim", "paper", "ours", "residual [tolerances]"):
            t.add_column(c, justify="left" if c == "claim" else "right")
        for x in fit["targets"]:
            t.add_row(escape(x["claim"]), escape(goal_of(x)[1]), f"{x['ours']:+.3g} {x['unit']}",
                      f"{x['residual']:+.2f}")
        out.append(t)
        t = Table(title="Best-fit parameters against the cited ranges", title_justify="left", header_style="bold")
        for c in ("quantity", "model", "value", "range", "verdict"):
            t.add_column(c, justify="left" if c in ("quantity", "model", "verdict") else "right")
        for x in fit["plausibility"]:
            rng = f"{x['lower']:.3g} .. {x['upper']:.3g}" if x["lower"] is not None else "–"
            t.add_row(escape(x["quantity"]), escape(x["model"]), f"{x['value']:.3g} {x['unit']}", rng, x["verdict"])
        out.append(t)
    return out


@app.command()
def fit(
    study: Annotated[list[str], typer.Argument(help="study name (railbench study list) or file with a [fit] table; "
                                               "two or more: one joint fit of all their claims with one track")],
    out: Annotated[Path, typer.Option("--out", help="folder for the fit document (JSON)")] = Path("results"),
    quick: Annotated[bool, typer.Option("--quick", help="the reduced size (\\[size.quick])")] = False,
    sensitivity_only: Annotated[bool, typer.Option("--sensitivity-only", help="the sensitivity table and web "
                                                   "scans only, no optimiser")] = False,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="replace a fit document of other settings")] = False,
    plausible: Annotated[bool, typer.Option("--plausible", help="cut every parameter's bounds to its cited "
                                            "plausible range (data/fit/plausible_ranges.toml; the web's from the "
                                            "cross-section): does any plausible track meet the claims? Writes "
                                            "<name>.plausible.fit.json")] = False,
) -> None:
    """What the paper's numbers imply: the sensitivity of each claim to the parameters the paper
    does not print, misfit scans against the web stiffness for both web kinds, and a
    differential-evolution fit (one batch of variants per generation) with the best set, the
    residual of each claim, the implied physical quantities and a plausibility verdict per
    parameter (docs/fit.md). Several studies: one joint fit, each member one track for every
    study's claims (pad, ballast, web the same everywhere)."""
    from rich.console import Console

    from .studies.fit_run import run_fit_study, run_joint_fit
    from .studies.study import load_study
    try:
        loaded = [load_study(name, "quick" if quick else "full") for name in study]
        for name, s in zip(study, loaded):
            if s.fit is None:
                raise RailbenchInputError("STUDY", name, "has no [fit] table (docs/fit.md)")
        say = (lambda m: typer.echo(m, err=True))
        if len(loaded) == 1:
            path, doc = run_fit_study(loaded[0], out, overwrite=overwrite, sensitivity_only=sensitivity_only,
                                      progress=say, plausible=plausible)
        else:
            path, doc = run_joint_fit(loaded, out, overwrite=overwrite, sensitivity_only=sensitivity_only,
                                      progress=say, plausible=plausible)
    except RailbenchInputError as exc:
        _fail(str(exc))
    import shutil
    console = Console(width=shutil.get_terminal_size((160, 24)).columns)
    for t in _fit_tables(doc):
        console.print(t)
    for c in doc["conflicts"]:
        typer.echo(f"conflict: {c}")
    typer.echo(f"wrote {path}")


@app.command()
def paper(
    out: Annotated[Path, typer.Option("--out", help="folder for the study files and reports")] = Path("results"),
    full: Annotated[bool, typer.Option("--full", help="full size (default: the reduced \\[size.quick])")] = False,
    workers: Annotated[int, typer.Option(help="worker processes (0 = one per core)")] = 0,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="replace results of changed studies and reports")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", help="no progress bars")] = False,
    plausible: Annotated[bool, typer.Option("--plausible", help="also fit each study's claims, and the harmonic and "
                                            "random claims jointly, inside the cited plausible ranges (railbench "
                                            "fit --plausible; ~30 min more at the quick size)")] = False,
) -> None:
    """The main job: run the seed paper's studies (harmonic, polygon, random, receptance), compare
    the models and write one report per study plus an index page (at the full size also the joint
    fit of the harmonic and random claims with one track, docs/fit.md; with ``--plausible`` the
    fits inside the cited plausible ranges as well, at either size)."""
    from .report.report import write_report
    from .report.reportindex import write_index
    size = "full" if full else "quick"
    index = out / "report" / ("index.html" if full else "index-quick.html")
    typer.echo(f"report: {index}")
    if index.exists() and not overwrite:
        _fail(f"--out = {str(out)!r}: the report {index} exists; pass --overwrite to replace the reports "
              "(finished study results are reused either way)")
    from .engine.executor import Task, background_tasks
    from .studies.fit_run import JOINT_PAPER_STUDIES, current_joint_doc, run_fit_study, run_joint_fit
    from .studies.study import load_study
    try:
        joint = [load_study(n, size) for n in JOINT_PAPER_STUDIES]
    except RailbenchInputError as exc:
        _fail(str(exc))
    # A study's report needs its result file, its fit documents and the joint fits it is in. Only
    # the joint fits (at the full size, and with --plausible) run after the studies, so every other
    # report is drawn in the background (lowest CPU priority: on the cycles the next study's kernels
    # and set-up leave idle) as soon as its study's fits are written; the reports of the joint fits'
    # studies follow those fits. (Before: all four after the last study, ~28 s of the quick job.)
    joints: list = []
    plausible_joints: list = []
    if not full and (p := current_joint_doc(joint, out)) is not None:     # shown where one is current
        joints.append(p)
    joint_names = set(JOINT_PAPER_STUDIES) if (full or plausible) else set()
    written: dict = {}

    def report_task(name: str, path) -> Task:
        return Task(f"report of {name}", write_report, (path, out / "report", overwrite, joints),
                    lambda r, name=name: written.__setitem__(name, r))
    done = []
    import time
    t_start = time.perf_counter()
    spent = {"studies": 0.0, "fits": 0.0, "joint fits": 0.0, "reports after the last fit": 0.0}
    with background_tasks(workers) as submit:
        for name in PAPER_STUDIES:
            typer.echo(f"== {name} ({size})", err=True)
            t = time.perf_counter()
            path = _run_study_cli(name, out, "cpu", workers, None, None, not full, overwrite, quiet)
            spent["studies"] += time.perf_counter() - t
            t = time.perf_counter()
            try:
                st = load_study(name, size)
                if st.fit is not None:                # quick: sensitivity and web scans; full: the fit as well
                    run_fit_study(st, out, overwrite=overwrite, sensitivity_only=not full,
                                  progress=None if quiet else (lambda m: typer.echo(f"fit: {m}", err=True)))
                    if plausible:                     # the fit inside the cited ranges, at either size
                        run_fit_study(st, out, overwrite=overwrite, plausible=True,
                                      progress=None if quiet else (lambda m: typer.echo(f"plausible fit: {m}", err=True)))
            except RailbenchInputError as exc:
                _fail(str(exc))
            spent["fits"] += time.perf_counter() - t
            done.append((name, path))
            if name not in joint_names:
                submit(report_task(name, path))
        t = time.perf_counter()
        try:
            # one track for the harmonic and random claims (docs/fit.md): run at the full size (~25 min)
            if full:
                typer.echo(f"== joint fit: {' + '.join(JOINT_PAPER_STUDIES)} (full)", err=True)
                joints.append(run_joint_fit(joint, out, overwrite=overwrite, progress=None if quiet else (
                    lambda m: typer.echo(f"fit: {m}", err=True)))[0])
            if plausible:
                typer.echo(f"== joint fit inside the plausible ranges: {' + '.join(JOINT_PAPER_STUDIES)} ({size})",
                           err=True)
                plausible_joints.append(run_joint_fit(joint, out, overwrite=overwrite, plausible=True,
                                                      progress=None if quiet else (
                                                          lambda m: typer.echo(f"plausible fit: {m}", err=True)))[0])
        except RailbenchInputError as exc:
            _fail(str(exc))
        spent["joint fits"] = time.perf_counter() - t
        for name, path in done:
            if name in joint_names:
                submit(report_task(name, path))
        t = time.perf_counter()
        try:
            submit.wait()                             # every report written (or the first failure raised)
        except RailbenchInputError as exc:
            _fail(str(exc))
        spent["reports after the last fit"] = time.perf_counter() - t
    typer.echo(f"done in {time.perf_counter() - t_start:.0f} s: " + ", ".join(
        f"{k} {v:.0f} s" for k, v in spent.items() if k != "joint fits" or full or plausible), err=True)
    reports = [(name, path, written[name]) for name, path in done]
    write_index(index, reports, joints, plausible_joints)
    typer.echo(f"report: {index}")


cache_app = typer.Typer(no_args_is_help=True, help="The disk cache of stability analyses (RAILBENCH_CACHE_DIR).")
app.add_typer(cache_app, name="cache")


@cache_app.command("info")
def cache_info() -> None:
    """Where the cache is, how many entries it holds and their size (kind by kind)."""
    from . import cache
    d = cache.cache_dir()
    if d is None:
        typer.echo(f"cache off ({cache.CACHE_ENV}={os.environ.get(cache.CACHE_ENV, '')})")
        return
    found = cache.entries()
    typer.echo(f"cache folder    {d}")
    typer.echo(f"entries         {len(found)} ({sum(p.stat().st_size for p in found) / 1024:.1f} KiB)")
    for kind in sorted({p.parent.name for p in found}):
        typer.echo(f"  {kind:<14}{sum(p.parent.name == kind for p in found)}")


@cache_app.command("clear")
def cache_clear() -> None:
    """Delete every cache entry (always safe: an entry is only ever a saved answer)."""
    from . import cache
    if cache.cache_dir() is None:
        typer.echo("cache off: nothing to clear")
        return
    n = cache.clear()
    typer.echo(f"deleted {n} {'entry' if n == 1 else 'entries'} from {cache.cache_dir()}")


excitation_app = typer.Typer(no_args_is_help=True, help="Inspect excitations before running.")
app.add_typer(excitation_app, name="excitation")


@excitation_app.command("preview")
def excitation_preview(
    config: Annotated[Path, typer.Argument(help="run configuration (TOML)")],
    out: Annotated[Path, typer.Option("--out", help="figure to write (PNG)")],
    overwrite: Annotated[bool, typer.Option("--overwrite", help="replace an existing figure")] = False,
) -> None:
    """Plot the rail profile, its PSD against the target spectrum and the wheel profiles."""
    from .inputs.config import load_config
    from .report.preview import preview_figure
    try:
        from .schema.files import check_target
        check_target(out, overwrite, "--out")
        variants, _ = load_config(config)
        path = preview_figure(variants, out)
    except RailbenchInputError as exc:
        _fail(str(exc))
    typer.echo(f"wrote {path}")


if __name__ == "__main__":  # pragma: no cover
    app()
