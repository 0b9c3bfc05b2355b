"""HDF5 store: write-read round trip, schema check, atomic writes."""

import h5py
import numpy as np
import pytest

from helpers import configs
from kernels import layout as LY
from workbench import store
from workbench.config import dumps_toml
from workbench.errors import RailbenchInputError
from workbench.runner import prepare, run_batch


@pytest.fixture(scope="module")
def result(taichi_cpu):
    return run_batch(prepare(configs(duration=0.003, start=0.05)), workers=1)


def test_round_trip(result, tmp_path):
    """Write, read back: every result equals the kernel output, dimension scales and units
    are attached, and the input TOML round-trips through the writer's TOML text."""
    import tomllib
    p = store.write_result(result, tmp_path / "r.h5", {"run": {"duration_s": 0.003}}, dumps_toml({"run": {"duration_s": 0.003}}))
    from workbench.results import load
    back = load(p)
    assert len(back.variants) == result.batch.V
    for i, v in enumerate(back.variants):
        np.testing.assert_array_equal(v.results["wheel_rail_force"], result.arrays["o_force"][i])
        np.testing.assert_array_equal(v.results["rail_acceleration_under_wheel"], result.arrays["o_wr"][i, :, LY.WR_ACC])
        np.testing.assert_allclose(np.diff(v.time_s), result.batch.decim * result.batch.dt_s)
        assert v.units["wheel_rail_force"] == "N"
    assert tomllib.loads(back.attrs["input_toml"]) == {"run": {"duration_s": 0.003}}
    assert store.check_file(p) == []
    with h5py.File(p) as h:
        ds = h["results/wheel_rail_force"]
        assert [d.label for d in ds.dims] == ["variant", "time", "wheel"]
        assert ds.dims[1][0].name == "/time"


def test_check_detects_wrong_units_and_nan(result, tmp_path):
    p = store.write_result(result, tmp_path / "r.h5", {}, "")
    with h5py.File(p, "a") as h:
        h["results/wheel_rail_force"].attrs["units"] = "kN"
        h["results/vehicle_velocity"][0, 0, 0] = np.nan
    problems = store.check_file(p)
    assert any("units 'kN'" in x for x in problems)
    assert any("non-finite" in x for x in problems)


def test_write_is_atomic_and_never_overwrites(result, tmp_path, monkeypatch):
    p = tmp_path / "r.h5"
    p.write_bytes(b"old")
    with pytest.raises(RailbenchInputError):
        store.write_result(result, p, {}, "")
    assert p.read_bytes() == b"old"

    def boom(*a, **k):
        raise RuntimeError("disk full")
    monkeypatch.setattr(store, "variant_table", boom)
    q = tmp_path / "new.h5"
    with pytest.raises(RuntimeError):
        store.write_result(result, q, {}, "")
    assert not q.exists() and list(tmp_path.glob(".*tmp*")) == []
