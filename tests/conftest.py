"""One fixture owns ti.init for the whole session (a second ti.init would invalidate kernels)."""

import atexit
import os
import shutil
import sys
import tempfile
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

# The disk cache (workbench.cache) of this test session lives in a folder of its own, inherited by
# spawned workers: tests neither read nor fill the user's ~/.cache/railbench.
os.environ["RAILBENCH_CACHE_DIR"] = tempfile.mkdtemp(prefix="railbench-test-cache-")
atexit.register(shutil.rmtree, os.environ["RAILBENCH_CACHE_DIR"], True)


@pytest.fixture(scope="session")
def taichi_cpu():
    from workbench.engine.runtime import init_taichi
    init_taichi("cpu")
    return "cpu"
