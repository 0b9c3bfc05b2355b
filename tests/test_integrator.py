"""Zhai integrator: convergence order, stability limit, energy balance of the coupled kernel."""

import dataclasses
import math

import numpy as np
import pytest
import taichi as ti

from helpers import configs
from kernels import layout as LY
from kernels.contact import contact_force as kernel_contact_force
from kernels.integrator import zhai_predict
from workbench.model.contact import contact_force, contact_potential
from workbench.model.integrator import spectral_radius, stability_limit_wdt
from workbench.inputs.params import with_override
from workbench.engine.runner import prepare, run_batch
from workbench.model.system import assemble_linear, nice_step_below


@ti.kernel
def sdof(x: ti.types.ndarray(dtype=ti.f64, ndim=1), w: ti.f64, dt: ti.f64, n: ti.i32):
    """x'' = -w^2 x from (x, v) = (x[0], x[1]) with the kernel's zhai_predict, Zhai start step."""
    for _ in range(1):
        xx = x[0]
        vv = x[1]
        a = -w * w * xx
        ap = a
        for _k in range(n):
            xn, vn = zhai_predict(xx, vv, a, ap, dt, 0.5, 0.5)
            ap = a
            xx = xn
            vv = vn
            a = -w * w * xx
        x[0] = xx
        x[1] = vv


def test_second_order_convergence_on_sdof(taichi_cpu):
    """Oracle: exact x(t) = cos(w t). The global error of Zhai's method with psi = phi = 1/2 must
    fall at the fitted rate 2.0 (+-0.15) when dt halves (local truncation O(dt^3))."""
    w, T = 2 * math.pi, 3.1     # not a whole number of periods: there the phase error cancels to O(dt^4)
    errs, dts = [], []
    for n in (200, 400, 800, 1600):
        x = np.array([1.0, 0.0])
        sdof(x, w, T / n, n)
        errs.append(abs(x[0] - math.cos(w * T)))
        dts.append(T / n)
    rate = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert abs(rate - 2.0) < 0.15, rate


def test_stability_limit_is_two_for_half_half(taichi_cpu):
    """Oracle: amplification matrix of the scheme for x'' = -w^2 x (reference section 2.5 [C]):
    spectral radius 1 for w dt <= 2, > 1 beyond; and an SDOF run just below stays bounded while
    just above it grows. Damping lowers the limit (ratio 1.81 at zeta = 0.05)."""
    for h in (0.5, 1.0, 1.9, 1.999):
        assert spectral_radius(h, 0.0) <= 1 + 1e-9
    for h in (2.001, 2.05, 2.5):
        assert spectral_radius(h, 0.0) > 1 + 1e-6
    assert abs(float(stability_limit_wdt(0.0)) / 0.99 - 2.0) < 1e-3
    assert 1.79 < float(stability_limit_wdt(0.05)) / 0.99 < 1.83
    w = 1000.0
    for h, bounded in ((1.99, True), (2.02, False)):
        x = np.array([1.0, 0.0])
        sdof(x, w, h / w, 3000)
        assert (abs(x[0]) < 2.0) == bounded, (h, x)


def test_time_step_beyond_the_stability_limit_diverges_in_the_kernel(taichi_cpu):
    """The engine's per-mode stability estimate is meaningful: at 0.8x the computed limit the
    coupled run stays finite; at 1.6x it diverges and the divergence is caught (status set)."""
    base = configs(kind="smooth", duration=0.01, speed_kmh=100.0, cutoff=1500.0)
    lim = prepare(base).stab[0].dt_limit_s
    ok = prepare([with_override(base[0], "run.stability_safety", 1.0)])
    assert np.all(np.isfinite(run_batch(ok, workers=1).arrays["o_force"]))
    bad = prepare([with_override(with_override(base[0], "run.stability_safety", 1.0),
                                 "run.time_step_s", nice_step_below(0.5 * lim))])
    bad.dt_s = 1.6 * lim    # bypass the check on purpose
    bad.n_steps = 1500       # the leading wheel stays on the rail (the launch guard refuses more)
    bad.decim = 50
    from workbench.engine.modal_rails import kernel_arrays
    bad.arrays = kernel_arrays(bad)
    r = run_batch(bad, workers=1, raise_on_divergence=False)
    assert r.arrays["diag"][0, LY.DG_STATUS] > 0


@pytest.mark.parametrize("phi", [0.5, 1.0])
def test_run_at_the_computed_limit_stays_bounded(taichi_cpu, phi):
    """At 0.98x the verified time-step limit (per-mode criterion and the pure-damping bound
    2 / ((1 + 2 phi) lambda_max(M^-1 C)), checked against the exact spectral radius of the
    amplification matrix) a coupled run of 5000 steps stays bounded, for phi = beta = 1/2 and 1
    (the damping bound depends on beta)."""
    from workbench.model.system import stability
    base = configs(kind="smooth", duration=0.01, speed_kmh=100.0, cutoff=1500.0, rail="double")[0]
    base = with_override(with_override(base, "run.beta", phi), "run.stability_safety", 1.0)
    b = prepare([base])
    m = b.models[0]
    M, K, C = assemble_linear(m)
    lim = stability(m, b.statics[0], M, K, C, 0.5, phi, verify_dt=b.stab[0].dt_limit_s).dt_limit_s
    assert lim <= b.stab[0].dt_limit_s
    b.dt_s = 0.98 * lim
    b.n_steps = 5000
    b.decim = 50
    from workbench.engine.modal_rails import kernel_arrays
    b.arrays = kernel_arrays(b)
    r = run_batch(b, workers=1, raise_on_divergence=False)
    assert r.arrays["diag"][0, LY.DG_STATUS] < 0
    F = r.arrays["o_force"][0]
    assert np.all(np.isfinite(F)) and np.max(np.abs(F - F[0])) < 0.1 * F[0].max()


def undamped(cfgs):
    zero = ["vehicle.primary_damping_N_s_per_m", "vehicle.secondary_damping_N_s_per_m",
            "track.pad_damping_N_s_per_m", "track.ballast_damping_N_s_per_m",
            "track.ballast_shear_damping_N_s_per_m", "track.subgrade_damping_N_s_per_m"]
    out = []
    for c in cfgs:
        for pth in zero:
            c = with_override(c, pth, 0.0)
        if c.rail.n_layers == 2:
            c = with_override(c, "rail.web.damping_N_s_per_m2", 0.0)
        out.append(c)
    return out


def total_energy(model, M, K, arrays, v, G):
    """E = 1/2 v^T M v + 1/2 x^T K x + sum_j U(P_j) - F_g . x with the contact potential
    U = int P d delta = (2G/5) P^(5/3) + c_res P^2 / 2 (Hertz in series with the residual
    compliance); independent of the kernel: assembled matrices and the state it leaves behind."""
    n = model.n_dof
    x = np.zeros(n)
    xd = np.zeros(n)
    for key, vec in (("x", x), ("v", xd)):
        row = LY.STATE_X if key == "x" else LY.STATE_V
        vec[:10] = arrays["veh"][v, row]
        for layer in range(model.n_layers):
            vec[model.q_index(layer)] = arrays["rail"][v, row, 2 * layer]
            vec[model.r_index(layer)] = arrays["rail"][v, row, 2 * layer + 1]
        vec[model.sleeper_index] = arrays["supp"][v, row, 0]
        vec[model.ballast_index] = arrays["supp"][v, row, 1]
        for s in range(model.n_sets):
            vec[model.aug_index(s)] = arrays["aug"][v, row, s]
    B = model.contact_vectors()
    c_rem = model.contact_compliance_m_per_N()
    P = contact_force(B @ x, G, c_rem)
    Fg = np.zeros(n)
    Fg[:10] = model.veh.gravity
    return 0.5 * xd @ (M * xd) + 0.5 * x @ K @ x + np.sum(contact_potential(P, G, c_rem)) - Fg @ x


@pytest.mark.parametrize("rail", ["single", "double"])
def test_energy_balance_of_undamped_coupled_run(taichi_cpu, rail):
    """Oracle: conservation of mechanical energy. With every damper off and the vehicle at rest
    on a smooth track (no moving-load power input), the coupled nonlinear system started away
    from equilibrium (bogie and rail displaced) conserves E; the scheme is neutrally stable, so
    the largest energy error over the run must fall at order 2 (fitted 1.7..2.3) when dt halves
    and stay below 1 % of the oscillation energy at the automatic step (measured: 0.002 % single,
    0.19 % double beam, whose web and foot modes run closest to the stability limit)."""
    cfgs = undamped(configs(rail=rail, kind="smooth", speed_kmh=0.0, duration=0.02, cutoff=1000.0, margin=3.0))
    errs = []
    dts = []
    for factor in (1.0, 0.5):
        b = prepare(cfgs)
        if factor != 1.0:
            b.dt_s *= factor
            b.n_steps = int(round(b.n_steps / factor))
            from workbench.engine.modal_rails import kernel_arrays
            b.arrays = kernel_arrays(b)
        m = b.models[0]
        M, K, _ = assemble_linear(m)
        free = m.free_mask()
        K = K * np.outer(free, free)
        b.arrays["veh"][0, LY.STATE_X, 2] += 2e-3
        b.arrays["rail"][0, LY.STATE_X, 0, 5] += 2e-5
        G = m.G_m_per_N2_3
        e_static = total_energy(m, M, K, dict(veh=b.arrays["veh"][:, :, :] * 0 + _static(b, "veh"),
                                              rail=_static(b, "rail"), supp=_static(b, "supp"),
                                              aug=_static(b, "aug")), 0, G)
        e0 = total_energy(m, M, K, b.arrays, 0, G)
        series = []
        b.variants[0] = dataclasses.replace(b.variants[0], run=dataclasses.replace(b.variants[0].run, chunk_steps=20))
        run_batch(b, workers=1, on_chunk=lambda arr, n: series.append(total_energy(m, M, K, arr, 0, G)))
        err = np.max(np.abs(np.array(series) - e0)) / (e0 - e_static)
        errs.append(err)
        dts.append(b.dt_s)
    rate = math.log(errs[0] / errs[1]) / math.log(2)
    assert errs[0] < 1e-2, errs
    assert 1.7 < rate < 2.3, (rate, errs)


def _static(b, key):
    from workbench.engine.modal_rails import kernel_arrays
    return kernel_arrays(b)[key]


def test_surrogate_stability_limit_matches_the_full_model():
    """The time-step limit of long rails is computed on a 40-bay surrogate with the same highest
    modal wavenumber. Oracle: the full model's own limit (36 m, 60 bays, both rail models);
    they must agree within 5 % (the highest modes are local; the surrogate's wheel and
    end positions differ)."""
    from workbench.engine.modal_rails import surrogate_stability
    from workbench.model.system import stability, static_equilibrium
    for rail in ("single", "double"):
        cfg = with_override(configs(rail=rail, kind="smooth", duration=0.1, cutoff=3000.0)[0], "rail.length_m", 36.0)
        b = prepare([cfg])
        m = b.models[0]
        M, K, C = assemble_linear(m)
        full = stability(m, static_equilibrium(m, np.zeros(4), K), M, K, C, 0.5, 0.5)
        sur = surrogate_stability(cfg, b.geom, 0.5, 0.5)
        assert abs(sur.dt_limit_s / full.dt_limit_s - 1) < 0.05, (rail, sur, full)


@pytest.mark.parametrize("rail,web", [("single", None), ("double", 1.714e10)])
def test_surrogate_keeps_the_stiffest_static_correction_columns(rail, web):
    """With NM = 2 N_s q + r retained modes, the static-correction columns c' <= r have their first
    omitted wavenumber near 2 N_s (q + 1) pi / L, and the system's highest frequency sits there
    (the seed's rails have NM = 2 N_s + 1). Oracle: the full model's own estimate, 89 bays with
    NM = 2 N_s + 1 = 179 at a stiff pad (1.5e9 N/m) and, for the double rail, the stiffest web of
    the fits' box (1.714e10 N/m^2); the 40-bay surrogate must agree within 2 % (measured 1e-4).
    A surrogate rounded to 80 modes (r = 0) lost those columns: 5.82 against 4.39 us."""
    from workbench.engine.modal_rails import surrogate_stability
    from workbench.model.system import stability, static_equilibrium
    cfg = with_override(configs(rail=rail, kind="smooth", duration=0.1)[0], "rail.length_m", 89 * 0.6)
    cfg = with_override(with_override(cfg, "rail.n_modes", 179), "track.pad_stiffness_N_per_m", 1.5e9)
    if web is not None:
        cfg = with_override(cfg, "rail.web.stiffness_N_per_m2", web)
    b = prepare([cfg])
    m = b.models[0]
    assert (b.geom.n_sleepers, b.geom.n_modes) == (89, 179)
    M, K, C = assemble_linear(m)
    full = stability(m, static_equilibrium(m, np.zeros(4), K), M, K, C, 0.5, 0.5)
    sur = surrogate_stability(cfg, b.geom, 0.5, 0.5)
    assert abs(sur.dt_limit_s / full.dt_limit_s - 1) < 0.02, (rail, sur, full)
    assert abs(sur.max_frequency_Hz / full.max_frequency_Hz - 1) < 0.02, (rail, sur, full)


def test_a_system_too_large_for_the_exact_check_is_analysed_once(monkeypatch):
    """The automatic step asks for the controlling variant's limit verified by the exact spectral
    radius (3n x 3n amplification matrix), which is skipped above ``verify_max_dof`` free DOFs:
    an FE rail's 40-bay surrogate. Its verified limit is then the estimate itself, so the set-up
    must not build and eigen-analyse the surrogate a second time (it did: half of an FE batch's
    set-up). Checked by counting the surrogate's analyses, with the limit equal to a fresh
    unverified analysis, and a small modal system still verified (exact_check True, two
    analyses: the estimate, then the exact check)."""
    from workbench.engine import fe_rails, modal_rails, runner
    from workbench.model import system
    calls = []
    real = system.stability

    def counted(*a, **kw):
        calls.append(kw.get("verify_dt", a[7] if len(a) > 7 else None))
        return real(*a, **kw)
    monkeypatch.setattr(fe_rails, "stability", counted)
    monkeypatch.setattr(modal_rails, "stability", counted)
    monkeypatch.setattr(runner, "stability", counted)
    c = configs(rail="double", kind="smooth", duration=0.002)[0]
    fe = with_override(with_override(c, "rail.model", "fe-double-timoshenko"), "rail.elements_per_bay", 8)
    runner.clear_caches()
    b = runner.prepare([fe])
    assert len(calls) == 1 and not b.stab[0].exact_check
    runner.clear_caches()
    from threadpoolctl import threadpool_limits
    with threadpool_limits(limits=1, user_api="blas"):                 # as prepare: the same rounding
        fresh = fe_rails.surrogate_stability(fe, b.geom, fe.run.alpha, fe.run.beta)
    assert fresh.dt_limit_s == b.stab[0].dt_limit_s
    calls.clear()
    runner.clear_caches()
    small = runner.prepare([c])
    assert small.stab[0].exact_check and len(calls) == 2 and calls[1] is not None


@pytest.mark.parametrize("n", [150, 300])
def test_largest_damping_eigenvalue_equals_lapack_on_a_mirror_symmetric_chain(n):
    """The damping criterion's lambda_max(M^-1/2 C M^-1/2) comes from Lanczos above 200 rows
    (system._largest_eigenvalue). Oracle: LAPACK's full symmetric eigenvalues. The matrix is a
    mirror-symmetric weighted chain (J C J = C), as a track with the vehicle at its centre is,
    and at n = 300 its top eigenvector is antisymmetric: a symmetric start vector would be
    orthogonal to it in exact arithmetic."""
    import scipy.linalg as sla
    import scipy.sparse as sp
    from workbench.model.system import _largest_eigenvalue
    j = np.arange(n)
    w = 1.0 + np.cos(np.pi * (j - (n - 1) / 2) / (n - 1)) ** 2
    L = np.diag(np.full(n, 2.0)) - np.diag(np.ones(n - 1), 1) - np.diag(np.ones(n - 1), -1)
    C = np.diag(w) @ L @ np.diag(w) + np.diag(w)
    assert np.array_equal(C, C[::-1, ::-1])
    vals, vecs = sla.eigh(C)
    if n == 300:
        assert np.allclose(vecs[:, -1], -vecs[::-1, -1])
    got = _largest_eigenvalue(C, sp.csr_matrix(C))
    assert abs(got / vals[-1] - 1) < 1e-12


def test_stability_analysis_equals_the_dense_textbook_analysis_on_an_fe_surrogate(monkeypatch):
    """On the FE single rail's 40-bay surrogate (~730 free DOFs: divide-and-conquer eigenvectors,
    the damping ratios through the sparse damping matrix, lambda_max(C) by Lanczos). Oracle: the
    same criteria evaluated the plain dense way (LAPACK's default symmetric eigen-solver, dense
    phi^T C phi, LAPACK's largest eigenvalue of C); limit and frequencies within 1e-10."""
    import scipy.linalg as sla
    from workbench.engine import fe_rails
    from workbench.model import system
    from workbench.model.integrator import stability_limit_wdt
    monkeypatch.setenv("RAILBENCH_CACHE_DIR", "off")
    seen = {}
    real = system._analyse_stability

    def keep(m, K, C, *a):
        seen.update(m=m, K=K, C=C)
        return real(m, K, C, *a)
    monkeypatch.setattr(system, "_analyse_stability", keep)
    c = with_override(configs(rail="single", kind="smooth", duration=0.002)[0], "rail.model", "fe-timoshenko")
    b = prepare([c])
    info = fe_rails.surrogate_stability(c, b.geom, 0.5, 0.5)
    m, K, C = seen["m"], seen["K"], seen["C"]
    assert m.size > 500                  # above the Lanczos threshold, C sparse
    s = 1.0 / np.sqrt(m)
    Ks, Cs = K * np.outer(s, s), C * np.outer(s, s)
    lam, vec = sla.eigh(Ks)
    w = np.sqrt(np.maximum(lam, 0.0))
    pos = w > 1e-9
    zeta = np.sum(vec * (Cs @ vec), axis=0)[pos] / (2 * w[pos])
    dt_modes = stability_limit_wdt(zeta, 0.5, 0.5) / w[pos]
    dt_damp = 2.0 / ((1.0 + 2.0 * 0.5) * sla.eigvalsh(Cs)[-1])
    want = min(dt_modes.min(), dt_damp)
    assert abs(info.dt_limit_s / want - 1) < 1e-10
    assert abs(info.max_frequency_Hz / (w.max() / (2 * math.pi)) - 1) < 1e-10


@ti.kernel
def _contact_kernel(d: ti.types.ndarray(), G: ti.types.ndarray(), c: ti.types.ndarray(), out: ti.types.ndarray()):
    for i in range(d.shape[0]):
        out[i] = kernel_contact_force(d[i], G[i], c[i])


def test_contact_solve_is_exact_for_any_hertz_constant_and_compliance(taichi_cpu):
    """Oracle: the equation itself, G P^(2/3) + c P = delta (docs/model.md, contact), for Hertz
    constants from 1e-12 to 1e-6 m/N^(2/3) (the field's range; the default is ~4.4e-8), residual
    compliances 0 and 1e-12 to 1e-7 m/N and compressions 1 nm to 10 mm: the fixed six Newton steps
    must solve it to 1e-12 of delta, in the NumPy solve and in the kernel (equal to 1e-12). With
    the old start u0 = sqrt(delta/G) a stiff Hertz spring (G = 1e-11) in series with a compliance
    was several Newton steps short (P off by orders of magnitude)."""
    Gs, cs, ds = np.logspace(-12, -6.05, 9), np.r_[0.0, np.logspace(-12, -7, 6)], np.logspace(-9, -2, 8)
    G, c, d = (a.ravel().copy() for a in np.meshgrid(Gs, cs, ds, indexing="ij"))
    P = contact_force(d, G, c)
    np.testing.assert_allclose(G * P ** (2.0 / 3.0) + c * P, d, rtol=1e-12, atol=0.0)
    out = np.zeros_like(d)
    _contact_kernel(d, G, c, out)
    np.testing.assert_allclose(out, P, rtol=1e-12, atol=0.0)
    assert np.all(contact_force(-d, G, c) == 0.0)
