"""JAX's persistent compilation cache: a second process loads the grid step instead of compiling it."""

import os
import subprocess
import sys

import pytest

# Only the folder choice, no compile: for the tests of which folder is chosen.
CHOICE_SCRIPT = "import ftws, json; from ftws.kernel import compile_cache; print(json.dumps(compile_cache.CHOICE))"

SCRIPT = """
import json, sys
import jax.monitoring
hits = []
jax.monitoring.register_event_listener(lambda event, **kw: hits.append(event))
import numpy as np
import ftws
from ftws.kernel import compile_cache
robot = ftws.Planar([1.0, 0.8, 0.5])  # the cheapest grid step to compile: two of these processes compile it
curve = ftws.max_k_curve(robot, failures=1, resolution=12, bins=10, progress=False)
print(json.dumps({"choice": compile_cache.CHOICE, "hits": hits.count("/jax/compilation_cache/cache_hits"),
                  "max_k": np.nan_to_num(curve.max_k).tolist(), "provenance": curve.metadata["compile_cache"]}))
"""


def run(env, script=SCRIPT):
    out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    import json

    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.fixture
def env():
    env = dict(os.environ)
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    env["FTWS_CPU_DEVICES"] = "1"
    return env


def test_a_second_process_loads_the_compiled_step(env, tmp_path):
    env["FTWS_COMPILE_CACHE"] = str(tmp_path / "jax")
    first, second = run(env), run(env)
    assert first["choice"]["compile_cache"] == str(tmp_path / "jax") == first["provenance"]
    assert first["hits"] == 0 and second["hits"] >= 1  # the grid step came from the disk
    assert any((tmp_path / "jax").iterdir())
    assert second["max_k"] == first["max_k"]  # the same program, the same numbers


def test_it_can_be_switched_off(env, tmp_path):
    env["FTWS_COMPILE_CACHE"] = "0"
    env["XDG_CACHE_HOME"] = str(tmp_path)
    result = run(env)  # a curve computed: nothing stored, nothing loaded
    assert result["choice"]["compile_cache"] is None and result["hits"] == 0
    assert not (tmp_path / "ftws").exists()
    for value in ("off", "False", " no "):  # the other spellings, read the same way (no compile needed)
        env["FTWS_COMPILE_CACHE"] = value
        assert run(env, CHOICE_SCRIPT)["compile_cache"] is None, value


def test_default_is_the_users_cache_folder(env, tmp_path):
    env.pop("FTWS_COMPILE_CACHE", None)
    env["XDG_CACHE_HOME"] = str(tmp_path)
    assert run(env, CHOICE_SCRIPT)["compile_cache"] == str(tmp_path / "ftws" / "jax")


def test_the_users_own_jax_setting_is_left_alone(env, tmp_path):
    env.pop("FTWS_COMPILE_CACHE", None)
    env["JAX_COMPILATION_CACHE_DIR"] = str(tmp_path / "mine")
    choice = run(env, CHOICE_SCRIPT)
    assert choice["compile_cache"] == str(tmp_path / "mine") and "user" in choice["compile_cache_reason"]


def test_import_creates_nothing_on_disk(env, tmp_path):
    """``import ftws`` only chooses the folder; JAX creates it when it first stores a program."""
    env.pop("FTWS_COMPILE_CACHE", None)
    env["XDG_CACHE_HOME"] = str(tmp_path / "cache")
    (tmp_path / "cache").mkdir()
    env["MPLCONFIGDIR"] = str(tmp_path / "matplotlib")  # matplotlib's own font cache, made by the plot wing
    out = subprocess.run([sys.executable, "-c", CHOICE_SCRIPT], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert str(tmp_path / "cache" / "ftws" / "jax") in out.stdout
    assert list((tmp_path / "cache").iterdir()) == []


def test_a_read_only_cache_home_switches_the_cache_off(env, tmp_path):
    home = tmp_path / "read-only"
    home.mkdir()
    home.chmod(0o500)
    try:
        if os.access(home, os.W_OK):
            pytest.skip("running as a user who can write anywhere (root)")
        env.pop("FTWS_COMPILE_CACHE", None)
        env["XDG_CACHE_HOME"] = str(home)
        choice = run(env, CHOICE_SCRIPT)
        assert choice["compile_cache"] is None and "cannot create" in choice["compile_cache_reason"]
    finally:
        home.chmod(0o700)


def test_ftws_reads_no_private_jax_module():
    """Private JAX modules change without notice between releases; ftws uses the public API only."""
    import pathlib

    import ftws

    package = pathlib.Path(ftws.__file__).parent
    assert [str(p) for p in package.rglob("*.py") if "jax._src" in p.read_text()] == []
