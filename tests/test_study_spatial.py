"""The spatial design study's pieces: the orderings, the bound from turning about joint 1, r*."""

import math

import numpy as np
import pytest

import ftws
from ftws.designs.screws import BG2014_JACOBIAN_8DOF
from ftws.study.spatial import circle_bound, holds_up_to, orderings, with_samples


def test_orderings_are_all_permutations_when_few_else_a_distinct_sample_after_the_identity():
    every = orderings(4, sample=30)
    assert len(every) == math.factorial(4) and len(set(every)) == 24 and every[0] == (0, 1, 2, 3)
    drawn = orderings(8, sample=7, seed=3)
    assert len(drawn) == 8 and len(set(drawn)) == 8 and drawn[0] == tuple(range(8))
    assert all(sorted(p) == list(range(8)) for p in drawn)
    assert orderings(8, sample=7, seed=3) == drawn  # the seed fixes the sample


def test_every_ordering_keeps_k_at_the_design_configuration():
    """Column orderings keep the local measures: each arm has K_1 = K_opt at its own design configuration."""
    for ordering in orderings(8, sample=2, seed=0):
        design = ftws.arm_from_jacobian(BG2014_JACOBIAN_8DOF[:, list(ordering)])
        jac = np.asarray(ftws.jacobian(design.robot, design.design_q))
        sigma = min(np.linalg.svd(np.delete(jac, i, axis=1), compute_uv=False)[-1] for i in range(8))
        assert sigma == pytest.approx(math.sqrt(2 / 3), abs=1e-3)  # the published matrix has 4 decimals


def test_circle_bound_matches_turning_the_tip_about_the_base_axis():
    """Brute force: turn each tip about z in fine steps and bin its distances from p0."""
    robot = ftws.catalog["pk1996-5dof"].robot
    rng = np.random.default_rng(0)
    q = rng.uniform(-np.pi, np.pi, (40, 5))
    k = rng.uniform(0, 1, 40)
    p0 = np.array([1.2, -0.4, 0.3])
    edges = np.linspace(0, 8, 33)
    bound = circle_bound(robot, q, k, p0, edges)
    tip = np.asarray(ftws.position(robot, q))
    angles = np.linspace(-np.pi, np.pi, 20001)
    rho, z = np.hypot(tip[:, 0], tip[:, 1]), tip[:, 2]
    turned = np.stack(
        [rho[:, None] * np.cos(angles), rho[:, None] * np.sin(angles), np.repeat(z[:, None], angles.size, 1)], -1
    )
    r = np.linalg.norm(turned - p0, axis=-1)  # (40, A)
    expected = np.full(32, np.nan)
    for b in range(32):
        inside = (r >= edges[b]) & (r <= edges[b + 1])
        hit = inside.any(axis=1)
        if hit.any():
            expected[b] = k[hit].max()
    # A bin touched only at an edge can be missed by the sampled angles: compare where the sampling saw it.
    seen = np.isfinite(expected)
    np.testing.assert_allclose(bound[seen], expected[seen])
    assert np.isfinite(bound).sum() >= seen.sum()


def test_holds_up_to_is_the_edge_of_the_first_run_above_the_threshold():
    edges = np.arange(6.0)
    assert holds_up_to(edges, np.array([0.9, 0.95, 0.8, 0.9, 0.9]), 0.85) == 2.0
    assert holds_up_to(edges, np.array([0.5, 0.95, 0.9, 0.9, 0.9]), 0.85) == 0.0
    assert holds_up_to(edges, np.array([0.9, np.nan, 0.9, 0.9, 0.9]), 0.85) == 1.0
    assert holds_up_to(edges, np.full(5, 0.9), 0.85) == 5.0


def test_samples_about_q0_only_raise_cells_and_each_raised_cell_holds_its_configuration():
    """Each raised cell's K is K_1 of its stored configuration (ftws.fault_tolerance), whose tip lies in the cell."""
    robot = ftws.catalog["pk1996-5dof"].robot
    cells = (6, 12)
    reach = robot.reach()
    start = np.full(cells, 0.05)
    start[0, 0] = np.nan
    section = ftws.MaxKMap(
        robot=robot, failures=1, rho_edges=np.linspace(0, reach, cells[0] + 1),
        z_edges=np.linspace(-reach, reach, cells[1] + 1),
        max_k=start.copy(), argmax_q=np.full(cells + (5,), np.nan), sigmas=np.full(cells + (5,), np.nan),
        sigma_min=np.full(cells, np.nan), grid=None, dtype="float64",
    )  # fmt: skip
    q0 = np.array([0.0, 0.7, -0.4, 1.1, 0.3])
    out = with_samples(section, robot, q0, 400, seed=1)
    finite = np.isfinite(start)
    assert np.all(out.max_k[finite] >= start[finite])
    raised = np.isfinite(out.max_k) & ~(out.max_k == start)
    assert raised.sum() > 3
    q = out.argmax_q[raised]
    np.testing.assert_allclose(
        np.asarray(ftws.fault_tolerance(robot, q, 1, dtype=np.float64)), out.max_k[raised], rtol=1e-12
    )
    tip = np.asarray(ftws.position(robot, q))
    i = np.searchsorted(section.rho_edges, np.hypot(tip[:, 0], tip[:, 1])) - 1
    j = np.searchsorted(section.z_edges, tip[:, 2]) - 1
    assert np.array_equal(np.argwhere(raised), np.stack([i, j], axis=1))  # both in row-major cell order
