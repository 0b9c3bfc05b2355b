"""Issue 12 (model protocol) and issue 13 (launch guard): the engine reaches the rail models only
through their family, binds the kernels' arguments by name, and refuses a launch the arrays
cannot hold before any kernel runs."""

import inspect

import numpy as np
import pytest

from helpers import configs
from workbench.engine import families, runner
from workbench.engine.timeloop import bind, samples_needed
from workbench.inputs.params import MODEL_NAMES


def test_every_rail_model_has_one_family():
    """Oracle: the rail model names the parameters accept (params.MODEL_NAMES); each maps to the
    family whose name says its discretisation."""
    assert set(families.FAMILY_OF_MODEL) == set(MODEL_NAMES)
    for m, fam in families.FAMILY_OF_MODEL.items():
        assert fam.name == ("fe" if m.startswith("fe-") else "modal")


def test_kernel_arguments_are_bound_by_name():
    """Oracle: the Python signature of the function (what Taichi's kernel exposes): values are
    taken in its parameter order; a missing one is named before any launch."""
    def kernel(b, a, dx):
        return None
    assert bind(kernel, {"a": 1, "b": 2, "dx": 3, "unused": 4}) == [2, 1, 3]
    with pytest.raises(KeyError, match="dx"):
        bind(kernel, {"a": 1, "b": 2})


def test_samples_needed_matches_what_prepare_allocates():
    """Oracle: prepare sizes the outputs n_steps // decim + 1 for a whole number of output
    intervals, whichever filter; a partial last interval's second half reaches one sample more
    under the centred box average (kernels.diagnostics.output_weights: r > decim / 2 -> k + 1)."""
    b = runner.prepare(configs(rail="single", kind="smooth", duration=0.02))
    for mean in (False, True):
        assert samples_needed(b.n_steps, b.decim, mean) == b.n_out
    assert samples_needed(10 * 4 + 3, 4, True) == 12 and samples_needed(10 * 4 + 3, 4, False) == 11
    assert samples_needed(10 * 4 + 1, 4, True) == 11


def test_a_launch_beyond_the_arrays_is_refused_before_running(taichi_cpu):
    """Issue 13 guard: asking for more steps than the output arrays hold, arrays of different
    variant counts, or a run past the end of the rail is a ValueError that names the array and
    the numbers; nothing is launched (the diagnostics array is untouched)."""
    from workbench.engine.modal_rails import run_arrays
    b = runner.prepare(configs(rail="single", kind="smooth", duration=0.02))
    kw = families.MODAL.run_settings(b)
    arrays = {k: np.array(v, copy=True) for k, v in b.arrays.items()}
    diag0 = arrays["diag"].copy()
    with pytest.raises(ValueError, match="o_force"):
        run_arrays(arrays, **{**kw, "n_steps": b.n_steps + 2 * b.decim})
    bad = dict(arrays, rail=arrays["rail"][:0])
    with pytest.raises(ValueError, match="'rail'"):
        run_arrays(bad, **kw)
    with pytest.raises(ValueError, match="beyond the rail"):
        run_arrays(arrays, **{**kw, "dt": kw["dt"] * 1e4})
    with pytest.raises(ValueError, match="n_steps"):
        run_arrays(arrays, **{**kw, "n_steps": -1})
    strided = dict(arrays, rail=np.asfortranarray(arrays["rail"]))    # the predictor reads it flat
    with pytest.raises(ValueError, match="'rail' must be C-contiguous"):
        run_arrays(strided, **kw)
    assert np.array_equal(arrays["diag"], diag0)


def test_fe_set_up_is_sparse_and_equals_the_dense_solve():
    """Issue 13: FE tracks are set up with sparse matrices (banded LU static solve, stability from
    the 40-bay surrogate), so their size limit is the sparse one (families.FE.max_dof, 200 000 DOFs)
    while modal rails keep the dense limit. Oracle: the dense Cholesky static solve of the same
    model (workbench.model.system.static_equilibrium with dense K) within 1e-9 relative."""
    from workbench.inputs.params import with_override
    from workbench.model.system import static_equilibrium
    c = configs(rail="single", kind="smooth", duration=0.05)[0]
    fe = with_override(c, "rail.model", "fe-timoshenko")
    big = with_override(with_override(fe, "rail.length_m", 660.0), "run.duration_s", 0.002)
    pre = runner.preflight([big])
    assert runner.MAX_DENSE_DOF < pre.n_dof <= families.FE.max_dof
    b = runner.prepare([fe])
    m = b.models[0]
    M, K, C = families.FE.assemble(m)
    assert hasattr(K, "tocsc") and M.ndim == 1                       # sparse K, mass vector
    eta = np.zeros(4)
    sparse_st = static_equilibrium(m, eta, K)
    dense_st = static_equilibrium(m, eta, K.toarray())
    assert np.allclose(sparse_st.x, dense_st.x, rtol=1e-9, atol=1e-15)
    assert np.allclose(sparse_st.wheel_load_N, dense_st.wheel_load_N, rtol=1e-9)


_ARCH_RUN = """
import sys, numpy as np
sys.path.insert(0, {tests!r})
from helpers import configs
from workbench.engine.runner import prepare, run_batch
b = prepare(configs(rail="double", kind="harmonic", duration=0.01))
r = run_batch(b, arch={arch!r}, workers=1)
np.save({out!r}, r.arrays["o_force"])
"""


def test_cuda_run_equals_the_cpu_run(tmp_path):
    """Issue 13: the same kernels with arch = cuda (skipped where no CUDA device is present; the
    device check runs it). Oracle: the CPU run of the same batch, within 1e-10 relative to the
    largest force (both are float64; only the order of floating-point sums may differ)."""
    import subprocess
    import sys
    from pathlib import Path

    from workbench.engine.runtime import cuda_available
    if not cuda_available():
        pytest.skip("no CUDA device on this machine")
    tests = str(Path(__file__).resolve().parent)
    out = {}
    for arch in ("cpu", "cuda"):               # one Taichi arch per process
        path = str(tmp_path / f"{arch}.npy")
        subprocess.run([sys.executable, "-c", _ARCH_RUN.format(tests=tests, arch=arch, out=path)], check=True)
        out[arch] = np.load(path)
    assert np.max(np.abs(out["cuda"] - out["cpu"])) <= 1e-10 * np.max(np.abs(out["cpu"]))


def _shared_argument_pairs(name: str) -> list[tuple[str, str]]:
    """The pairs of the modal advance kernel's array arguments that share memory, bound as
    workbench.engine.modal_rails.run_arrays binds them, for one layout of tests/bounds_cases.py."""
    import itertools

    from bounds_cases import batch_of
    from kernels.modal_vtcd import KernelSettings, build_kernels
    from workbench.engine.modal_rails import flat_views
    from workbench.engine.runtime import kernel_lanes
    b = runner.prepare(batch_of(name))
    arrays = runner.make_arrays(b)
    advance = build_kernels(KernelSettings(n_layers=b.models[0].n_layers, web=b.web, lanes=kernel_lanes()))
    names = [n for n in inspect.signature(advance).parameters]
    values = dict(zip(names, bind(advance, {**arrays, **flat_views(arrays), "L": 1.0, "dx": 1.0,
                                            **dict.fromkeys(("n0", "count", "decim", "out_mean", "dt", "psi", "phi"))})))
    bound = {n: x for n, x in values.items() if isinstance(x, np.ndarray)}
    return [(p, q) for p, q in itertools.combinations(sorted(bound), 2) if np.shares_memory(bound[p], bound[q])]


@pytest.mark.parametrize("name", ["modal-single", "modal-double", "modal-double-discrete"])
def test_no_modal_kernel_argument_shares_memory_with_one_it_writes(taichi_cpu, name):
    """A CUDA launch copies each NumPy array argument to the device on its own (Taichi's CUDA
    kernel launcher), so two arguments sharing memory become two device copies, and a kernel that
    writes through one reads stale values through the other (docs/reliability.md, "Kernel memory
    safety"). Oracle: np.shares_memory over every pair of the modal advance kernel's bound array
    arguments; the one pair allowed is the static-correction tables atab / atab_flat, which the
    kernel only reads (the check finds that pair, so it does see shared memory)."""
    assert _shared_argument_pairs(name) == [("atab", "atab_flat")]


def test_no_kernel_updates_an_array_element_in_place():
    """Taichi compiles ``a[i] += x`` to an atomic operation unless it proves each iteration of the
    parallel loop owns its elements, which it cannot in the advance kernels' (variant, lane) loop
    (kernels.layout.CPU_TASK_ITERATIONS): measured, the atomic adds made that loop 23 % slower on
    one thread. Oracle: the syntax tree of every module in kernels/ holds no augmented assignment
    whose target is a subscript."""
    import ast
    from pathlib import Path
    import kernels
    found = []
    for p in sorted(Path(kernels.__file__).resolve().parent.glob("*.py")):
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.AugAssign) and isinstance(node.target, ast.Subscript):
                found.append(f"{p.name}:{node.lineno}")
    assert found == [], found
