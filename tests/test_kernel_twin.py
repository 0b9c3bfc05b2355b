"""The Taichi kernel equals its NumPy twin (same equations, unfolded sines, np.sin at the wheels)
over seeded random variant batches, and an independent assembled-matrix formulation."""

import dataclasses

import numpy as np
import pytest

from helpers import configs
from kernels.layout import LV_FFT
from numpy_twin import run_assembled, run_twin
from workbench.inputs.params import with_override
from workbench.engine.runner import prepare, run_batch
from workbench.model.system import assemble_linear

DISCRETE = '\n[rail.web]\nkind = "discrete"\nstiffness_N_per_m2 = 4.2857e9\ndamping_N_s_per_m2 = 5456.0\n'
KEYS = ("o_force", "o_veh", "o_wr", "o_obs", "o_pad", "veh", "rail", "supp", "aug", "diag")


def random_batch(rail: str, extra: str, seed: int, n: int = 3, layers: int = 3):
    """n variants with pad stiffness, ballast stiffness, speed, wheelset mass and harmonic depth
    drawn at random (seeded) around the defaults."""
    base = configs(rail=rail, duration=0.004, start=0.02, extra=extra)[0]
    base = with_override(base, "track.support_layers", layers)
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        c = base
        for path, nominal in (("track.pad_stiffness_N_per_m", 6e7), ("track.ballast_stiffness_N_per_m", 2.4e8),
                              ("vehicle.wheelset_mass_kg", 1550.0), ("excitation.depth_m", 0.3e-3)):
            c = with_override(c, path, nominal * rng.uniform(0.6, 1.4))
        c = with_override(c, "run.speed_m_per_s", rng.uniform(40.0, 90.0))
        out.append(dataclasses.replace(c, label=f"r{i}"))
    return out


def assert_kernel_equals_twin(b):
    """Run batch b through the kernel (one process) and tests/numpy_twin.run_twin; every array of
    KEYS must agree within 1e-9 of its largest magnitude. Returns the kernel's result."""
    start = {k: np.array(v, copy=True) for k, v in b.arrays.items()}
    run0 = b.variants[0].run
    tw = run_twin(start, b.models[0].n_layers, b.web, b.n_steps, b.decim, b.dt_s, run0.alpha, run0.beta,
                  b.geom.length_m, b.tables.dx_m, b.geom.sleeper_x_m)
    r = run_batch(b, workers=1)
    for key in KEYS:
        a, t = r.arrays[key], tw[key]
        assert np.max(np.abs(a - t)) <= 1e-9 * max(np.max(np.abs(t)), 1e-300), key
    return r


@pytest.mark.parametrize("rail,extra,layers", [("single", "", 3), ("single", "", 2), ("single", "", 1),
                                               ("double", "", 3), ("double", DISCRETE, 3)])
def test_kernel_equals_numpy_twin(taichi_cpu, rail, extra, layers):
    """Oracle: tests/numpy_twin.run_twin, element by element within 1e-9 relative to each array's
    largest magnitude (round-off over a few hundred steps is ~1e-13)."""
    b = prepare(random_batch(rail, extra, seed=layers + 10 * len(extra), layers=layers))
    r = assert_kernel_equals_twin(b)
    assert np.all(r.arrays["o_force"][:, :, 0].max(axis=1) > 1.2 * r.arrays["o_force"][:, 0, 0])  # harmonic felt


@pytest.mark.parametrize("rail,extra,length_m,levels", [("single", "", 27.0, 1), ("double", DISCRETE, 27.0, 1),
                                                         ("single", "", 38.4, 4), ("double", DISCRETE, 38.4, 4)])
def test_kernel_equals_numpy_twin_on_other_sleeper_counts(taichi_cpu, rail, extra, length_m, levels):
    """The kernel's sleeper products run by the recursive split of workbench.engine.sleeper_transform:
    45 bays (odd: no split, the mirror symmetry's middle row alone) and 64 bays (four levels down to
    an even base of 8, the two upper even blocks by the FFT); the default batches have 44 (three
    levels, odd base of 11, no FFT). Oracle:
    tests/numpy_twin.run_twin (full unfolded sines), within 1e-9 of each array's largest magnitude."""
    cfgs = [with_override(c, "rail.length_m", length_m) for c in random_batch(rail, extra, seed=7, n=2)]
    b = prepare(cfgs)
    assert len(b.arrays["st_lv"]) == levels
    # 64 bays: the blocks of 32 and 16 run by FFTs of 16 and 8 (the kernel's FFT path compiled in)
    assert (b.arrays["st_lv"][:, LV_FFT] >= 0).sum() == (2 if levels == 4 else 0)
    assert_kernel_equals_twin(b)


@pytest.mark.parametrize("rail,extra,layers", [("double", "", 3), ("double", DISCRETE, 3), ("single", "", 2),
                                               ("single", "", 1)])
def test_kernel_equals_assembled_matrix_formulation(taichi_cpu, rail, extra, layers):
    """Oracle: M x'' = F_g - K x - C x' - B(t)^T P(B(t) x - eta) with the dense matrices of
    workbench.model.system (a different formulation of the same equations: no kernel array packing,
    no per-element force code, no fold tables). Contact forces agree within 1e-8 relative."""
    cfg = random_batch(rail, extra, seed=3, n=1, layers=layers)
    b = prepare(cfg)
    b2 = prepare(cfg)
    r = run_batch(b, workers=1)
    m = b2.models[0]
    M, K, C = assemble_linear(m)
    forces, _ = run_assembled(m, b2.statics[0], M, K, C, b2.tables, 0, b2.n_steps, b2.dt_s)
    ref = forces[::b.decim]
    np.testing.assert_allclose(r.arrays["o_force"][0], ref, rtol=0, atol=1e-8 * np.max(ref))


@pytest.mark.parametrize("rail", ["single", "double"])
def test_workers_and_threads_give_the_same_results(taichi_cpu, rail):
    """Variants share nothing while they step. In this process (Taichi's default threads, the
    variants spread one task each: kernels.layout.CPU_TASK_ITERATIONS lanes) each variant run
    alone gives its row of the batch bit for bit, whichever thread ran it; two spawned worker
    processes (one thread each, the plain variant loop: a second compilation of the same sums,
    rounded differently under fast math) give the same results within 1e-12 of the largest force
    (measured ~1e-15), and bit for bit whenever this runtime has one thread too."""
    from workbench.engine.runtime import kernel_lanes
    cfg = random_batch(rail, "", seed=5, n=3)
    a = run_batch(prepare(cfg), workers=1).arrays
    bres = run_batch(prepare(cfg), workers=2).arrays
    for key in ("o_force", "o_veh", "veh", "rail"):
        if kernel_lanes() == 1:
            np.testing.assert_array_equal(a[key], bres[key])
        else:
            np.testing.assert_allclose(a[key], bres[key], rtol=0, atol=1e-12 * np.max(np.abs(a[key])))
    for v in range(len(cfg)):
        alone = run_batch(prepare([cfg[v]]), workers=1).arrays
        for key in ("o_force", "o_veh", "veh", "rail"):
            np.testing.assert_array_equal(alone[key][0], a[key][v])


def test_kernel_equals_twin_with_every_excitation_kind(taichi_cpu):
    """Oracle: the NumPy twin again, now reading random, measured and joint rail tables and
    periodic wheel tables (polygon by the radius method, a new flat, a measured wheel) in one batch."""
    import tempfile
    from pathlib import Path

    base = configs(rail="single", duration=0.01, speed_kmh=250.0, kind="smooth")[0]
    tmp = Path(tempfile.mkdtemp())
    wheel_csv = tmp / "wheel.csv"
    ang = np.arange(0, 360, 5.0)
    wheel_csv.write_text("angle [deg], radius_deviation [um]\n" + "\n".join(f"{a}, {30 * np.sin(np.radians(7 * a))}" for a in ang))
    variants = []
    specs = [
        dict(kind="random", spectrum="german-low", min_wavelength_m=1.0, max_wavelength_m=30.0, seed=5),
        dict(kind="measured", profile_file="data/irregularity/synthetic_china_tbt3352_seed7.csv"),
        dict(kind="joint", start_m=0.3, angle_mrad=8.0, half_length_m=0.4),
    ]
    wheels = [
        dict(kind="polygon", orders=(5, 19), amplitudes_m=(3e-5, 1e-5), method="radius", wheels=(1, 3)),
        dict(kind="flat", flat_length_m=0.04, flat_shape="new", wheels=(2,), wheel_phase_rad=(0.0, 0.3, 0.0, 0.0)),
        dict(kind="measured", profile_file=str(wheel_csv)),
    ]
    from workbench.inputs.config import REPO_ROOT
    from workbench.inputs.excitation import resolve_paths
    for i, (rs, ws) in enumerate(zip(specs, wheels)):
        doc = {"excitation": dict(rs, wheel=dict(ws))}
        resolve_paths(doc, Path.cwd(), REPO_ROOT)
        exc = dataclasses.replace(base.excitation, **{k: v for k, v in doc["excitation"].items() if k != "wheel"},
                                  wheel=dataclasses.replace(base.excitation.wheel, **doc["excitation"]["wheel"]))
        variants.append(dataclasses.replace(base, label=f"e{i}", excitation=exc))
    b = prepare(variants)
    r = assert_kernel_equals_twin(b)
    F = r.arrays["o_force"]
    assert np.all(F.max(axis=1)[:, 0] - F.min(axis=1)[:, 0] > 500.0)    # every variant is excited


def test_kernel_without_the_static_correction_compiles_it_out(taichi_cpu):
    """With contact.residual_flexibility = false in every variant the kernel is built without the
    static-correction pieces (KernelSettings.static_correction = False); it must give what the
    full kernel gives on the same (inert, all-zero) correction arrays: the correction terms add
    exact zeros, so only round-off may differ (the two builds are different machine code, and LLVM
    may contract or reorder the same sums differently in each: measured <= 6e-13 of each array's
    largest value after 240 steps). A correction term that leaked in would differ by ~1e-3."""
    from workbench.engine.modal_rails import run_arrays
    cfgs = [with_override(c, "contact.residual_flexibility", False) for c in random_batch("double", "", seed=5, n=2)]
    b = prepare(cfgs)
    run0 = b.variants[0].run
    kw = dict(n_layers=2, web=b.web, n_steps=b.n_steps, decim=b.decim, dt=b.dt_s, psi=run0.alpha, phi=run0.beta,
              L=b.geom.length_m, dx=b.tables.dx_m, chunk=b.n_steps)
    full = run_arrays({k: np.array(v, copy=True) for k, v in b.arrays.items()}, static_correction=True, **kw)
    lean = run_arrays({k: np.array(v, copy=True) for k, v in b.arrays.items()}, static_correction=False, **kw)
    for key in ("o_force", "o_wr", "o_obs", "o_pad", "rail"):
        np.testing.assert_allclose(full[key], lean[key], rtol=0, atol=1e-11 * np.max(np.abs(lean[key])))


@pytest.mark.parametrize("rail,extra", [("single", ""), ("double", ""), ("double", DISCRETE)])
def test_launch_boundaries_change_nothing(taichi_cpu, rail, extra):
    """Oracle: the same steps in one launch. The rail's, supports' and corrections' two
    acceleration rows take turns inside a launch (kernels.modal_vtcd.advance) and are put back at
    its end, so launches of 1 step and of an odd count that does not divide the run (a launch
    ends with the rows turned, and the last launch is shorter) must give every output and every
    state array bit for bit what one launch gives. A launch end that left the rows turned hands
    A_{n-1} to the next step as A_n: measured with the put-back removed, contact forces 11 % off
    with launches of 7 steps, and a diverging run with launches of 1."""
    from workbench.engine.modal_rails import run_arrays
    b = prepare(random_batch(rail, extra, seed=3, n=2))
    run0 = b.variants[0].run
    kw = dict(n_layers=b.models[0].n_layers, web=b.web, n_steps=b.n_steps, decim=b.decim, dt=b.dt_s,
              psi=run0.alpha, phi=run0.beta, L=b.geom.length_m, dx=b.tables.dx_m)
    odd = next(c for c in range(7, 99, 2) if b.n_steps % c)
    runs = {c: run_arrays({k: np.array(v, copy=True) for k, v in b.arrays.items()}, chunk=c, **kw)
            for c in (b.n_steps, odd, 1)}
    assert b.n_steps > 50
    for c in (odd, 1):
        for key in KEYS:
            np.testing.assert_array_equal(runs[c][key], runs[b.n_steps][key], err_msg=f"{key}, launches of {c}")
