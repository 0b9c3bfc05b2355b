"""Loss of contact (docs/model.md, contact: P = 0 while the wheel is above the rail, the steps and
separate losses counted per wheel), checked against the time histories themselves rather than
against a second implementation of the counting."""

import numpy as np
import pytest

from helpers import configs
from kernels import layout as LY
from workbench.engine.runner import prepare, run_batch
from workbench.inputs.params import with_override


@pytest.mark.parametrize("model", ["modal-timoshenko", "fe-timoshenko"])
def test_contact_is_lost_exactly_where_the_wheel_leaves_the_rail_and_counted_as_it_happens(taichi_cpu, model):
    """Oracles: (1) the contact law: the gap delta = z_w - eta(x_w) - w_r (wheel displacement,
    the rail irregularity under it from the engine's own table, the rail's whole deflection under
    the wheel) is <= 0 at every sample where the force is zero and equals G P^(2/3) > 0 where it
    is not; (2) counting: with every step recorded, the run's contact_loss_steps of each wheel is
    the number of zero-force samples and contact_loss_events the number of separate runs of them.
    A 1 mm deep, 0.1 m harmonic at 300 km/h (five times the seed's depth) makes the leading
    wheel jump: measured 2 595 steps in 3 losses on the modal rail."""
    c = configs(rail="single", duration=0.012, rate=1e6, cutoff=1500.0, margin=3.0, start=0.3, periods=3)[0]
    c = with_override(with_override(c, "excitation.depth_m", 1.0e-3), "rail.model", model)
    b = prepare([c])
    assert b.decim == 1
    a = run_batch(b, workers=1).arrays
    P = a["o_force"][0]                                    # [n_steps + 1, 4]
    z_w = a["o_veh"][0, :, 0, 6:10]
    w_r = a["o_wr"][0, :, LY.WR_DISP]
    t = np.arange(P.shape[0]) * b.dt_s
    x_w = b.arrays["wheel_x0"][0][None, :] + c.run.speed_m_per_s * t[:, None]
    tab, x0, dx = b.tables.rail_m[0], b.tables.rail_x0_m[0], b.tables.dx_m
    u = (x_w - x0) / dx
    i = np.clip(np.floor(u).astype(int), 0, tab.size - 2)
    eta = np.where((u >= 0) & (u < tab.size - 1), tab[i] * (1 - (u - i)) + tab[i + 1] * (u - i), 0.0)
    gap = z_w - eta - w_r
    G = b.arrays["scal"][0, LY.SC_G] if "scal" in b.arrays else b.arrays["fsc"][0, LY.FS_G]
    lost = P <= 0.0
    assert lost[:, 0].sum() > 100 and not lost[:, 1:].any()   # the leading wheel jumps, the others do not
    scale = np.max(np.abs(w_r))
    assert np.all(gap[lost] <= 1e-12 * scale)
    np.testing.assert_allclose(gap[~lost], G * P[~lost] ** (2.0 / 3.0), rtol=1e-9, atol=1e-12 * scale)
    diag = a["diag"][0]
    for j in range(4):
        runs = int(lost[0, j]) + int(np.sum(lost[1:, j] & ~lost[:-1, j]))
        assert diag[LY.DG_LOSS_STEPS + j] == lost[:, j].sum()
        assert diag[LY.DG_LOSS_EVENTS + j] == runs
    assert diag[LY.DG_LOSS_EVENTS] >= 2
