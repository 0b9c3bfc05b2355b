"""Python API (issue 12, docs/api.md).

Oracles: the HDF5 file the API wrote, read directly with h5py (the tree must hold the same
numbers), and the comparison's definitions applied by hand to the file's own force array (peak
force, band RMS of the Welch PSD, change to the baseline in %): the Dataset must carry those
values under named dimensions. The example script of docs/api.md
runs as a user would run it, from a folder outside the repository."""

import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent


def test_docs_api_example_runs_outside_the_repository(tmp_path):
    r = subprocess.run([sys.executable, str(REPO / "docs" / "api_example.py")], cwd=tmp_path,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    assert "kN peak" in r.stdout and "pinned-pinned peak" in r.stdout


def test_simulate_and_compare_return_the_files_numbers(taichi_cpu, tmp_path):
    import workbench
    from helpers import config_text
    from workbench.analysis.compare import band_rms, psd
    cfg = tmp_path / "c.toml"
    cfg.write_text(config_text(duration=0.004, start=0.05) + '\n[[variants]]\nlabel = "a"\n\n[[variants]]\n'
                   'label = "soft"\nset = { "track.pad_stiffness_N_per_m" = 3e7 }\n')
    out = tmp_path / "r.h5"
    tree = workbench.simulate(cfg, out)
    with h5py.File(out) as h:
        F = h["results/wheel_rail_force"][()]
        t = h["time"][()]
        np.testing.assert_array_equal(tree["results/wheel_rail_force"].values, F)
    assert tree["results/wheel_rail_force"].dims == ("variant", "time", "wheel")
    assert tree["results/wheel_rail_force"].attrs["units"] == "N"
    ds = workbench.compare(tree, baseline="a")
    fs = 1.0 / (t[1] - t[0])
    for i, label in enumerate(["a", "soft"]):
        assert ds["metric_value"].sel(variant=label, metric="peak_wheel_rail_force_N") == F[i, :, 0].max()
        f, p = psd(F[i, :, 0], fs)
        np.testing.assert_allclose(ds["band_rms"].sel(variant=label, band="0-200 Hz"), band_rms(f, p, 0.0, 200.0),
                                   rtol=1e-12)
    np.testing.assert_allclose(ds["metric_change_percent"].sel(variant="soft", metric="peak_wheel_rail_force_N"),
                               100.0 * (F[1, :, 0].max() / F[0, :, 0].max() - 1.0), rtol=1e-12)
    assert ds["band_rms"].attrs["units"] == "N" and ds["band_difference_dB"].attrs["units"] == "dB"
    assert ds["band_difference_dB"].sel(variant="a").values.tolist() == [0.0] * ds.sizes["band"]
    assert list(ds["baseline"].values) == ["a", "a"]
    assert ds["third_octave_level_dB"].dims == ("variant", "third_octave")


def test_run_study_returns_the_study_file_as_a_tree(tmp_path):
    """docs/api.md: workbench.run_study runs a study and returns its file as a DataTree. Oracle:
    the study file read with h5py (same force array in its only batch)."""
    import workbench
    study = tmp_path / "tiny.toml"
    study.write_text(
        '[study]\nname = "tiny"\nconfig = "data/configs/seed_harmonic_single.toml"\nbatch_size = 1\n'
        '[set]\n"run.duration_s" = 0.004\n"run.output_rate_Hz" = 10000.0\n"rail.end_margin_m" = 3.0\n'
        '"rail.cutoff_frequency_Hz" = 1500.0\n"excitation.start_m" = 0.05\n'
        '[axes.rail]\nsingle = { "rail.file" = "data/rail/seed_table2_single.toml" }\n')
    tree = workbench.run_study(study, size="full", out=tmp_path / "out", workers=1)
    path = tmp_path / "out" / "tiny.h5"
    assert tree.attrs["railbench_path"] == str(path)
    with h5py.File(path) as h:
        (b,) = list(h["batches"])
        np.testing.assert_array_equal(tree[f"batches/{b}/results/wheel_rail_force"].values,
                                      h[f"batches/{b}/results/wheel_rail_force"][()])


def test_a_list_of_run_configs_is_checked_as_a_file_is_and_stored_re_runnable(taichi_cpu, tmp_path):
    """Oracle: the configuration file's rules (docs/api.md: the same checks as the command line).
    A list of RunConfig is refused where a file would be - duplicate or empty labels, a negative
    pad stiffness, a NaN duration (the list path used to skip every check: a LinAlgError, a
    misleading 'differs from nan') - and the stored input (input_toml) is a configuration that
    loads back to the same variants. workbench.open gives a tree that compare accepts."""
    import dataclasses

    import workbench
    from helpers import configs
    from workbench.errors import RailbenchInputError
    from workbench.inputs.config import load_config_text
    (v,) = configs(duration=0.004, start=0.05)
    soft = dataclasses.replace(v, label="soft", track=dataclasses.replace(v.track, pad_stiffness_N_per_m=3e7))
    bad_cases = [([v, v], "labels must be unique"), ([dataclasses.replace(v, label="")], "label"),
                 ([dataclasses.replace(v, track=dataclasses.replace(v.track, pad_stiffness_N_per_m=-1.0))],
                  "track.pad_stiffness_N_per_m"),
                 ([dataclasses.replace(v, run=dataclasses.replace(v.run, duration_s=float("nan")))], "run.duration_s")]
    for bad, field in bad_cases:
        with pytest.raises(RailbenchInputError, match=field):
            workbench.simulate(bad, tmp_path / "never.h5")
    assert not (tmp_path / "never.h5").exists()
    out = tmp_path / "list.h5"
    workbench.simulate([v, soft], out)
    with h5py.File(out, "r") as h:
        text = h.attrs["input_toml"]
    again, _ = load_config_text(text.decode() if isinstance(text, bytes) else text)
    assert again == [v, soft]
    tree = workbench.open(out)
    assert tree.attrs["railbench_path"] == str(out)
    assert list(workbench.compare(tree)["baseline"].values) == [v.label, v.label]
