"""Reproduces the FE element-passing table of docs/model.md (issue 9, still open):
(1) line amplitudes [N] of the leading wheel's contact force on smooth track at the 7th, 8th, 9th
and 16th sleeper-passing harmonics for 8, 16 and 32 elements per bay (l_s = 0.6 m, so v/l_e of
8 per bay is the 8th harmonic and of 16 per bay the 16th);
(2) the spread of the dynamic load-point receptance inside one element against a 128-per-bay
mesh (lumped mass, as the time-domain FE rail), with the interior compliance added.

Run: python benchmarks/fe_element_passing.py   (~5 min on 2 cores; 32 per bay dominates)."""

import sys
from pathlib import Path

import numpy as np
import scipy.sparse.linalg as spla

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from helpers import configs  # noqa: E402
from workbench.fe_rail import assemble_fe_track, interior_compliance_m_per_N  # noqa: E402


def receptance_spread():
    c = configs(rail="single")[0]
    sec = c.rail.section
    ref = assemble_fe_track("fe-timoshenko", c.rail, c.track, 40, 128)
    le_ref = c.track.sleeper_spacing_m / 128
    tab_ref = interior_compliance_m_per_N(sec, le_ref)
    print("dynamic load-point receptance inside one element, % against 128 per bay (lumped mass)")
    print(f"{'f [Hz]':>8} {'per bay':>8} {'min %':>8} {'max %':>8} {'spread %':>9}")
    for f in (500.0, 1111.0, 2222.0):
        w = 2 * np.pi * f
        sr = spla.splu((ref.K - w**2 * ref.M + 1j * w * ref.C).tocsc())
        for n in (8, 16, 32):
            le = c.track.sleeper_spacing_m / n
            tab = interior_compliance_m_per_N(sec, le)
            t = assemble_fe_track("fe-timoshenko", c.rail, c.track, 40, n, lumped=True)
            s = spla.splu((t.K - w**2 * t.M + 1j * w * t.C).tocsc())
            errs = []
            for xi in np.linspace(0, 1, 9):
                x = 20 * c.track.sleeper_spacing_m + (n // 2 - 1 + xi) * le
                a = t.displacement_at(s.solve(t.load_vector(0, x).astype(complex)), 0, x)
                a += np.interp(xi * (len(tab) - 1), np.arange(len(tab)), tab)
                b = ref.displacement_at(sr.solve(ref.load_vector(0, x).astype(complex)), 0, x)
                xr = (x / le_ref) % 1.0
                b += np.interp(xr * (len(tab_ref) - 1), np.arange(len(tab_ref)), tab_ref)
                errs.append(100 * (abs(a) / abs(b) - 1))
            print(f"{f:8.0f} {n:8d} {min(errs):8.2f} {max(errs):8.2f} {max(errs) - min(errs):9.2f}")


def lines():
    import taichi as ti
    ti.init(arch=ti.cpu, log_level=ti.WARN)
    from test_reference_tracks import _line_amplitudes
    print("line amplitudes [N], smooth track, FE Timoshenko rail")
    print(f"{'km/h':>6} {'per bay':>8} {'7 v/l_s':>9} {'8 v/l_s':>9} {'9 v/l_s':>9} {'16 v/l_s':>9}")
    for kmh in (250.0, 300.0, 350.0):
        f = kmh / 3.6 / 0.6 * np.array([7, 8, 9, 16])
        for epb in (8, 16, 32):
            a = _line_amplitudes("fe-timoshenko", epb, kmh, f)
            print(f"{kmh:6.0f} {epb:8d} " + " ".join(f"{x:9.1f}" for x in a), flush=True)


if __name__ == "__main__":
    receptance_spread()
    lines()
