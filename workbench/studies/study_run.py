"""Running a study: batches in spawned worker processes (one Taichi runtime each) or on a
dask.distributed cluster; the parent alone writes files (part files per batch, then the study
file), each atomically. See workbench.studies.study for the file format and the resumability rule."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from ..engine.executor import Task, run_tasks
from ..schema.files import remove_stale_temps
from ..errors import DivergenceError, RailbenchInputError
from ..inputs.params import to_dict
from .study import REPO_ROOT, Batch, Study, batches, variant_columns


class StudyDivergedError(RuntimeError):
    """A batch diverged: the study file is not written; finished batches are kept."""


OUTPUT_KEYS = ("o_force", "o_veh", "o_wr", "o_obs", "o_pad", "diag")


# ------------------------------------------------------------------------------------------
# One batch (runs in a worker process or on a dask worker; returns picklable data)
# ------------------------------------------------------------------------------------------
def execute_batch(variants: list, arch: str = "cpu", allow_large: bool = False, queue=None, split: int = 1):
    """prepare + run one batch with one Taichi thread; the returned RunResult holds only the
    outputs (divergence is checked by the parent, which names the variant and step). ``split`` > 1
    spreads the batch's variants over that many further spawned processes (same results: the
    variants of a batch are independent in the kernel)."""
    from ..engine.runner import prepare, run_batch
    from ..engine.runtime import init_taichi
    if split <= 1:
        init_taichi(arch, threads=1)
    t0 = time.perf_counter()
    b = prepare(variants, allow_large=allow_large)
    t_setup = time.perf_counter() - t0
    if queue is not None:
        queue.put((0, b.n_steps))
    prog = (lambda c: queue.put((c, b.n_steps))) if queue is not None else None
    r = run_batch(b, arch, workers=max(1, split), progress=prog, raise_on_divergence=False)
    r.arrays = {k: r.arrays[k] for k in OUTPUT_KEYS}
    b.arrays = {}
    r.setup_s = t_setup
    return r


# ------------------------------------------------------------------------------------------
# Files
# ------------------------------------------------------------------------------------------
def parts_dir(study: Study, out_dir: Path) -> Path:
    return out_dir / f".{study.result_name()}.parts"


def part_path(study: Study, out_dir: Path, b: Batch) -> Path:
    return parts_dir(study, out_dir) / f"{b.key[:32]}.h5"


def study_hash(study: Study) -> str:
    """Hash of the variants' inputs and of the study file's text (compare, receptance and paper
    settings live there), and of the size."""
    text = hashlib.sha256(study.text.encode()).hexdigest()
    return hashlib.sha256((",".join(v.hash for v in study.variants) + text + study.size).encode()).hexdigest()


def inputs_hash(study: Study) -> str:
    """Hash of the variants' inputs only."""
    return hashlib.sha256(",".join(v.hash for v in study.variants).encode()).hexdigest()


def _write_part(study: Study, b: Batch, result, path: Path) -> None:
    from ..schema.store import write_result
    doc = {"study": study.name, "batch": b.name, "batch_key": b.key,
           "variant_hashes": [v.hash for v in b.variants]}
    path.parent.mkdir(parents=True, exist_ok=True)
    _discard_part(path)
    write_result(result, path, doc, study.text, overwrite=True)
    with h5py.File(path, "a") as h:          # the rename already happened: mark what it belongs to
        h.attrs["batch_key"] = b.key
        h.attrs["setup_time_s"] = float(getattr(result, "setup_s", 0.0))
    from ..schema.files import fsync_path
    fsync_path(path)                         # the attributes are durable before the seal exists
    _write_seal(path)                        # only now does the part count as finished


def _seal_path(path: Path) -> Path:
    return path.with_name(path.name + ".sha256")


def _file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _write_seal(path: Path) -> None:
    """A part counts as finished only with its seal: the file's size and sha256, written
    atomically after the part (a part without a matching seal is recomputed)."""
    from ..schema.files import atomic_write_bytes
    atomic_write_bytes(_seal_path(path), json.dumps({"size_bytes": path.stat().st_size,
                                                     "sha256": _file_sha256(path)}).encode())


def _sealed(path: Path) -> bool:
    try:
        seal = json.loads(_seal_path(path).read_text())
        return seal["size_bytes"] == path.stat().st_size and seal["sha256"] == _file_sha256(path)
    except (OSError, ValueError, KeyError, TypeError):
        return False


def _discard_part(path: Path) -> None:
    path.unlink(missing_ok=True)
    _seal_path(path).unlink(missing_ok=True)


def _scan_parts(study: Study, out_dir: Path) -> list[tuple[Path, str, list[str]]]:
    """Finished part files: (path, batch key, variant hash per row), each row's hash recomputed
    from the input stored in the part (so a changed data file or software version never matches)."""
    from .study import variant_hash
    found = []
    folder = parts_dir(study, out_dir)
    for path in sorted(folder.glob("*.h5")) if folder.is_dir() else []:
        if path.name.startswith("receptance-"):
            continue
        if not _sealed(path):            # truncated, changed or never finished: recompute it
            _discard_part(path)
            continue
        try:
            with h5py.File(path, "r") as h:
                key = h.attrs.get("batch_key")
                labels = [x.decode() if isinstance(x, bytes) else x for x in h["variant"][()]]
                cfgs = [json.loads(x) for x in h["variant_table/_config_json"][()]]
        except (OSError, KeyError, ValueError, TypeError, AttributeError):
            _discard_part(path)
            continue
        if not key:
            _discard_part(path)
            continue
        try:
            hashes = [variant_hash(_cfg_from_json(c, lb)) for c, lb in zip(cfgs, labels)]
        except RailbenchInputError:
            continue
        found.append((path, str(key), hashes))
    return found


def plan(study: Study, out_dir: Path) -> list[Batch]:
    """The study's batches: finished part files are reused row by row for every variant whose
    input hash they hold (whatever batch it was computed in: that batch's time step, rail length
    and mode count are recorded with it); the remaining variants form new batches per rail
    model (workbench.studies.study.batches). Ordered by the first study variant each batch holds."""
    if study.kind != "simulation":
        return []
    needed = {v.hash: v for v in study.variants}
    taken: set[str] = set()
    out: list[Batch] = []
    for path, key, hashes in _scan_parts(study, out_dir):
        rows = [i for i, h in enumerate(hashes) if h in needed and h not in taken]
        if not rows:
            continue
        taken.update(hashes[i] for i in rows)
        b = Batch(index=0, key=key, variants=[needed[hashes[i]] for i in rows], rows=rows)
        b.part = path
        out.append(b)
    missing = [v for v in study.variants if v.hash not in taken]
    if missing:
        import dataclasses
        for b in batches(dataclasses.replace(study, variants=missing)):
            b.part = part_path(study, out_dir, b)
            out.append(b)
    order = {v.hash: i for i, v in enumerate(study.variants)}
    out.sort(key=lambda b: min(order[v.hash] for v in b.variants))
    for i, b in enumerate(out):
        b.index = i
    return out


def _cfg_from_json(d: dict, label: str):
    from ..inputs.params import SECTION_TYPES, RunConfig, build
    return RunConfig(label=label, **{s: build(cls, d.get(s, {}), s) for s, cls in SECTION_TYPES.items()})


# ------------------------------------------------------------------------------------------
# Receptance of the study's rail levels
# ------------------------------------------------------------------------------------------
def receptance_jobs(study: Study) -> tuple[list[tuple[str, object, str]], dict[str, int]]:
    """(label, RunConfig, receptance model name) per distinct rail definition and track of the
    study, and variant label -> index of the job that is its own rail model (pinned-pinned band)."""
    extra = study.receptance.models if study.receptance is not None else ()
    jobs, index, seen = [], {}, {}
    ma = study.model_axis
    for v in study.variants:
        names = list(extra) or [v.config.rail.model]
        for m in names:
            key = (repr(v.config.rail), repr(v.config.track), m)
            if key not in seen:
                seen[key] = len(jobs)
                jobs.append([v, v.config, m])
            if m == v.config.rail.model:
                index[v.label] = seen[key]
    out = []
    for v, cfg, m in jobs:
        if study.kind == "receptance" and len(study.variants) == 1:
            label = m
        elif ma is not None and not extra:
            label = v.levels[ma]
        else:
            label = f"{v.label}: {m}"
        out.append((label, cfg, m))
    labels = [j[0] for j in out]
    if len(set(labels)) != len(labels):               # several tracks per level: name them fully
        out = [(f"{v.label}: {m}", cfg, m) for v, cfg, m in jobs]
    return out, index


def _receptance_settings(study: Study) -> tuple[np.ndarray, int]:
    from .study import receptance_frequencies, receptance_settings
    bays = receptance_settings(study)[3]
    for label, cfg, m in receptance_jobs(study)[0]:
        if m in ("modal-double-timoshenko", "fe-double-timoshenko") and cfg.rail.n_layers != 2:
            raise RailbenchInputError("receptance.models", m, f"needs a double rail definition ({label!r})")
    return receptance_frequencies(study), bays


def receptance_rail(cfg, model: str):
    """The rail whose receptance a study computes for rail model ``model``: the configuration's
    double rail for a double model, else its single-beam form (analysis.receptance.single_rail_of)."""
    from ..analysis.receptance import single_rail_of
    return cfg.rail if model in ("modal-double-timoshenko", "fe-double-timoshenko") else single_rail_of(cfg.rail)


def execute_receptance(cfg, model: str, freqs_Hz: np.ndarray, bays: int):
    """Receptance and resonances of one rail model on one track (worker side, no Taichi)."""
    from ..analysis.receptance import detect_resonances, track_receptance
    rail = receptance_rail(cfg, model)
    r = track_receptance(model, rail, cfg.track, cfg.vehicle, freqs_Hz, n_bays=bays,
                         residual=cfg.contact.residual_flexibility)
    return r, detect_resonances(r, rail.layers[0], cfg.track, euler=model == "fe-euler")


def write_receptance_part(study: Study, outputs: list, path: Path) -> Path:
    from ..analysis.receptance import decay_rate_dB_per_m, third_octave_bands
    from ..schema.store import write_receptance
    jobs = receptance_jobs(study)[0]
    results = [o[0] for o in outputs]
    freqs = results[0].freqs_Hz
    bands = third_octave_bands(float(freqs[0]), float(freqs[-1]))
    decay = np.array([decay_rate_dB_per_m(r.freqs_Hz, r.transfer_m_per_N, r.transfer_x_m, bands) for r in results])
    return write_receptance(results, [o[1] for o in outputs], bands, decay, path, {"study": study.name}, study.text,
                            overwrite=True, labels=[j[0] for j in jobs])


def _receptance_job_path(rec_path: Path, i: int) -> Path:
    return rec_path.with_name(rec_path.stem + f".job{i:03d}.npz")


def _save_receptance_job(path: Path, out: tuple) -> None:
    """One receptance job's result, saved as soon as it arrives (atomic, durable; plain arrays,
    no pickle), so that an interrupted study redoes only the jobs that were in flight."""
    import io
    r, res = out
    arrays = {f"r_{k}": np.asarray(getattr(r, k)) for k in ("freqs_Hz", "drive_x_m", "point_m_per_N",
                                                            "transfer_x_m", "transfer_m_per_N")}
    if r.foot_point_m_per_N is not None:
        arrays["r_foot_point_m_per_N"] = np.asarray(r.foot_point_m_per_N)
    arrays.update(model=np.array(r.model), drive_names=np.array(list(r.drive_names)), end_ratio=np.array(r.end_ratio),
                  solver=np.array(r.solver),
                  res_keys=np.array(list(res)), res_values=np.array([float(v) for v in res.values()]))
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    from ..schema.files import atomic_write_bytes
    atomic_write_bytes(path, buf.getvalue())


def _load_receptance_job(path: Path) -> tuple | None:
    from ..analysis.receptance import ReceptanceResult
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            r = ReceptanceResult(model=str(z["model"]), freqs_Hz=z["r_freqs_Hz"], drive_names=tuple(str(x) for x in z["drive_names"]),
                                 drive_x_m=z["r_drive_x_m"], point_m_per_N=z["r_point_m_per_N"],
                                 foot_point_m_per_N=z["r_foot_point_m_per_N"] if "r_foot_point_m_per_N" in z else None,
                                 transfer_x_m=z["r_transfer_x_m"], transfer_m_per_N=z["r_transfer_m_per_N"],
                                 end_ratio=float(z["end_ratio"]), solver=str(z["solver"]) if "solver" in z else "")
            res = {str(k): float(v) for k, v in zip(z["res_keys"], z["res_values"])}
        return r, res
    except (OSError, ValueError, KeyError, TypeError):
        path.unlink(missing_ok=True)          # unreadable: recompute
        return None


def receptance_part(study: Study, out_dir: Path) -> Path:
    freqs, bays = _receptance_settings(study)
    key = hashlib.sha256((inputs_hash(study) + json.dumps(
        [[j[0], repr(j[1].rail), repr(j[1].track), j[2]] for j in receptance_jobs(study)[0]])
        + f"{freqs[0]}-{freqs[-1]}-{len(freqs)}-{bays}").encode()).hexdigest()
    return parts_dir(study, out_dir) / f"receptance-{key[:32]}.h5"


# ------------------------------------------------------------------------------------------
# The run
# ------------------------------------------------------------------------------------------
@dataclass
class StudyRun:
    path: Path
    computed: list[str]
    reused: list[str]
    failed: dict[str, str]
    wall_s: float


class Reporter:
    """Progress callbacks (the CLI draws bars; tests pass nothing)."""

    def start(self, batches_: list[Batch], todo: list[Batch]) -> None: ...
    def batch_progress(self, b: Batch, done_steps: float, total_steps: int) -> None: ...
    def batch_done(self, b: Batch, ok: bool, note: str = "") -> None: ...
    def message(self, text: str) -> None: ...


def run_study(study: Study, out_dir: str | Path = "results", arch: str = "cpu", workers: int = 0,
              scheduler: str | None = None, overwrite: bool = False, reporter: Reporter | None = None,
              max_batches: int | None = None, allow_large: bool = False) -> StudyRun:
    """Run every missing batch of ``study`` and write ``<out_dir>/<name>.h5``.

    ``scheduler``: None (spawned worker processes), ``"local"`` (a dask LocalCluster on loopback)
    or a dask scheduler address. ``max_batches`` stops after that many computed batches
    (leaving the study incomplete; used to test the resumable restart). Receptance jobs run in
    the same workers as the batches."""
    rep = reporter or Reporter()
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise RailbenchInputError("--out", str(out_dir), "must be a folder (the study file is written into it)")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        raise RailbenchInputError("--workers", workers, "allowed: an integer >= 0 (0 = one per core)")
    out = out_dir / f"{study.result_name()}.h5"
    t0 = time.perf_counter()
    if out.is_dir():
        raise RailbenchInputError("--out", str(out), "must not be a folder")
    if out.exists() and not overwrite:
        if _up_to_date(out, study):
            rep.message(f"{out} is up to date (same inputs); nothing to run")
            return StudyRun(out, [], [b.name for b in plan(study, out_dir)], {}, 0.0)
        raise RailbenchInputError("--out", str(out), "a result of a different version of this study exists; "
                                  "pass --overwrite to replace it")
    check_study(study, allow_large)              # every batch's size and shared fields, before any work
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RailbenchInputError("--out", str(out_dir), "must be a folder that can be created", str(exc)) from None
    if not os.access(out_dir, os.W_OK | os.X_OK):
        raise RailbenchInputError("--out", str(out_dir), "must be a writable folder")
    with study_lock(study, out_dir):
        return _run_locked(study, out_dir, out, arch, workers, scheduler, rep, max_batches, allow_large, t0)


def check_study(study: Study, allow_large: bool = False) -> None:
    """The checks ``railbench simulate`` makes before its set-up (workbench.engine.runner.preflight), for
    every batch of the study: ``study show`` and ``study run`` refuse the same inputs."""
    from ..engine.runner import preflight
    if study.kind != "simulation":
        return
    for b in batches(study):
        try:
            preflight([v.config for v in b.variants], allow_large)
        except RailbenchInputError as exc:
            labels = ", ".join(repr(v.label) for v in b.variants[:3]) + (", ..." if len(b.variants) > 3 else "")
            raise RailbenchInputError(exc.field, exc.value, exc.allowed,
                                      "; ".join(x for x in (exc.detail, f"batch {b.name}: {labels}") if x)) from None


LOCK_NAME = ".{name}.lock"


@contextlib.contextmanager
def study_lock(study: Study, out_dir: Path):
    """``<out>/.<study>.lock`` holding the PID of the run: a second run of the same study in the
    same folder is refused while the holder lives; the lock of a dead process is taken over."""
    lock = out_dir / LOCK_NAME.format(name=study.result_name())
    for _attempt in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                pid = int(lock.read_text().strip() or "0")
            except (OSError, ValueError):
                pid = 0
            if pid > 0 and pid != os.getpid() and _alive(pid):
                raise RailbenchInputError("--out", str(out_dir), f"another railbench (PID {pid}) is running study "
                                          f"{study.result_name()!r} in this folder; wait for it to finish (lock "
                                          f"{lock})") from None
            lock.unlink(missing_ok=True)            # stale: its process is gone
            continue
        with os.fdopen(fd, "w") as fh:
            fh.write(str(os.getpid()))
        break
    else:
        raise RailbenchInputError("--out", str(out_dir), f"could not take the lock {lock}")
    try:
        yield lock
    finally:
        lock.unlink(missing_ok=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _run_locked(study, out_dir, out, arch, workers, scheduler, rep, max_batches, allow_large, t0) -> StudyRun:
    remove_stale_temps(out_dir)
    remove_stale_temps(parts_dir(study, out_dir))
    bl = plan(study, out_dir)
    todo = [b for b in bl if b.rows is None and not b.part.is_file()]
    reused = [b.name for b in bl if b not in todo]
    if max_batches is not None:
        todo = todo[:max_batches]
    rep.start(bl, todo)
    if reused:
        rep.message(f"reusing {len(reused)} finished batch(es) from {parts_dir(study, out_dir)}")
    computed, failed = [], {}

    def finish(b: Batch, result) -> None:
        from ..engine.runner import check_divergence
        try:
            check_divergence(result.batch, result.arrays)
        except DivergenceError as exc:
            failed[b.name] = str(exc)
            rep.batch_done(b, False, str(exc))
            return
        _write_part(study, b, result, b.part)
        computed.append(b.name)
        rep.batch_done(b, True)

    tasks = [Task(b.name, execute_batch, ([v.config for v in b.variants], arch, allow_large),
                  (lambda r, b=b: finish(b, r)), progress=(lambda d, tot, b=b: rep.batch_progress(b, d, tot)),
                  width=len(b.variants)) for b in todo]
    rec_path = receptance_part(study, out_dir) if study.receptance is not None else None
    rec_out: dict[int, tuple] = {}
    n_jobs = 0
    if rec_path is not None and not rec_path.is_file() and max_batches is None:
        freqs, bays = _receptance_settings(study)
        jobs = receptance_jobs(study)[0]
        n_jobs = len(jobs)
        for i, (label, cfg, m) in enumerate(jobs):
            job_file = _receptance_job_path(rec_path, i)
            done = _load_receptance_job(job_file)
            if done is not None:                  # saved by an earlier, interrupted run
                rec_out[i] = done
                continue
            tasks.append(Task(f"receptance {label}", execute_receptance, (cfg, m, freqs, bays),
                              (lambda r, i=i, f=job_file: (_save_receptance_job(f, r), rec_out.__setitem__(i, r)))))
    n_rec = len(tasks) - len(todo)
    if n_rec:
        rep.message(f"receptance of {n_rec} rail model(s) (in the same workers)")
    run_tasks(tasks, arch, workers, scheduler)
    if n_jobs and len(rec_out) == n_jobs:
        write_receptance_part(study, [rec_out[i] for i in sorted(rec_out)], rec_path)
        for i in range(n_jobs):
            _receptance_job_path(rec_path, i).unlink(missing_ok=True)
        computed.append("receptance")
    missing = [b.name for b in bl if not b.part.is_file()]
    if failed:
        raise StudyDivergedError("study incomplete, diverged: " + "; ".join(f"{k}: {v}" for k, v in failed.items())
                                 + f" (finished batches kept in {parts_dir(study, out_dir)})")
    if missing or (rec_path is not None and not rec_path.is_file()):
        rep.message(f"stopped with {len(missing)} batch(es) missing; run again to continue")
        return StudyRun(out, computed, reused, failed, time.perf_counter() - t0)
    _assemble(study, bl, out, rec_path, overwrite=True)
    return StudyRun(out, computed, reused, failed, time.perf_counter() - t0)


def _up_to_date(out: Path, study: Study) -> bool:
    try:
        with h5py.File(out, "r") as h:
            return h.attrs.get("study_hash") == study_hash(study) and h.attrs.get("kind") == "study"
    except OSError:
        return False


def _assemble(study: Study, bl: list[Batch], out: Path, rec_path: Path | None, overwrite: bool) -> None:
    """The study file (layout: workbench.schema.store.write_study): provenance, the study's
    attributes, the variant table, one group per batch, receptance."""
    from ..schema.store import StudyBatchPart, write_study
    seeds = {v.label: {"excitation.seed": v.config.excitation.seed} for v in study.variants}
    attrs = {
        "study_name": study.name, "study_title": study.title, "study_description": study.description,
        "study_kind": study.kind, "study_size": study.size, "study_hash": study_hash(study),
        "study_inputs_hash": inputs_hash(study),
        "study_file": (study.path.relative_to(REPO_ROOT).as_posix() if study.path.is_relative_to(REPO_ROOT)
                       else str(study.path)),
        "compare_json": json.dumps(to_dict(study.compare)), "paper_json": json.dumps(to_dict(study.paper)),
        "model_axis": study.model_axis or "",
        "axes_json": json.dumps([{"name": a.name, "named": a.named, "levels": [lv for lv, _ in a.levels]}
                                 for a in study.axes]),
    }
    where = {}
    for b in bl:
        for row, v in enumerate(b.variants):       # row in the (pruned) batch group
            where[v.label] = (b.name, row)
    cols = {
        "variant_hash": ([v.hash for v in study.variants], "-"),
        "batch": ([where.get(v.label, ("", -1))[0] for v in study.variants], "-"),
        "batch_row": ([where.get(v.label, ("", -1))[1] for v in study.variants], "1"),
        "rail.model": ([v.config.rail.model for v in study.variants], "-"),
    }
    cols.update(variant_columns(study))
    if study.receptance is not None:
        rix = receptance_jobs(study)[1]
        cols["receptance_index"] = ([rix.get(v.label, -1) for v in study.variants], "1")
    write_study(out, overwrite, input_doc={"study": study.name, "size": study.size,
                                           "variants": {v.label: v.doc for v in study.variants}},
                input_toml=study.text, seeds=seeds, attrs=attrs, labels=[v.label for v in study.variants],
                columns=cols, parts=[StudyBatchPart(b.name, b.part, b.key, b.rows) for b in bl],
                receptance_part=rec_path)
