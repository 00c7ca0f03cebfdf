"""The test session's settings: float64, one fresh compile cache for all workers, hypothesis profiles.

Tests run in float64: results are compared with numpy to 1e-9.

JAX's on-disk compilation cache is a fresh temporary folder for the session, made by the first pytest
process and inherited by its xdist workers and every process a test starts; it is removed when the
session ends.  So a program one test file compiled is loaded, not compiled again, by the other files
and workers (the suite is compile-bound), and still no test depends on what an earlier run left in
the user's cache folder.  ``FTWS_COMPILE_CACHE`` set in the environment wins (``0``: off);
tests/test_compile_cache.py sets its own in its own processes.

XLA compiles at its default optimization level, as for users and the benchmarks.  A lower level (the
same HLO, less LLVM optimization of the machine code) was measured for the session and rejected:
``--xla_backend_optimization_level=0`` halves a 7-joint full-pose kernel's compile (16 -> 7.8 CPU s) but
its code runs 36 times slower (32768 configurations: 0.26 -> 9.3 CPU s), and the refinement's SQP loops
with it (tests/test_compile_reuse.py: 60 CPU s, more than 337 at level 0 when it was stopped); level 1
saves a fifth of that compile and 5% of the SQP program's for 10% more run time, and moves last bits.

Hypothesis runs the profile ``ci`` when the environment has ``CI=true`` (``.ci/run`` sets it):
derandomized, so that a landing is never failed by an old bug that a new random example happened to
hit.  Elsewhere the profile ``dev`` explores new examples on every run; a bug it finds becomes an
explicit ``@example`` (or a regression test) next to the property.  ``--hypothesis-profile=NAME``
picks one by name.
"""

import gc
import os
import shutil
import tempfile

# Before ftws is imported (ftws.kernel.compile_cache reads it once, at import).  Only the first
# process makes the folder: xdist workers find it in the environment they inherit.
_SESSION_CACHE = None
if not os.environ.get("FTWS_COMPILE_CACHE"):
    _SESSION_CACHE = tempfile.mkdtemp(prefix="ftws-test-jax-")
    os.environ["FTWS_COMPILE_CACHE"] = _SESSION_CACHE

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)


import pytest  # noqa: E402
from hypothesis import settings  # noqa: E402

from ftws.maps import curve as _curve  # noqa: E402

# The test modules' own settings(...) objects are made at their import, after this, and take every
# value they do not set (derandomize, database) from the loaded profile.
# No deadline: a JAX compile inside an example, or a loaded machine, is not a bug (no test asserts speed).
settings.register_profile("ci", derandomize=True, database=None, deadline=None, print_blob=True)
settings.register_profile("dev", deadline=None, print_blob=True)
settings.load_profile("ci" if os.environ.get("CI", "").lower() == "true" else "dev")


def pytest_report_header(config):
    cache = os.environ.get("FTWS_COMPILE_CACHE")
    return f"hypothesis profile: {settings.get_current_profile_name()}; compile cache: {cache}"


def pytest_unconfigure(config):
    if _SESSION_CACHE is not None:
        shutil.rmtree(_SESSION_CACHE, ignore_errors=True)


# The files that take longest (pytest --durations of a CI run, summed per file), longest first: xdist hands
# whole files to the workers in collection order (``--dist loadfile --no-loadscope-reorder``), so a long file
# starts early instead of running alone at the end while the other worker idles.  A file that compiles a
# program another file reuses comes well before it (test_benchmarks before test_joints: the panda and 7-DOF
# full-pose curves; test_max_k_map before test_voxels and test_cli_map; test_measures before test_measures_m6:
# the 7-joint full-pose arm from q and the 6 x 8 Jacobians), so that the second finds it in the
# session's cache instead of compiling it at the same time.  Every other file follows in its usual order.
# A guess at order only: a file missing here runs all the same.
LONGEST_FIRST = (
    "test_sharding.py",
    "test_measures.py",
    "test_max_k_map.py",
    "test_benchmarks.py",
    "test_compile_reuse.py",
    "test_view.py",
    "test_examples.py",
    "test_joints.py",
    "test_compile_cache.py",
    "test_platform_maps.py",
    "test_spatial.py",
    "test_task.py",
    "test_voxels.py",
    "test_paths.py",
    "test_urdf.py",
    "test_robustness.py",
    "test_measures_m6.py",
    "test_default_dtype.py",
    "test_optimal.py",
    "test_refine.py",
    "test_cli_map.py",
    "test_cli.py",
    "test_guarantees.py",
    "test_limits.py",
    "test_chain.py",
)


def pytest_collection_modifyitems(session, config, items):
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: a file's own order stays


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_programs():
    """Drop JAX's compiled programs after each test module.

    One pytest process otherwise keeps every XLA program the suite compiles (hundreds, the full-pose
    ones large), which is far more than any user's process holds and made a late compile crash once.
    The session's compile cache on disk keeps them for the modules that need them again.
    """
    yield
    jax.clear_caches()
    gc.collect()


@pytest.fixture
def compute_calls(monkeypatch):
    """Counts the grid computations that max_k_curve really runs (a cache hit runs none)."""
    calls = []
    grid_curve = _curve._grid_curve

    def counting(*args, **kwargs):
        calls.append(args)
        return grid_curve(*args, **kwargs)

    monkeypatch.setattr(_curve, "_grid_curve", counting)
    return calls
