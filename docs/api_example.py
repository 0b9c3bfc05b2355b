"""railbench Python API, end to end (docs/api.md; CI runs this file: tests/test_api.py).

Single vs soft-pad variant of the seed harmonic on the single Timoshenko rail (short record),
their comparison as an xarray.Dataset, and the track receptance of two rail models."""

import workbench

# 1. simulate: a configuration file -> xarray.DataTree (every variable has named dims and units)
tree = workbench.simulate("data/configs/seed_harmonic_single.toml")
force = tree["results/wheel_rail_force"]
print(force.dims, force.attrs["units"], float(force.max()) / 1e3, "kN peak")

# 2. compare: -> xarray.Dataset [variant x metric], [variant x band], [variant x third_octave]
table = workbench.compare(tree, baseline="zhai-pads")
print(table["metric_value"].sel(metric="peak_wheel_rail_force_N").to_series())
print(table["band_difference_dB"].sel(band="0-200 Hz").to_series())

# 3. receptance: -> xarray.Dataset of complex receptances (m/N) per model, drive point, frequency
rec = workbench.receptance("data/configs/seed_harmonic_single.toml", models=["modal-timoshenko", "reference"],
                           fmin_Hz=200.0, fmax_Hz=1400.0, df_Hz=25.0, bays=30)
print(rec["pinned_pinned_peak_Hz"].to_series(), "Hz (pinned-pinned peak, detected)")
print(abs(rec["point"]).sel(drive="mid_span", frequency=500.0).to_series(), "m/N at 500 Hz")
