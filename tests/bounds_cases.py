"""The small batches tests/test_kernel_bounds.py runs with and without Taichi's bounds checks:
one per kernel layout (modal single and double rails, continuous and discrete web, static
correction on, both output filters, the sleeper products with and without their FFT path;
assembled FE single and double rails)."""

import dataclasses

from helpers import configs
from workbench.inputs.params import with_override

DISCRETE = '\n[rail.web]\nkind = "discrete"\nstiffness_N_per_m2 = 4.2857e9\ndamping_N_s_per_m2 = 5456.0\n'

CASES = {
    # name: (rail, extra TOML, rail.model or None, output filter, rail length in m or None)
    "modal-single": ("single", "", None, "sample", None),
    "modal-single-mean": ("single", "", None, "mean", None),
    "modal-double": ("double", "", None, "mean", None),
    "modal-double-discrete": ("double", DISCRETE, None, "sample", None),
    # 64 bays: the sleeper products' FFT path compiled in (tests/test_kernel_twin.py, 38.4 m)
    "modal-double-discrete-fft": ("double", DISCRETE, None, "mean", 38.4),
    "fe-single": ("single", "", "fe-timoshenko", "mean", None),
    "fe-double-discrete": ("double", DISCRETE, "fe-double-timoshenko", "sample", None),
}


def batch_of(name: str):
    """Two variants (pad stiffness 0.8 and 1.25 times the track file's) of the seed harmonic,
    3 ms at 250 km/h: a few hundred steps through every piece of the kernel."""
    rail, extra, model, filt, length_m = CASES[name]
    base = configs(rail=rail, duration=0.003, speed_kmh=250.0, start=0.02, extra=extra, filt=filt)[0]
    if length_m is not None:
        base = with_override(base, "rail.length_m", length_m)
    if model is not None:
        base = with_override(base, "rail.model", model)
    k = base.track.pad_stiffness_N_per_m
    return [dataclasses.replace(with_override(base, "track.pad_stiffness_N_per_m", f * k), label=f"k{i}")
            for i, f in enumerate((0.8, 1.25))]
