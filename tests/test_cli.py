"""The railbench CLI end to end: simulate, inspect, and bad input that writes nothing."""

import json
import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from helpers import assert_netcdf_readable, config_text
from workbench.cli import app
from workbench.errors import RailbenchInputError

runner = CliRunner()


def write_config(tmp_path, text=None, name="cfg.toml"):
    p = tmp_path / name
    p.write_text(text if text is not None else config_text(duration=0.003, kind="harmonic", start=0.05))
    return p


def test_simulate_then_inspect(taichi_cpu, tmp_path):
    cfg = write_config(tmp_path, config_text(duration=0.003, start=0.05) +
                       '\n[[variants]]\nlabel = "a"\n\n[[variants]]\nlabel = "soft"\nset = { "track.pad_stiffness_N_per_m" = 3e7 }\n')
    out = tmp_path / "r.h5"
    res = runner.invoke(app, ["simulate", str(cfg), "--out", str(out), "--workers", "1", "--quiet"])
    assert res.exit_code == 0, res.output
    assert out.is_file()
    res = runner.invoke(app, ["inspect", str(out)])
    assert res.exit_code == 0, res.output
    assert "schema check    OK" in res.output and "soft" in res.output
    with h5py.File(out) as h:
        assert h["results/wheel_rail_force"].shape[0] == 2
        assert h["variant_table/track.pad_stiffness_N_per_m"].attrs["units"] == "N/m"
        assert "[run]" in h.attrs["input_toml"]
        assert np.all(np.isfinite(h["results/wheel_rail_force"][()]))
    assert_netcdf_readable(out)          # issue 12: every group opens in xarray with named dimensions


def test_existing_file_is_not_overwritten_without_flag(taichi_cpu, tmp_path):
    cfg = write_config(tmp_path)
    out = tmp_path / "r.h5"
    out.write_bytes(b"precious")
    res = runner.invoke(app, ["simulate", str(cfg), "--out", str(out), "--workers", "1", "--quiet"])
    assert res.exit_code != 0
    assert "--overwrite" in res.output
    assert out.read_bytes() == b"precious"
    res = runner.invoke(app, ["simulate", str(cfg), "--out", str(out), "--workers", "1", "--quiet", "--overwrite"])
    assert res.exit_code == 0, res.output
    assert h5py.is_hdf5(out)


BAD = [
    ("negative mass", ('file = "data/vehicle/seed_table1.toml"', 'file = "data/vehicle/seed_table1.toml"\ncar_body_mass_kg = -5.0'),
     ["vehicle.car_body_mass_kg", "-5.0", "> 0"]),
    ("unknown field", ('[contact]\ntread = "worn"', '[contact]\ntread = "worn"\nwheel_radius = 0.43'),
     ["contact.wheel_radius", "unknown field", "wheel_radius_m"]),
    ("missing section", ('[track]\nfile = "data/track/zhai_ballasted.toml"', ''),
     ["track", "missing section"]),
    ("unstable time step", ('time_step_s = 0.0', 'time_step_s = 0.001'),
     ["run.time_step_s", "0.001", "allowed: <=", "try time_step_s"]),
    ("non-numeric", ('duration_s = 0.003', 'duration_s = "long"'),
     ["run.duration_s", "'long'", "not numeric"]),
    ("bad choice", ('kind = "harmonic"', 'kind = "sawtooth"'),
     ["excitation.kind", "'sawtooth'", "one of"]),
    ("output rate too low", ('output_rate_Hz = 20000.0', 'output_rate_Hz = 10.0'),
     ["run.output_rate_Hz", "10.0", "allowed: >="]),
    ("table step too coarse", ('n_periods = 2', 'n_periods = 2\ntable_step_m = 0.05'),
     ["excitation.table_step_m", "0.05", "allowed: <= 0.0125"]),
    ("flat longer than the wheel", [('n_periods = 2', 'n_periods = 2\n[excitation.wheel]\nkind = "flat"\nflat_length_m = 0.3\n'),
                                    ('tread = "worn"', 'tread = "worn"\nwheel_radius_m = 0.12')],
     ["excitation.wheel.flat_length_m", "0.3", "< 2 R"]),
    ("wheelsets overlap", ('file = "data/vehicle/seed_table1.toml"', 'file = "data/vehicle/seed_table1.toml"\n'
                           'wheelset_semi_spacing_m = 9.0'),
     ["vehicle.wheelset_semi_spacing_m", "9.0", "< bogie_semi_spacing_m"]),
    ("margin too small", ('end_margin_m = 3.0', 'end_margin_m = 0.0'), ["rail.end_margin_m", "0.0", ">= 3"]),
]


@pytest.mark.parametrize("name,edit,expect", BAD, ids=[b[0] for b in BAD])
def test_bad_input_names_field_value_and_range_and_writes_nothing(taichi_cpu, tmp_path, name, edit, expect):
    text = config_text(duration=0.003)
    for old, new in (edit if isinstance(edit, list) else [edit]):
        assert old in text
        text = text.replace(old, new, 1)
    cfg = write_config(tmp_path, text)
    out = tmp_path / "r.h5"
    res = runner.invoke(app, ["simulate", str(cfg), "--out", str(out), "--workers", "1", "--quiet"])
    assert res.exit_code == 2, res.output
    for piece in expect:
        assert piece in res.output, (piece, res.output)
    assert not out.exists()
    assert list(tmp_path.glob("*.h5")) == [] and list(tmp_path.glob(".*tmp*")) == []


def test_inspect_reports_a_broken_file(tmp_path):
    p = tmp_path / "broken.h5"
    with h5py.File(p, "w") as h:
        h.attrs["schema_version"] = "1.0"
    res = runner.invoke(app, ["inspect", str(p)])
    assert res.exit_code == 1
    assert "FAILED" in res.output and "missing" in res.output


def test_unknown_arch_is_refused(tmp_path):
    cfg = write_config(tmp_path)
    res = runner.invoke(app, ["simulate", str(cfg), "--out", str(tmp_path / "r.h5"), "--arch", "tpu"])
    assert res.exit_code == 2 and "--arch" in res.output


def test_excitation_preview_and_sweeps_over_excitation(taichi_cpu, tmp_path):
    """`railbench excitation preview` writes a PNG for random + polygon inputs; a [sweep] over
    excitation.seed and polygon orders (list values) expands to variants whose seeds are stored."""
    text = config_text(duration=0.01, kind="random").replace('kind = "random"', 'kind = "random"\nspectrum = "german-low"\n'
                                                            'min_wavelength_m = 1.0\nmax_wavelength_m = 50.0')
    text += ('\n[excitation.wheel]\nkind = "polygon"\norders = [10]\namplitudes_m = [1e-5]\n'
             '\n[sweep]\n"excitation.seed" = [4, 5]\n"excitation.wheel.orders" = [[3], [19]]\n')
    cfg = write_config(tmp_path, text)
    fig = tmp_path / "prev.png"
    res = runner.invoke(app, ["excitation", "preview", str(cfg), "--out", str(fig)])
    assert res.exit_code == 0, res.output
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    out = tmp_path / "r.h5"
    res = runner.invoke(app, ["simulate", str(cfg), "--out", str(out), "--workers", "1", "--quiet"])
    assert res.exit_code == 0, res.output
    import json
    with h5py.File(out) as h:
        assert h["results/wheel_rail_force"].shape[0] == 4
        seeds = json.loads(h.attrs["seeds_json"])
        assert sorted(v["excitation.seed"] for v in seeds.values()) == [4, 4, 5, 5]
        assert "excitation.wheel.orders" in h["variant_table"]


def test_random_band_outside_the_spectrum_is_refused(tmp_path):
    text = config_text(duration=0.01, kind="random").replace('kind = "random"', 'kind = "random"\nmin_wavelength_m = 0.5')
    cfg = write_config(tmp_path, text)
    res = runner.invoke(app, ["simulate", str(cfg), "--out", str(tmp_path / "r.h5"), "--workers", "1", "--quiet"])
    assert res.exit_code == 2
    assert "excitation.min_wavelength_m = 0.5" in res.output and ">= 2 m" in res.output and "extrapolate" in res.output
    assert not (tmp_path / "r.h5").exists()


def test_receptance_command_writes_file_and_plot(tmp_path):
    """`railbench receptance` stores complex receptances with units, resonances as attributes and
    the solver path of each curve, draws the figure, and passes the schema check; bad frequency
    ranges are refused."""
    cfg = write_config(tmp_path, config_text(rail="single", kind="smooth"))
    out, fig = tmp_path / "rec.h5", tmp_path / "rec.png"
    res = runner.invoke(app, ["receptance", str(cfg), "--out", str(out), "--fmin", "50", "--fmax", "1500",
                              "--df", "25", "--models", "fe-timoshenko,fe-euler,reference", "--bays", "60",
                              "--plot", str(fig)])
    assert res.exit_code == 0, res.output
    assert fig.read_bytes()[:4] == b"\x89PNG"
    with h5py.File(out) as h:
        ds = h["receptance/point_receptance"]
        assert ds.dtype.kind == "c" and ds.attrs["units"] == "m/N" and ds.shape == (3, 2, 59)
        pp = ds.attrs["pinned_pinned_peak_Hz"]
        assert 1000 < pp[0] < 1200 and 1300 < pp[1] < 1600     # Timoshenko vs Euler pinned-pinned
        assert json.loads(h.attrs["solver_json"]) == {"fe-timoshenko": "condensed", "fe-euler": "ordered",
                                                      "reference": "reference"}
    assert_netcdf_readable(out)
    res = runner.invoke(app, ["inspect", str(out)])
    assert res.exit_code == 0 and "schema check    OK" in res.output
    res = runner.invoke(app, ["receptance", str(cfg), "--out", str(tmp_path / "x.h5"), "--fmin", "500", "--fmax", "100"])
    assert res.exit_code == 2 and "--fmin" in res.output and not (tmp_path / "x.h5").exists()
    res = runner.invoke(app, ["receptance", str(cfg), "--out", str(tmp_path / "x.h5"), "--models", "fe-double-timoshenko"])
    assert res.exit_code == 2 and "allowed for this rail" in res.output


def test_receptance_command_honours_the_rail_fields(tmp_path):
    """`railbench receptance` builds every model from the configuration's own rail fields: two
    configurations that differ only in rail.elements_per_bay (8 and 16) give FE receptances equal
    to workbench.analysis.receptance.track_receptance with those meshes (1e-12) and different from each
    other (the meshes differ by ~1e-4 near the pinned-pinned frequency); rail.n_modes reaches the
    modal rail the same way."""
    from workbench.inputs.config import load_config
    from workbench.analysis.receptance import track_receptance
    freqs = np.arange(800.0, 1200.1, 100.0)
    got = {}
    for epb, nm in ((8, 120), (16, 160)):
        text = config_text(rail="single", kind="smooth").replace(
            "cutoff_frequency_Hz = 1500.0", f"cutoff_frequency_Hz = 1500.0\nelements_per_bay = {epb}\nn_modes = {nm}")
        cfg = write_config(tmp_path, text, name=f"c{epb}.toml")
        out = tmp_path / f"r{epb}.h5"
        res = runner.invoke(app, ["receptance", str(cfg), "--out", str(out), "--fmin", "800", "--fmax", "1200",
                                  "--df", "100", "--models", "fe-timoshenko,modal-timoshenko", "--bays", "40"])
        assert res.exit_code == 0, res.output
        with h5py.File(out) as h:
            got[epb] = h["receptance/point_receptance"][()]
        c = load_config(cfg)[0][0]
        for i, model in enumerate(("fe-timoshenko", "modal-timoshenko")):
            ref = track_receptance(model, c.rail, c.track, c.vehicle, freqs, n_bays=40).point_m_per_N
            np.testing.assert_allclose(got[epb][i], ref, rtol=1e-12)
    assert np.max(np.abs(got[8][0] / got[16][0] - 1)) > 1e-5
    assert np.max(np.abs(got[8][1] / got[16][1] - 1)) > 1e-6


def test_receptance_log_grid_is_checked_before_any_work(tmp_path):
    """`railbench receptance --per-decade` takes a log-spaced grid; a count below 4 per decade is
    refused naming the option (exit 2), nothing written."""
    cfg = write_config(tmp_path, config_text(rail="single", kind="smooth"), name="c.toml")
    out = tmp_path / "r.h5"
    res = runner.invoke(app, ["receptance", str(cfg), "--out", str(out), "--per-decade", "2"])
    assert res.exit_code == 2 and "--per-decade" in res.output and not out.exists(), res.output


@pytest.mark.parametrize("args, field", [(["--models", ",,"], "--models"),
                                         (["--models", "reference,reference"], "--models"),
                                         (["--plot", "NOTDIR/x.png"], "--plot")])
def test_receptance_models_and_plot_are_checked_before_any_work(tmp_path, args, field):
    """Oracle: the input convention (a bad option is refused naming it, exit 2, nothing written):
    an empty model list, a model named twice, and a plot inside a path whose folder is a file
    used to give an IndexError, a duplicated model axis and a FileExistsError after the HDF5 had
    been written. The Python API takes one model as a string, and refuses an empty list."""
    from workbench import api
    cfg = write_config(tmp_path, config_text(rail="single", kind="smooth"), name="c.toml")
    (tmp_path / "NOTDIR").write_text("a file")
    out = tmp_path / "r.h5"
    args = [a.replace("NOTDIR", str(tmp_path / "NOTDIR")) for a in args]
    res = runner.invoke(app, ["receptance", str(cfg), "--out", str(out), *args])
    assert res.exit_code == 2 and field in res.output and not out.exists(), res.output
    ds = api.receptance(cfg, models="reference", fmin_Hz=100.0, fmax_Hz=200.0, df_Hz=25.0, bays=20)
    assert list(ds["model"].values) == ["reference"]
    with pytest.raises(RailbenchInputError, match="models"):
        api.receptance(cfg, models=[], fmin_Hz=100.0, fmax_Hz=200.0, df_Hz=25.0, bays=20)


def test_simulate_fe_rail(taichi_cpu, tmp_path):
    """Any rail model runs by name through the same CLI: an FE double rail writes a valid file."""
    text = config_text(rail="double", duration=0.002, start=0.02).replace(
        'file = "data/rail/seed_table2_double.toml"', 'file = "data/rail/seed_table2_double.toml"\nmodel = "fe-double-timoshenko"')
    cfg = write_config(tmp_path, text)
    out = tmp_path / "fe.h5"
    res = runner.invoke(app, ["simulate", str(cfg), "--out", str(out), "--workers", "1", "--quiet"])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["inspect", str(out)])
    assert res.exit_code == 0 and "fe-double-timoshenko" in res.output and "schema check    OK" in res.output


def test_cuda_is_refused_clearly_where_absent(taichi_cpu, tmp_path):
    """`--arch cuda` runs where CUDA exists; elsewhere it exits 2 with a message and writes nothing."""
    from workbench.engine.runtime import cuda_available
    if cuda_available():
        pytest.skip("CUDA present: covered by the device check")
    cfg = write_config(tmp_path)
    res = runner.invoke(app, ["simulate", str(cfg), "--out", str(tmp_path / "r.h5"), "--arch", "cuda", "--quiet"])
    assert res.exit_code == 2 and "no CUDA device" in res.output
    assert not (tmp_path / "r.h5").exists()


def test_input_and_divergence_errors_survive_a_worker_process():
    """Issue 11, item 1: errors raised in a spawned worker are pickled back to the parent; both
    carry their fields through pickle (the default reduction passed only the message and failed)."""
    import pickle

    from workbench.errors import DivergenceError, RailbenchInputError
    e = pickle.loads(pickle.dumps(RailbenchInputError("run.output_rate_Hz", 1.0, "allowed: >= 20 Hz", "why")))
    assert (e.field, e.value, e.allowed, e.detail) == ("run.output_rate_Hz", 1.0, "allowed: >= 20 Hz", "why")
    assert str(e) == "run.output_rate_Hz = 1.0: allowed: >= 20 Hz (why)"
    d = pickle.loads(pickle.dumps(DivergenceError(3, "soft", 120, 1.2e-3)))
    assert (d.variant_index, d.label, d.step, d.time_s) == (3, "soft", 120, 1.2e-3) and "diverged at step 120" in str(d)
