"""Stage times: every result says how long its grid pass and its refinement took, and how much compiling.

The compile seconds come from JAX's own compile events; they are checked against the trace counts (no
trace, no compile) and against the wall time that contains them.
"""

import time

import jax
import jax.numpy as jnp
import numpy as np

import ftws
from ftws.cli.main import main
from ftws.kernel import measures, stages


def test_a_stage_counts_the_compiles_inside_it_and_nothing_else():
    times: dict = {}
    with stages.timed("outer", times):
        with stages.timed("inner", times):
            fresh = jax.jit(lambda x: jnp.sin(x) * 3.0 + jnp.cos(x[::-1]))
            fresh(np.arange(7.0)).block_until_ready()
        time.sleep(0.05)  # no compile
    assert 0 < times["inner_compile_time_s"] <= times["inner_wall_time_s"]
    assert times["inner_compile_time_s"] <= times["outer_compile_time_s"] <= times["outer_wall_time_s"]
    assert times["outer_wall_time_s"] >= times["inner_wall_time_s"] + 0.05
    idle: dict = {}
    with stages.timed("idle", idle):
        fresh(np.arange(7.0)).block_until_ready()  # compiled already: no compile event
    assert idle["idle_compile_time_s"] == 0.0


def test_a_refined_curve_records_both_stages_and_a_warm_one_compiles_nothing():
    arm = ftws.Planar([1.0, 0.8, 0.6], name="stages")
    kw = dict(resolution=6, bins=3, dtype=np.float64, refine=True, progress=False)
    first = ftws.max_k_curve(arm, **kw).metadata
    for stage in ("grid", "refine"):
        wall, cpu, compile_s = (first[f"{stage}_{x}_time_s"] for x in ("wall", "cpu", "compile"))
        assert 0 <= compile_s <= wall and cpu >= 0
    assert first["wall_time_s"] >= first["grid_wall_time_s"] + first["refine_wall_time_s"]
    with measures.counting() as traces:
        # Other link lengths and another name: the same structure.
        again = ftws.max_k_curve(ftws.Planar([0.7, 1.1, 0.4], name="other"), **kw).metadata
    assert not traces  # the same structure: nothing traced, so nothing compiled
    assert again["grid_compile_time_s"] == 0.0 and again["refine_compile_time_s"] == 0.0


def test_the_cli_says_it_compiles_and_prints_each_stage(tmp_path, capsys):
    out = tmp_path / "curve.h5"
    robot = "planar:1,0.9,0.7,0.5"  # a structure no other test here compiles at this grid
    assert main(["curve", robot, "-r", "5", "-b", "3", "--dtype", "float64", "--no-plot", "-o", str(out)]) == 0
    captured = capsys.readouterr()
    assert "compiling the grid step" in captured.err and "refine:" in captured.err
    line = next(x for x in captured.out.splitlines() if x.strip().startswith("stages:"))
    assert "grid pass" in line and "refinement" in line and "compiling" in line
