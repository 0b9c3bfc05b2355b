"""FE rails in the time-domain engine: kernel against an independent assembled-matrix
integration, FE against the modal rail on the seed harmonic, static start."""


import dataclasses

import numpy as np
import pytest

from helpers import configs
from numpy_twin import run_assembled
from workbench.model.fe_system import fe_assemble_linear
from workbench.inputs.params import with_override
from workbench.engine.runner import prepare, run_batch

DISCRETE = '\n[rail.web]\nkind = "discrete"\nstiffness_N_per_m2 = 4.2857e9\ndamping_N_s_per_m2 = 5456.0\n'



@pytest.mark.parametrize("model,rail,extra", [("fe-timoshenko", "single", ""), ("fe-euler", "single", ""),
                                              ("fe-double-timoshenko", "double", ""),
                                              ("fe-double-timoshenko", "double", DISCRETE),
                                              ("fe-timoshenko", "single", "spectral4"),
                                              ("fe-double-timoshenko", "double", "undamped")])
def test_fe_kernel_equals_assembled_integration(taichi_cpu, model, rail, extra):
    """Oracle: tests/numpy_twin.run_assembled, the plain NumPy Zhai integration of
    M x'' = F_g - K x - C x' - B(t)^T P with the same assembled matrices (dense, no CSR, no
    kernel packing) and the moving-load vectors rebuilt from workbench.model.fe_system. Contact forces
    agree within 1e-8 relative over 300 steps of the seed harmonic at 250 km/h. "undamped": every
    damper of vehicle and track zero, so the kernel's damping product has an empty pattern
    (workbench.engine.fe_rails.kernel_arrays)."""
    spectral = extra == "spectral4"
    c = with_override(configs(rail=rail, duration=0.003, speed_kmh=250.0, start=0.02,
                              extra="" if extra in ("spectral4", "undamped") else extra)[0], "rail.model", model)
    if extra == "undamped":
        for path in ("vehicle.primary_damping_N_s_per_m", "vehicle.secondary_damping_N_s_per_m",
                     "track.pad_damping_N_s_per_m", "track.ballast_damping_N_s_per_m",
                     "track.ballast_shear_damping_N_s_per_m", "track.subgrade_damping_N_s_per_m",
                     "rail.web.damping_N_s_per_m2"):
            c = with_override(c, path, 0.0)
    if spectral:              # order-4 spectral elements (5 GLL nodes, 2 per bay): Lagrange contact shapes
        c = with_override(c, "rail.fe_element", "spectral4")
    b = prepare([c])
    if extra == "undamped":
        assert b.arrays["c_indices"].shape == (0,) and b.arrays["cval"].shape == (1, 0)
    m = b.models[0]
    M, K, C = fe_assemble_linear(m)
    ref, _ = run_assembled(m, b.statics[0], M, K, C, b.tables, 0, b.n_steps, b.dt_s)
    r = run_batch(b, workers=1)
    F = r.arrays["o_force"][0]
    np.testing.assert_allclose(F, ref[::b.decim], rtol=0, atol=1e-8 * np.max(ref))
    assert F[:, 0].max() > 1.2 * F[0, 0]


@pytest.mark.parametrize("model,rail", [("fe-timoshenko", "single"), ("fe-double-timoshenko", "double")])
def test_fe_launch_boundaries_change_nothing(taichi_cpu, model, rail):
    """Oracle: the same steps in one launch. The assembled kernel's two acceleration rows take
    turns inside a launch and are put back at its end (kernels.assembled_vtcd.advance), so
    launches of 1 step and of an odd count that does not divide the run must give every output
    and the whole state bit for bit what one launch gives (a launch end that left the rows turned
    would hand A_{n-1} to the next step as A_n)."""
    from workbench.engine.fe_rails import run_arrays
    c = with_override(configs(rail=rail, duration=0.002, speed_kmh=250.0, start=0.02)[0], "rail.model", model)
    b = prepare([c])
    kw = dict(n_layers=b.models[0].n_layers, n_nodes=b.models[0].n_nodes, n_steps=b.n_steps, decim=b.decim,
              dt=b.dt_s, psi=c.run.alpha, phi=c.run.beta, dx=b.tables.dx_m)
    odd = next(k for k in range(7, 99, 2) if b.n_steps % k)
    runs = {k: run_arrays({n: np.array(v, copy=True) for n, v in b.arrays.items()}, chunk=k, **kw)
            for k in (b.n_steps, odd, 1)}
    assert b.n_steps > 50
    for k in (odd, 1):
        for key in ("o_force", "o_veh", "o_wr", "o_obs", "o_pad", "st", "diag"):
            np.testing.assert_array_equal(runs[k][key], runs[b.n_steps][key], err_msg=f"{key}, launches of {k}")


def test_fe_damping_pattern_is_the_union_of_the_variants(taichi_cpu):
    """Oracle: each variant run alone. The FE kernel's damping product walks C's own sparsity
    pattern (workbench.engine.fe_rails.kernel_arrays: the supports' dampers, ~10 % of K's entries),
    the union over the batch's variants; a variant without pad damping (first in the batch) has
    structural zeros where the other has dampers. Both in one batch must give what each gives alone (within
    round-off: the same sums, the pattern's extra zeros add exact zeros), and the pattern must be
    much sparser than K's."""
    c0 = with_override(configs(rail="double", duration=0.002, speed_kmh=250.0, start=0.02)[0], "rail.model",
                       "fe-double-timoshenko")
    c1 = with_override(c0, "track.pad_damping_N_s_per_m", 0.0)
    both = prepare([dataclasses.replace(c1, label="undamped pads"), c0])   # the undamped first: its pattern alone
    assert both.arrays["c_indices"].shape[0] < 0.2 * both.arrays["indices"].shape[0]   # would miss the pads
    r = run_batch(both, workers=1)
    for i, c in enumerate((c1, c0)):
        alone = run_batch(prepare([with_override(c, "run.time_step_s", both.dt_s)]), workers=1)   # the batch's step
        for key in ("o_force", "o_wr", "o_pad"):
            np.testing.assert_allclose(r.arrays[key][i], alone.arrays[key][0], rtol=0,
                                       atol=1e-12 * np.max(np.abs(alone.arrays[key][0])), err_msg=f"{key}, variant {i}")
    f0, f1 = r.arrays["o_pad"][0], r.arrays["o_pad"][1]
    assert np.max(np.abs(f0 - f1)) > 1e-3 * np.max(np.abs(f0))        # the pad damping is felt


def test_fe_and_modal_rails_agree_on_the_seed_harmonic(taichi_cpu):
    """Two discretisations of the same single Timoshenko track under the 0.1 m / 0.2 mm harmonic at
    300 km/h: the FE rail (l_s/16, lumped mass) and the modal rail (3 kHz cutoff with residual
    compliance) give the same peak wheel-rail force within 2 % (measured 1.0 %; the FE peak
    moves 169.8 -> 162.2 -> 164.5 kN for l_s/8, /16, /32, the modal converges to 163.3 kN)."""
    base = configs(rail="single", duration=0.02, start=0.5, periods=1, margin=3.0, rate=50000.0, cutoff=3000.0)[0]
    fe = with_override(with_override(base, "rail.model", "fe-timoshenko"), "rail.elements_per_bay", 16)
    p_fe = run_batch(prepare([fe]), workers=1).arrays["o_force"][0, :, 0].max()
    p_mo = run_batch(prepare([base]), workers=1).arrays["o_force"][0, :, 0].max()
    assert abs(p_fe / p_mo - 1) < 0.02, (p_fe, p_mo)


def test_fe_vehicle_at_rest_stays_in_equilibrium(taichi_cpu):
    """The static solve of the FE system makes every acceleration vanish: a standing vehicle on a
    smooth FE double rail keeps its 54.4 kN wheel loads within 1e-6 over 0.05 s."""
    c = with_override(configs(rail="double", kind="smooth", speed_kmh=0.0, duration=0.05, rate=1000.0)[0],
                      "rail.model", "fe-double-timoshenko")
    b = prepare([c])
    F = run_batch(b, workers=1).arrays["o_force"][0]
    np.testing.assert_allclose(F, np.broadcast_to(b.statics[0].wheel_load_N, F.shape), rtol=1e-6)


@pytest.fixture(scope="module")
def smooth_runs(taichi_cpu):
    """The leading wheel on a smooth track at 300 km/h (0.02 s, instantaneous samples at 50 kHz),
    modal rails (3 kHz cutoff, residual compliance) and FE rails (l_s/16), single and double."""
    from kernels import layout as LY
    out = {}
    for rail, fe_model in (("single", "fe-timoshenko"), ("double", "fe-double-timoshenko")):
        base = configs(rail=rail, kind="smooth", duration=0.02, rate=50000.0, cutoff=3000.0, margin=3.0)[0]
        fe = with_override(with_override(base, "rail.model", fe_model), "rail.elements_per_bay", 16)
        for name, c in (("modal", base), ("fe", fe)):
            b = prepare([c])
            a = run_batch(b, workers=1).arrays
            G = b.arrays["scal"][0, LY.SC_G] if name == "modal" else b.arrays["fsc"][0, LY.FS_G]
            out[rail, name] = dict(P=a["o_force"][0, :, 0], z_wheel=a["o_veh"][0, :, 0, 6],
                                   w_rail=a["o_wr"][0, :, LY.WR_DISP, 0], rel=a["o_wr"][0, :, LY.WR_REL, 0], G=G)
    return out


@pytest.mark.parametrize("rail", ["single", "double"])
@pytest.mark.parametrize("model", ["modal", "fe"])
def test_rail_displacement_under_the_wheel_is_the_whole_deflection(smooth_runs, rail, model):
    """Oracle: the contact condition. With no irregularity the wheel's displacement is the rail's
    plus the Hertz approach, z_w = w_r + G P^(2/3) (docs/model.md, contact), so the output rail
    displacement under the wheel must equal z_w - G P^(2/3) at every sample (1e-12 of it). It
    includes the local deflection c P that the rail's DOFs do not carry (the modal rail's residual
    compliance, the FE element's interior compliance): without it the output was 0.9 % (modal) and
    0.2 % (FE) short of the identity."""
    r = smooth_runs[rail, model]
    assert np.all(r["P"] > 0)
    np.testing.assert_allclose(r["w_rail"], r["z_wheel"] - r["G"] * r["P"] ** (2.0 / 3.0), rtol=1e-12,
                               atol=1e-12 * np.max(np.abs(r["w_rail"])))


@pytest.mark.parametrize("rail", ["single", "double"])
def test_modal_and_fe_rails_deflect_alike_under_the_moving_wheel(smooth_runs, rail):
    """Two discretisations of one track (modal rail with residual compliance at the 3 kHz cutoff,
    FE rail at l_s/16): the rail's displacement under the leading wheel on a smooth track at
    300 km/h, whose sleeper-passing modulation (~27 um on ~670 um) is the part a missing local
    term distorts, must agree at every sample within 2 % of that modulation (measured 2026-12-19:
    modulation 26.73 against 26.68 um single, 27.01 against 27.10 um double; before the outputs
    carried the local deflection the modal single rail's modulation read 31.3 um, 16 % off)."""
    mo, fe = smooth_runs[rail, "modal"]["w_rail"], smooth_runs[rail, "fe"]["w_rail"]
    mod = fe.max() - fe.min()
    assert 20e-6 < mod < 40e-6
    assert abs((mo.max() - mo.min()) / mod - 1) < 0.02
    assert np.max(np.abs(mo - fe)) < 0.02 * mod, (np.max(np.abs(mo - fe)), mod)


def test_modal_and_fe_double_rails_compress_the_web_alike_under_the_moving_wheel(smooth_runs):
    """Two discretisations of one double rail (continuous web): the head-minus-foot displacement
    under the leading wheel (smooth track, 300 km/h) from the modal rail (3 kHz cutoff; modes,
    shapes and the local share c_rel P) and from the FE rail (l_s/16; nodes plus the element's
    interior compliance, the head's alone) must agree in mean within 2 % and at every sample within
    2 % of the sleeper-passing modulation. Measured 2026-12-24: mean 12.33 (modal) against 12.22
    (FE l_s/16) and 12.19 um (l_s/32), modulation 42.7 / 42.6 um, largest difference 0.36 um; with
    the discrete web (not run here) 35.93 against 35.83 um. Before the modal output carried c_rel P
    it read 8.0 um, a third low (discrete web: 30.1 um, 16 % low)."""
    mo, fe = smooth_runs["double", "modal"]["rel"], smooth_runs["double", "fe"]["rel"]
    mod = fe.max() - fe.min()
    assert np.all(fe > 0) and 20e-6 < mod < 80e-6, (fe.min(), mod)
    assert abs(mo.mean() / fe.mean() - 1) < 0.02, (mo.mean(), fe.mean())
    assert np.max(np.abs(mo - fe)) < 0.02 * mod, (np.max(np.abs(mo - fe)), mod)
