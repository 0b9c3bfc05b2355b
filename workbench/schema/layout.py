"""The HDF5 schema: every name, dimension and unit of every file kind, declared once here and
used by the writers (store), the checker (check) and the reader (results).

Layout (schema 1.0, documented in docs/hdf5_schema.md)::

    /                         attrs: schema_version, software_version, git_commit, created_utc,
                              input_toml, input_json, seeds_json, rail_model, web, arch, ...
    /time [T]                 s, dimension scale
    /variant [V]              variant labels, dimension scale
    /wheel [4]                wheel number 1..4 (1 = leading), dimension scale
    /vehicle_dof [10]         vehicle DOF names, dimension scale (attr units per DOF)
    /observation_point [2]    'mid_span', 'above_sleeper', dimension scale (attr x_m)
    /observation_sleeper [2]  sleeper indices, dimension scale
    /rail_layer [nL]          'rail' or 'head', 'foot', dimension scale
    /results/<name>           time histories [V, T, ...] and counters [V, 4], attrs units, dims
    /model/<name>             per-variant derived model data [V, ...] and batch scalars (attrs)
    /variant_table/<path>     one column per input field that differs between variants (units)
    /excitation/...           the sampled irregularity tables the kernel read

Every dataset carries a ``units`` attribute and a ``dims`` attribute naming its axes.
Files are written to a temporary name in the target folder, fsynced, renamed (os.replace) and the
folder fsynced (durable_replace). One checker (check_file) stands behind every reader.
"""

from __future__ import annotations

import datetime as _dt
import json
import subprocess
from pathlib import Path

import h5py
import numpy as np


from .. import __version__


SCHEMA_VERSION = "1.0"

# name -> (dims, units, description); dims use the dimension-scale names above
RESULTS: dict[str, tuple[tuple[str, ...], str, str]] = {
    "wheel_rail_force": (("variant", "time", "wheel"), "N", "Hertz wheel-rail contact force"),
    "vehicle_displacement": (("variant", "time", "vehicle_dof"), "m|rad", "vehicle DOF displacement (units per DOF in /vehicle_dof)"),
    "vehicle_velocity": (("variant", "time", "vehicle_dof"), "m/s|rad/s", "vehicle DOF velocity"),
    "vehicle_acceleration": (("variant", "time", "vehicle_dof"), "m/s^2|rad/s^2", "vehicle DOF acceleration"),
    "rail_displacement_under_wheel": (("variant", "time", "wheel"), "m", "rail (head) displacement at the wheel position, the whole deflection: z_w - irregularity - G P^(2/3)"),
    "rail_acceleration_under_wheel": (("variant", "time", "wheel"), "m/s^2", "rail (head) acceleration at the wheel position"),
    "head_foot_relative_displacement_under_wheel": (("variant", "time", "wheel"), "m", "rail head minus rail foot displacement at the wheel (0 for a single beam)"),
    "rail_displacement_at_observation": (("variant", "time", "rail_layer", "observation_point"), "m", "rail displacement at the observation points, per layer"),
    "rail_acceleration_at_observation": (("variant", "time", "rail_layer", "observation_point"), "m/s^2", "rail acceleration at the observation points, per layer"),
    "head_foot_relative_displacement_at_observation": (("variant", "time", "observation_point"), "m", "rail head minus rail foot at the observation points (0 for a single beam)"),
    "pad_force_at_observation_sleepers": (("variant", "time", "observation_sleeper"), "N", "rail pad force (compression positive)"),
    "contact_loss_steps": (("variant", "wheel"), "1", "time steps without wheel-rail contact"),
    "contact_loss_events": (("variant", "wheel"), "1", "number of separate losses of contact"),
}

MODEL: dict[str, tuple[tuple[str, ...], str, str]] = {
    "static_wheel_load": (("variant", "wheel"), "N", "static wheel load from the equilibrium solve"),
    "static_compression": (("variant", "wheel"), "m", "static Hertz compression delta"),
    "wheel_initial_position": (("variant", "wheel"), "m", "rail coordinate of each wheel at t = 0"),
    "speed": (("variant",), "m/s", "vehicle speed"),
    "stability_time_step_limit": (("variant",), "s", "stability limit of the time step"),
    "max_natural_frequency": (("variant",), "Hz", "highest natural frequency of the linearised system"),
    "pinned_pinned_estimate": (("variant",), "Hz", "first simply supported Timoshenko mode of one bay (wheel-side layer)"),
}

MODEL_ATTRS = {"time_step_s": "s", "rail_length_m": "m", "n_modes": "1", "n_sleepers": "1",
               "sleeper_spacing_m": "m", "decimation": "1", "output_rate_Hz": "Hz", "n_steps": "1"}

SCALES = ("time", "variant", "wheel", "vehicle_dof", "observation_point", "observation_sleeper", "rail_layer")


def git_commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).resolve().parent,
                             capture_output=True, text=True, timeout=5)
        sha = out.stdout.strip()
        if out.returncode != 0 or not sha:
            return "unknown"
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=Path(__file__).resolve().parent, capture_output=True, text=True, timeout=5)
        return sha + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def create_dataset(grp: h5py.Group, name: str, data: np.ndarray, dims: tuple[str, ...], units: str, desc: str,
            compress: bool = True) -> h5py.Dataset:
    data = np.asarray(data)
    kw = {}
    if compress and data.ndim >= 2 and data.size > 1024:
        chunks = (1,) + data.shape[1:]
        kw = dict(compression="gzip", compression_opts=4, shuffle=True, chunks=chunks)
    ds = grp.create_dataset(name, data=data, **kw)
    ds.attrs["units"] = units
    ds.attrs["dims"] = json.dumps(list(dims))
    ds.attrs["description"] = desc
    return ds


def provenance_attrs(h: h5py.File, input_doc: dict, input_toml: str, seeds: dict) -> None:
    h.attrs["schema_version"] = SCHEMA_VERSION
    h.attrs["software_version"] = __version__
    h.attrs["git_commit"] = git_commit()
    h.attrs["created_utc"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    h.attrs["input_toml"] = input_toml
    h.attrs["input_json"] = json.dumps(input_doc, sort_keys=True)
    h.attrs["seeds_json"] = json.dumps(seeds)


def attach(ds: h5py.Dataset, dims: tuple[str, ...], scales: dict) -> None:
    for i, d in enumerate(dims):
        ds.dims[i].attach_scale(scales[d])
        ds.dims[i].label = d


RECEPTANCE: dict[str, tuple[tuple[str, ...], str, str]] = {
    "point_receptance": (("model", "drive_point", "frequency"), "m/N", "rail head displacement / force at the drive point (complex)"),
    "foot_point_receptance": (("model", "drive_point", "frequency"), "m/N", "rail foot displacement / force at the drive point (complex; NaN for single rails)"),
    "transfer_receptance": (("model", "transfer_position", "frequency"), "m/N", "rail head displacement / force along the track from the mid-span drive (complex)"),
    "decay_rate": (("model", "third_octave_band"), "dB/m", "EN 15461 track decay rate"),
}

RESONANCE_KEYS = ("pinned_pinned_peak_Hz", "pinned_pinned_antiresonance_Hz", "pinned_pinned_estimate_Hz",
                  "rail_on_pad_peak_Hz", "rail_on_pad_estimate_Hz", "sleeper_on_ballast_peak_Hz",
                  "sleeper_on_ballast_estimate_Hz")

STRING_KINDS, INT_KINDS, NUM_KINDS = "OSU", "iu", "fiu"

SCALE_KINDS = {"time": "f", "variant": STRING_KINDS, "wheel": INT_KINDS, "vehicle_dof": STRING_KINDS,
               "observation_point": STRING_KINDS, "observation_sleeper": INT_KINDS, "rail_layer": STRING_KINDS}

FIXED_SIZES = {"wheel": (4,), "vehicle_dof": (10,), "observation_point": (2,), "rail_layer": (1, 2)}

ROOT_ATTRS = ("schema_version", "software_version", "git_commit", "created_utc", "input_toml", "seeds_json")

RECEPTANCE_SCALES = {"frequency": "f", "model": STRING_KINDS, "drive_point": STRING_KINDS,
                     "transfer_position": "f", "third_octave_band": "f"}

RECEPTANCE_KINDS = {"point_receptance": "c", "foot_point_receptance": "c", "transfer_receptance": "c",
                    "decay_rate": "f"}
