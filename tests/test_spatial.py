"""Spatial arms in the (rho, z) cross-section (Paredis & Khosla 1996): the published FTWS of the 5-DOF arm.

Oracles: the published boundary (Paredis & Khosla: two arcs of the circle of
radius 2 about (rho = 1, z = 0) and the segment rho = 2, |z| <= sqrt(3)); a
numpy Denavit-Hartenberg forward kinematics, solved for targets by
Gauss-Newton / damped Newton from many starts; finite-difference Jacobians.
"""

import numpy as np
import pytest

import ftws

RES, BINS = 36, (40, 80)


def pk_arm(a=0.0, b=0.0):
    return ftws.DH(d=[0, a, -a, b, -b], a=[1] * 5, alpha=np.radians([90, 0, 90, 0, 0]))


@pytest.fixture(scope="module")
def pk():
    return ftws.spatial_ftws(
        ftws.catalog["pk1996-5dof"], resolution=RES, bins=BINS, critical_resolution=12, progress=False, dtype=np.float64
    )


# ------------------------------------------------------------- oracles
def dh_tip(arm, q):
    """End-effector positions (..., 3) of q (..., n), standard DH in numpy."""
    q = np.asarray(q, float)
    pose = np.broadcast_to(np.eye(4), q.shape[:-1] + (4, 4))
    for i in range(q.shape[-1]):
        t, d, a, al = q[..., i], arm.d[i], arm.a[i], arm.alpha[i]
        ct, st, ca, sa = np.cos(t), np.sin(t), np.cos(al), np.sin(al)
        z, o = np.zeros_like(t), np.ones_like(t)
        link = np.stack(
            [
                np.stack([ct, -st * ca, st * sa, a * ct], -1),
                np.stack([st, ct * ca, -ct * sa, a * st], -1),
                np.stack([z, z + sa, z + ca, z + d], -1),
                np.stack([z, z, z, o], -1),
            ],
            -2,
        )
        pose = pose @ link
    return pose[..., :3, 3]


def distance_to_reach(arm, locked, lock, target, starts=300, seed=0):
    """min |tip - target| over the joints other than ``locked`` (held at ``lock``; None: all free), by brute force.

    Best random starts polished by damped Newton on |tip - target|^2 / 2 (finite differences).
    """
    n = len(arm.d)
    free = [j for j in range(n) if j != locked]
    rng = np.random.default_rng(seed)

    def f(x):
        q = np.zeros(x.shape[:-1] + (n,))
        if locked is not None:
            q[..., locked] = lock
        q[..., free] = x
        return 0.5 * np.sum((dh_tip(arm, q) - target) ** 2, -1)

    x = rng.uniform(-np.pi, np.pi, (starts, len(free)))
    x = x[np.argsort(f(x))[:12]]
    # Probe offsets for central-difference gradients and Hessians, all in one batched call.
    eye, h, m = np.eye(len(free)), 1e-4, len(free)
    pairs = [(a, b) for a in range(m) for b in range(m)]
    probes = np.concatenate(
        [h * eye, -h * eye] + [np.stack([h * (eye[a] + s1 * eye[b]) for a, b in pairs]) for s1 in (1, -1)]
    )
    probes = np.concatenate([probes, -probes[2 * m :]])  # +(ei+ej), +(ei-ej), -(ei+ej), -(ei-ej)
    mu = np.full(x.shape[0], 1e-3)
    for _ in range(30):
        values = f(x[:, None, :] + probes[None])
        grad = (values[:, :m] - values[:, m : 2 * m]) / (2 * h)
        pp, pm, mp, mm = (values[:, 2 * m + i * m * m : 2 * m + (i + 1) * m * m] for i in range(4))
        hess = ((pp - pm - mm + mp) / (4 * h * h)).reshape(-1, m, m)
        step = np.linalg.solve(hess + mu[:, None, None] * eye, -grad[..., None])[..., 0]
        better = f(x + step) < f(x)
        x = np.where(better[:, None], x + step, x)
        mu = np.where(better, mu / 3, mu * 4)
    return float(np.sqrt(2 * f(x).min()))


def published_boundary(samples=600):
    """Dense points of the published FTWS boundary in the (rho, z) half-plane."""
    arcs = [np.radians(np.linspace(60, 120, samples)), np.radians(np.linspace(240, 300, samples))]
    pts = [np.stack([1 + 2 * np.cos(t), 2 * np.sin(t)], -1) for t in arcs]
    pts.append(np.stack([np.full(samples, 2.0), np.linspace(-np.sqrt(3), np.sqrt(3), samples)], -1))
    return np.concatenate(pts)


def published_region(rho, z):
    return (rho <= 2) & ((rho - 1) ** 2 + z**2 <= 4)


def distance_to_published_boundary(result):
    rho, z = result.centres
    cells = np.stack(np.meshgrid(rho, z, indexing="ij"), -1).reshape(-1, 2)
    boundary = published_boundary()
    return np.min(np.linalg.norm(cells[:, None] - boundary[None], axis=-1), axis=1).reshape(result.bins)


# --------------------------------------------------- the published FTWS
def check_published_boundary(result):
    rho, z = result.centres
    expected = published_region(*np.meshgrid(rho, z, indexing="ij"))
    wrong = result.ftws != expected
    # Every misclassified cell is within the grid's resolution (dilation + 1 cells, with the
    # cell's half diagonal) of the published boundary, and none of the region is lost.
    assert distance_to_published_boundary(result)[wrong].max() <= 2.0 * np.hypot(*result.cell)
    assert not (expected & ~result.ftws & (distance_to_published_boundary(result) > np.hypot(*result.cell))).any()
    assert expected.sum() > 100  # the region spans many cells: the comparison means something


def test_published_ftws_boundary(pk):
    check_published_boundary(pk)
    # Which failure draws which part: joint 1 the segment rho = 2, the others the circle.
    rho, z = pk.centres
    at = lambda r, zz: (int(np.searchsorted(pk.rho_edges, r) - 1), int(np.searchsorted(pk.z_edges, zz) - 1))
    i, j = at(2.6, 0.0)  # inside the circle, beyond rho = 2
    assert pk.reachable[i, j] and not pk.tolerant[0, i, j] and pk.tolerant[1:, i, j].all()
    i, j = at(0.5, 2.4)  # outside the circle, rho < 2
    assert pk.reachable[i, j] and pk.tolerant[0, i, j] and not pk.ftws[i, j]


@pytest.mark.parametrize("a, b", [(0.5, 0.3), (-0.8, 1.2)])
def test_offsets_a_b_do_not_change_the_arm(a, b):
    """d = a, -a (and b, -b) lie on parallel axes and cancel: numpy FK is identical to a = b = 0."""
    q = np.random.default_rng(1).uniform(-np.pi, np.pi, (200, 5))
    np.testing.assert_allclose(dh_tip(pk_arm(a, b), q), dh_tip(pk_arm(), q), atol=1e-12)
    np.testing.assert_allclose(np.asarray(ftws.position(pk_arm(a, b), q)), dh_tip(pk_arm(), q), atol=1e-12)


def test_published_boundary_with_other_offsets():
    """Computed afresh with (a, b) = (0.5, 0.3) (another reach bound, so other cells): the same boundary."""
    result = ftws.spatial_ftws(
        pk_arm(0.5, 0.3), resolution=RES, bins=BINS, critical=False, progress=False, dtype=np.float64
    )
    assert result.rho_edges[-1] > 5.0  # really other cells
    check_published_boundary(result)


# --------------------------------------------------------- brute force
def test_reachable_cells_hold_numpy_positions(pk):
    """Random configurations land in (or next to) cells marked reachable; the reach is the stretched arm."""
    arm = pk_arm()
    p = dh_tip(arm, np.random.default_rng(2).uniform(-np.pi, np.pi, (3000, 5)))
    rho, z = np.hypot(p[:, 0], p[:, 1]), p[:, 2]
    i = np.clip(np.searchsorted(pk.rho_edges, rho) - 1, 0, pk.bins[0] - 1)
    j = np.clip(np.searchsorted(pk.z_edges, z) - 1, 0, pk.bins[1] - 1)
    near = np.zeros_like(pk.reachable)
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            near |= np.roll(np.roll(pk.reachable, di, 0), dj, 1)
    assert near[i, j].all()
    assert pk.reachable[-1].any()  # rho = 5 at z = 0: every link along x
    assert not pk.reachable[:, :7].any() and not pk.reachable[:, -6:].any()  # |z| <= 4 (+ a dilated cell)


def test_ftws_points_are_reached_under_any_lock(pk):
    arm, rng = pk_arm(), np.random.default_rng(5)
    for rho, z in ((1.0, 0.5), (1.8, -1.2), (0.3, 1.4)):
        phi = rng.uniform(-np.pi, np.pi)
        target = np.array([rho * np.cos(phi), rho * np.sin(phi), z])
        i, j = np.searchsorted(pk.rho_edges, rho) - 1, np.searchsorted(pk.z_edges, z) - 1
        assert pk.ftws[i, j]
        for _ in range(3):
            joint = int(rng.integers(5))
            assert distance_to_reach(arm, joint, rng.uniform(-np.pi, np.pi), target) < 1e-7


@pytest.mark.parametrize("rho, z, joint", [(2.6, 0.0, 0), (0.5, 2.4, 2)])
def test_points_off_the_ftws_are_lost_under_some_lock(pk, rho, z, joint):
    """Reachable by the intact arm, but some lock of ``joint`` leaves the point out of reach."""
    arm = pk_arm()
    target = np.array([rho, 0.0, z])
    assert distance_to_reach(arm, None, None, target) < 1e-7  # the intact arm reaches it
    worst = max(distance_to_reach(arm, joint, lock, target) for lock in np.linspace(-np.pi, np.pi, 12, endpoint=False))
    assert worst > 0.05


# ------------------------------------------------------- critical curves
def test_critical_points_are_singular():
    """(rho, z) points of the critical curves: the numpy finite-difference Jacobian loses rank there."""
    image = ftws.singular_image(pk_arm(), resolution=12, bins=BINS, progress=False, dtype=np.float64)
    arm = pk_arm()
    for q in image.q[np.random.default_rng(0).choice(image.q.shape[0], 20, replace=False)]:
        jac = np.stack([(dh_tip(arm, q + 1e-6 * e) - dh_tip(arm, q - 1e-6 * e)) / 2e-6 for e in np.eye(5)], -1)
        s = np.linalg.svd(jac, compute_uv=False)
        assert s[-1] < 1e-6 * s[0]


def test_published_boundary_lies_on_critical_curves(pk):
    """Every FTWS boundary is a critical value: the published arcs and segment are covered by the image."""
    boundary = published_boundary(40)
    nearest = np.min(np.linalg.norm(boundary[:, None] - pk.critical[None], axis=-1), axis=1)
    assert nearest.max() < np.hypot(*pk.cell)


# --------------------------------------------------------------- errors
@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"failures": 2}, ValueError, "single-failure"),
        ({"bins": (10,)}, ValueError, "bins"),
        ({"resolution": 1}, ValueError, "resolution"),
        ({"dilation": -1}, ValueError, "dilation"),
    ],
)
def test_bad_input(kwargs, error, match):
    with pytest.raises(error, match=match):
        ftws.spatial_ftws(pk_arm(), **kwargs, progress=False)


def test_planar_and_prismatic_base_are_refused():
    with pytest.raises(TypeError, match="locked_joint_ftws"):
        ftws.spatial_ftws(ftws.Planar([1, 1, 1, 1]))
    arm = ftws.DH(
        d=[0, 0, 0, 0, 0],
        a=[1] * 5,
        alpha=[0] * 5,
        prismatic=(True, False, False, False, False),
        prismatic_range=(0.0, 1.0),
    )
    with pytest.raises(ValueError, match="revolute first joint"):
        ftws.spatial_ftws(arm)


# ------------------------------------------------------------ files, plot
def test_save_load_round_trip(pk, tmp_path):
    path = ftws.save(pk, tmp_path / "pk.h5")
    loaded = ftws.load(path)
    assert isinstance(loaded, ftws.SpatialFTWS) and loaded.grid == pk.grid and loaded.name == "pk1996-5dof"
    for name in ("rho_edges", "z_edges", "reachable", "tolerant", "ftws", "critical"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(pk, name))
    assert loaded.volume_fraction == pytest.approx(pk.volume_fraction)


def test_volume_is_the_solid_of_revolution(pk):
    """volume() of the published cross-section's cells against the solid's volume by fine quadrature."""
    import dataclasses

    rho_f = np.linspace(0, 2, 2001)[:, None]
    z_f = np.linspace(-2, 2, 4001)[None, :]
    exact = np.sum(2 * np.pi * rho_f * published_region(rho_f, z_f)) * 1e-3 * 1e-3
    rho, z = pk.centres
    cells = dataclasses.replace(pk, ftws=published_region(*np.meshgrid(rho, z, indexing="ij")))
    assert cells.volume() == pytest.approx(exact, rel=0.03)  # cells whose centre is inside
    assert pk.volume() >= 0.97 * exact  # the FTWS found holds the published one


def test_plot_cross_section(pk):
    fig = ftws.plot_spatial_ftws(pk)
    ax = fig.axes[0]
    assert ax.images and ax.images[0].get_array().shape == pk.bins[::-1]
    assert any(line.get_xydata().shape[0] == pk.critical.shape[0] for line in ax.lines)


# ---------------------------------------------------------- joint limits
LIMITS_4 = [None, (-2.8, 2.8), (-1.0, 1.0), (-1.0, 1.0)]


def vertical_3r(limits=None):
    """Joint 1 about the base z axis, then a planar 3R (unit links) in the vertical plane it turns."""
    return ftws.DH(d=[0, 0, 0, 0], a=[0, 1, 1, 1], alpha=np.radians([90, 0, 0, 0]), limits=limits)


def brute_force_tolerant(limits, bins, locks=200, dense=300):
    """Per joint 2..4, the (rho, z) cells reached with it locked at every one of ``locks`` values in its range.

    The arm in its vertical plane is a planar 3R (x, z) = sum exp(i phi_j) with rho = |x|; the other
    two joints run over ``dense`` values each within their limits.  No dilation, no chords.
    """
    reach = 3.0
    out = []
    for j in (1, 2, 3):
        # On a (locks, dense, dense) grid, the lock values on the first axis: e^{i theta} per joint on its axis.
        order = [j] + [i for i in (1, 2, 3) if i != j]
        u = [None] * 4
        for axis, i in enumerate(order):
            shape = [1, 1, 1]
            shape[axis] = -1
            u[i] = np.exp(1j * np.linspace(*limits[i], locks if i == j else dense)).reshape(shape)
        # sum_j e^{i (theta_2 + .. + theta_j)} = u_2 (1 + u_3 (1 + u_4)): products, not 54 M complex exponentials.
        tip = (u[1] * (1 + u[2] * (1 + u[3]))).reshape(locks, -1)
        ir = np.clip((np.abs(tip.real) / reach * bins[0]).astype(int), 0, bins[0] - 1)
        iz = np.clip(((tip.imag + reach) / (2 * reach) * bins[1]).astype(int), 0, bins[1] - 1)
        cells = np.zeros((locks,) + bins, bool)
        cells[np.arange(locks)[:, None], ir, iz] = True
        out.append(cells.all(axis=0))
    return np.asarray(out)


def test_vertical_3r_is_a_planar_arm_in_its_plane():
    arm = vertical_3r()
    q = np.random.default_rng(2).uniform(-np.pi, np.pi, (20, 4))
    q[:, 0] = 0.0
    planar = np.exp(1j * np.cumsum(q[:, 1:], axis=-1)).sum(-1)
    np.testing.assert_allclose(dh_tip(arm, q), np.stack([planar.real, 0 * planar.real, planar.imag], -1), atol=1e-12)


def test_limited_cross_section_matches_brute_force():
    bins = (30, 60)
    limited = ftws.spatial_ftws(
        vertical_3r(LIMITS_4), resolution=48, bins=bins, critical=False, progress=False, dtype=np.float64
    )
    # Every joint locks inside its range: the grid (and lock values) run over the limits, ends included.
    assert limited.grid.lower == tuple(lo for lo, _ in LIMITS_4[1:])
    assert limited.grid.upper == tuple(hi for _, hi in LIMITS_4[1:])
    assert limited.robot.limits == tuple(LIMITS_4)
    exact = brute_force_tolerant(LIMITS_4, bins)
    assert exact[0].sum() == 0 and exact[1:].sum(axis=(1, 2)).min() > 100  # joint 2 locked loses all
    for row, want in zip(limited.tolerant[1:], exact):
        missed = want & ~row  # brute-force cells the map lost
        extra = row & ~ftws.maps.spatial.dilate2(want, limited.dilation + 1)  # map cells far from any
        assert missed.sum() <= 0.02 * want.sum(), missed.sum()
        assert extra.sum() <= 0.02 * want.sum() + 4, extra.sum()
    free = ftws.spatial_ftws(vertical_3r(), resolution=48, bins=bins, critical=False, progress=False, dtype=np.float64)
    assert (free.tolerant[1:] & ~limited.tolerant[1:]).sum() > 100  # the limits matter


def test_a_limited_first_joint_is_refused_by_spatial_ftws():
    with pytest.raises(ValueError, match=r"joint 1 limited to \[-1, 1\] rad"):
        ftws.spatial_ftws(vertical_3r([(-1.0, 1.0), None, None, None]), progress=False)


# ------------------------------------------------------ the streamed cell sets
def numpy_occupancy(arm, grid, bins, phi_bins):
    """The three cell sets of the grid pass by brute force: every grid point, its chords to the next
    grid point along the last and the previous gridded joint (the first again after the last of a
    full turn, the point itself at the end of a closed range), numpy DH tips, boolean marks."""
    reach, samples = arm.reach(), ftws.maps.spatial.CHORD_SAMPLES
    digits = np.stack(np.meshgrid(*[np.arange(r) for r in grid.resolution], indexing="ij"), -1).reshape(
        -1, len(grid.joints)
    )

    def tips(d):
        q = np.tile(np.asarray(grid.fixed), (d.shape[0], 1))
        q[:, list(grid.joints)] = np.asarray(grid.lower) + d * np.asarray(grid.step)
        return dh_tip(arm, q)

    def chord(axis):
        after = digits.copy()
        r = grid.resolution[axis]
        after[:, axis] = (after[:, axis] + 1) % r if grid.periodic[axis] else np.minimum(after[:, axis] + 1, r - 1)
        p, other = tips(digits), tips(after)
        return p[:, None] + (np.arange(samples) / samples)[None, :, None] * (other - p)[:, None]  # (N, S, 3)

    def cell(x, lo, hi, b):
        return np.clip(np.floor((x - lo) * (b / (hi - lo))).astype(int), 0, b - 1)

    def cells(points):
        return cell(np.hypot(points[..., 0], points[..., 1]), 0, reach, bins[0]), cell(
            points[..., 2], -reach, reach, bins[1]
        )

    own, previous = chord(-1), chord(-2) if len(grid.joints) > 1 else None
    i, k = cells(own)
    reachable = np.zeros(bins, bool)
    reachable[i, k] = True
    base = np.zeros((bins[0], phi_bins, bins[1]), bool)
    # phi's cell as floor(phi / w) from the middle: floor((phi + pi) / w) would round points just
    # below phi = 0 (tips a rounding error off the plane y = 0) up into the cell above.
    phi = np.arctan2(own[..., 1], own[..., 0])
    base[i, np.clip(np.floor(phi * (phi_bins / (2 * np.pi))).astype(int) + phi_bins // 2, 0, phi_bins - 1), k] = True
    locked = np.zeros((len(grid.joints), max(grid.resolution)) + bins, bool)
    for j in range(len(grid.joints)):
        ij, kj = cells(previous) if j == len(grid.joints) - 1 else (i, k)
        locked[j, digits[:, j, None], ij, kj] = True
    return reachable, base, locked


@pytest.mark.parametrize(
    "arm, resolution, chunk_sizes, phi_matters",
    [
        # A full turn per joint; chunks of no whole line, of whole lines of the last joint, the whole grid.
        (pk_arm(), 5, (3, 10, 625), True),
        # Closed ranges (the last grid point's chord is the point itself); the arm lies in the plane
        # y = 0, where phi is rounding noise, so its (rho, phi, z) cells are not compared.
        (vertical_3r(LIMITS_4), 4, (3, 16), False),
    ],
)
def test_cell_sets_match_numpy_chords_in_every_chunk_layout(arm, resolution, chunk_sizes, phi_matters):
    """The block kernel's neighbours (shifted tips within a block, the kinematics again across rows and
    blocks) give the brute force's cell sets exactly, whatever the chunk layout (float64)."""
    grid = ftws.joint_grid(arm, resolution)
    # Cell edges at no integer (nor z = 0): the grid folds links back (angle -pi) onto integer radii and heights.
    bins, phi_bins = (19, 41), 16
    want = numpy_occupancy(arm, grid, bins, phi_bins)
    assert want[0].sum() > 50 and want[2].sum() > 200
    for chunk_size in chunk_sizes:
        got = ftws.maps.spatial.occupancy(arm, grid, bins, phi_bins, np.float64, chunk_size, False)[:3]
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[2], want[2])
        if phi_matters:
            np.testing.assert_array_equal(got[1], want[1])
