"""Runs start from static equilibrium: no start-up transient on a smooth track."""

import numpy as np

from helpers import configs
from workbench.engine.runner import prepare, run_batch


def test_vehicle_at_rest_stays_in_static_equilibrium(taichi_cpu):
    """Oracle: the static solution makes every acceleration vanish, so a vehicle standing on a
    smooth track must not move: wheel loads stay at 54.4 kN within 1e-6 relative and the car body
    within 1e-12 m over 0.1 s (round-off only)."""
    for rail in ("single", "double"):
        b = prepare(configs(rail=rail, kind="smooth", speed_kmh=0.0, duration=0.1, cutoff=1000.0, rate=1000.0))
        r = run_batch(b, workers=1)
        F = r.arrays["o_force"][0]
        np.testing.assert_allclose(F, np.broadcast_to(b.statics[0].wheel_load_N, F.shape), rtol=1e-6)
        z = r.arrays["o_veh"][0, :, 0, 0]
        assert np.max(np.abs(z - z[0])) < 1e-12


def test_moving_vehicle_on_smooth_track_only_feels_sleeper_passing(taichi_cpu):
    """On a smooth track at speed the only excitation is the periodic support stiffness
    (sleeper passing at v / l_s). The force starts exactly at the static load (no jump), stays
    within 5 % of it, and its dominant fluctuation is at the sleeper-passing frequency (one
    FFT bin)."""
    v_kmh = 300.0
    b = prepare(configs(rail="single", kind="smooth", speed_kmh=v_kmh, duration=0.2, cutoff=1500.0, rate=5000.0))
    r = run_batch(b, workers=1)
    F = r.arrays["o_force"][0, :, 0]
    P0 = b.statics[0].wheel_load_N[0]
    assert abs(F[0] / P0 - 1) < 1e-9
    assert np.max(np.abs(F / P0 - 1)) < 0.05
    fs = 1.0 / (b.decim * b.dt_s)
    seg = F[len(F) // 4:] - F[len(F) // 4:].mean()
    spec = np.abs(np.fft.rfft(seg * np.hanning(len(seg))))
    freqs = np.fft.rfftfreq(len(seg), 1 / fs)
    f_sleeper = v_kmh / 3.6 / b.geom.sleeper_spacing_m
    assert abs(freqs[np.argmax(spec[1:]) + 1] - f_sleeper) <= freqs[1] + 1e-9


def test_cholesky_solver_matches_lapack_solve_and_refuses_indefinite():
    """Oracle: LAPACK's LU solve (np.linalg.solve), an independent factorisation. The static
    solve's NumPy-only Cholesky solver (workbench.model.system.CholeskySolver: blocked forward and
    back substitution) agrees with it to round-off, ~cond(A) eps, on badly scaled SPD matrices
    (diagonal over 8 decades, as the modal track's stiffness) at sizes around its block edges, for
    one and several right-hand sides; an indefinite matrix is refused (LinAlgError), as
    scipy.linalg.cho_factor refused it."""
    import pytest

    from workbench.model.system import CholeskySolver
    rng = np.random.default_rng(7)
    for n, block in ((1, 128), (7, 4), (128, 128), (129, 128), (300, 64), (513, 128)):
        Q = rng.standard_normal((n, n))
        scale = np.logspace(0, 4, n)
        A = (Q @ Q.T + n * np.eye(n)) * np.outer(scale, scale)
        R = rng.standard_normal((n, 3))
        ref = np.linalg.solve(A, R)
        solver = CholeskySolver(A, block=block)
        tol = 1e3 * np.finfo(float).eps * np.linalg.cond(A)
        for r, x_ref in ((R, ref), (R[:, 0], ref[:, 0])):
            x = solver.solve(r)
            assert x.shape == x_ref.shape
            assert np.max(np.abs(x - x_ref)) <= tol * np.max(np.abs(x_ref))
    A = np.diag([1.0, -1.0, 2.0])
    with pytest.raises(np.linalg.LinAlgError):
        CholeskySolver(A)
