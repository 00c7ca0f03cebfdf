"""The locked-joint FTWS of planar arms (Paredis & Khosla 1996), against independent computations.

Oracles: the known results of Paredis & Khosla; an interval analysis of the
rigid segments' length ranges written here in numpy (no lock grid); and brute
force: forward kinematics in numpy, solved for the target by Gauss-Newton
from many starts, for sampled failures and lock angles.
"""

import itertools

import numpy as np
import pytest
from scipy.spatial import cKDTree

import ftws
from ftws.results.summaries import locked_summary

# Small grids shared by the tests: one compiled shape per (n, k).
LOCKS = {1: 240, 2: 48}
RADII = 256


def ftws_of(lengths, k, **kw):
    kw = {"lock_resolution": LOCKS[k], "radii": RADII, "progress": False, "dtype": np.float64} | kw
    return ftws.locked_joint_ftws(ftws.Planar(lengths), k, **kw)


# ------------------------------------------------------------- oracles
def segment_range(a, links):
    """[min, max] of |sum a_i e^(i psi_i)| over all angles: the polygon inequality."""
    if not links:
        return 0.0, 0.0
    total = a[links].sum()
    return max(0.0, 2 * a[links].max() - total), total


def exact_ftws(lengths, k):
    """Interval analysis: each rigid segment's length ranges over [l_s, u_s] independently.

    Free joint 1: the reduced arm reaches [max rho_min, min rho_max]; joint 1
    locked too: r + L_0 <= rho_max and |r - L_0| >= rho_min for every lock.
    """
    a = np.asarray(lengths, float)
    n = a.size
    pieces = [(0.0, a.sum())]
    for failed in itertools.combinations(range(n), k):
        free = [j for j in range(n) if j not in failed]
        l0, u0 = segment_range(a, list(range(free[0])))
        segments = [
            segment_range(a, list(range(f, free[i + 1] if i + 1 < len(free) else n))) for i, f in enumerate(free)
        ]
        low_sum = sum(lo for lo, _ in segments)
        hi = low_sum - u0
        pieces = [(max(p, 0.0), min(q, hi)) for p, q in pieces if max(p, 0.0) <= min(q, hi)]
        hole = max(0.0, max(u - (low_sum - lo) for lo, u in segments))
        if hole > 0:  # the open interval (l0 - hole, u0 + hole) is out
            cut = []
            for p, q in pieces:
                if q <= l0 - hole or p >= u0 + hole:
                    cut.append((p, q))
                    continue
                if p <= l0 - hole:
                    cut.append((p, l0 - hole))
                if q >= u0 + hole:
                    cut.append((u0 + hole, q))
            pieces = cut
    return np.asarray(pieces, dtype=float).reshape(-1, 2)


def all_signed_sums(lengths):
    a = np.asarray(lengths, float)
    signs = np.array(list(itertools.product((1.0, -1.0), repeat=a.size)))
    return np.unique(np.abs(signs @ a))


def tip(lengths, theta):
    """End effector of a planar arm, theta (..., n) relative angles."""
    phi = np.cumsum(theta, axis=-1)
    return np.stack([np.sum(lengths * np.cos(phi), -1), np.sum(lengths * np.sin(phi), -1)], -1)


def closest_reach(lengths, failed, locks, target, starts=400, seed=0):
    """Smallest |tip - target| of the arm with joints ``failed`` locked at ``locks``, by brute force.

    Random starts over the free joints; the best 20 polished together by
    damped Newton on f = |tip - target|^2 / 2 with finite-difference
    derivatives (Newton, not Gauss-Newton: the closest configuration of an
    unreachable target is singular, stretched or folded, where Gauss-Newton
    crawls).
    """
    a = np.asarray(lengths, float)
    n = a.size
    free = [j for j in range(n) if j not in failed]
    rng = np.random.default_rng(seed)

    def f(x):
        theta = np.zeros(x.shape[:-1] + (n,))
        theta[..., list(failed)] = locks
        theta[..., free] = x
        return 0.5 * np.sum((tip(a, theta) - target) ** 2, axis=-1)

    x = rng.uniform(-np.pi, np.pi, (starts, len(free)))
    x = x[np.argsort(f(x))[:20]]
    eye, h = np.eye(len(free)), 1e-4
    mu = np.full(x.shape[0], 1e-3)
    for _ in range(60):
        grad = np.stack([(f(x + h * e) - f(x - h * e)) / (2 * h) for e in eye], axis=-1)
        hess = np.stack(
            [
                np.stack(
                    [
                        (f(x + h * (ei + ej)) - f(x + h * (ei - ej)) - f(x - h * (ei - ej)) + f(x - h * (ei + ej)))
                        / (4 * h * h)
                        for ej in eye
                    ],
                    -1,
                )
                for ei in eye
            ],
            -2,
        )
        step = np.linalg.solve(hess + mu[:, None, None] * eye, -grad[..., None])[..., 0]
        better = f(x + step) < f(x)
        x = np.where(better[:, None], x + step, x)
        mu = np.where(better, mu / 3, mu * 4)
    return float(np.sqrt(2 * f(x).min()))


# ------------------------------------------------------ known results
@pytest.mark.parametrize(
    "lengths, k, expected",
    [
        ((1, 1, 1, 1), 1, [(0.0, 2.0)]),  # 2k + 2 equal links: the disk of radius 2l
        ((0.7,) * 4, 1, [(0.0, 1.4)]),
        ((1, 1, 1), 1, [(1.0, 1.0)]),  # 2k + 1: no area (a single circle)
        ((1,) * 6, 2, [(0.0, 2.0)]),
        ((1,) * 5, 2, [(1.0, 1.0)]),
    ],
)
def test_known_results(lengths, k, expected):
    result = ftws_of(lengths, k)
    np.testing.assert_allclose(result.annuli, np.asarray(expected), atol=1e-6, rtol=0)
    assert result.has_area == any(lo < hi for lo, hi in expected)
    assert result.snapped.all()
    # The area fraction of a disk of radius 2l in the reach disk of radius n l.
    lo, hi = expected[0]
    assert result.area_fraction == pytest.approx((hi**2 - lo**2) / sum(lengths) ** 2, abs=1e-12)


# ------------------------------------------- against interval analysis
def random_arms(count, seed):
    rng = np.random.default_rng(seed)
    arms = []
    for _ in range(count):
        n = int(rng.integers(4, 7))
        k = int(rng.integers(1, 3))
        lengths = rng.uniform(0.4, 1.0, n).round(3)
        arms.append((tuple(lengths.tolist()), k))
    return arms


@pytest.mark.parametrize(
    "lengths, k",
    random_arms(10, seed=7)
    + [
        ((0.292, 0.783, 0.942, 0.974, 0.212, 0.891), 2),  # an outer boundary at a closure value
        ((0.65, 0.407, 0.393, 0.91, 0.381, 0.3), 2),  # two annuli
        ((3.0, 5.5, 4.5, 0.3), 1),  # joint 1 locked leaves two intervals
    ],
)
def test_matches_interval_analysis(lengths, k):
    result = ftws_of(lengths, k)
    expected = exact_ftws(lengths, k)
    assert result.annuli.shape == expected.shape, (result.annuli, expected)
    np.testing.assert_allclose(result.annuli, expected, atol=1e-9, rtol=0)
    # The grid's FTWS contains the exact one (a minimum over fewer locks is larger).
    step = sum(lengths) / (RADII - 1)
    assert np.all(result.raw_annuli[:, 0] <= result.annuli[:, 0] + step)
    assert np.all(result.raw_annuli[:, 1] >= result.annuli[:, 1] - step)


def test_random_arms_include_nonempty_workspaces():
    """The random arms above are not all trivial (an empty FTWS would make the comparison weak)."""
    nonempty = [exact_ftws(lengths, k).size > 0 for lengths, k in random_arms(10, seed=7)]
    assert sum(nonempty) >= 3


# ----------------------------------------------- boundaries are critical
@pytest.mark.parametrize(
    "lengths",
    [
        tuple(np.random.default_rng(s).uniform(0.3, 1.0, n).round(4).tolist())
        for s, n in ((1, 4), (2, 5), (3, 5), (4, 6), (5, 6), (6, 4))
    ],
)
def test_single_failure_boundaries_are_critical_values(lengths):
    """k = 1: every boundary the grid finds, before snapping, is within its error of a |+-a_1 +- ... +- a_n|."""
    result = ftws_of(lengths, 1)
    critical = all_signed_sums(lengths)
    step = sum(lengths) / (RADII - 1)
    for (lo, hi), (raw_lo, raw_hi), kinds in zip(result.annuli, result.raw_annuli, result.boundary_kind):
        for value, raw, kind in ((lo, raw_lo, kinds[0]), (hi, raw_hi, kinds[1])):
            if kind == "centre":
                assert value == 0
                continue
            assert kind == "critical"
            assert np.min(np.abs(critical - raw)) <= step
            assert np.min(np.abs(critical - value)) <= 1e-12


def test_closure_boundary_is_not_a_critical_value():
    """k = 2: a closing run of three links gives a boundary off the critical circles."""
    lengths = (0.292, 0.783, 0.942, 0.974, 0.212, 0.891)
    result = ftws_of(lengths, 2)
    outer = result.annuli[-1, 1]
    assert outer == pytest.approx(0.292 + 0.212 + 0.891, abs=1e-12)
    assert result.boundary_kind[-1, 1] == "closure"
    assert np.min(np.abs(all_signed_sums(lengths) - outer)) > 0.05
    # Brute force: with joints 3, 4 locked so that links 2-4 close into a triangle, the arm's
    # reach is the other three links, so a point just beyond the boundary is out of reach.
    a, b, c = 0.783, 0.942, 0.974
    gamma = np.arccos((a * a + b * b - c * c) / (2 * a * b))  # the angle at the joint between a and b
    beta = np.arccos((b * b + c * c - a * a) / (2 * b * c))
    locks = np.array([np.pi - gamma, np.pi - beta])
    assert closest_reach(lengths, (2, 3), locks, np.array([outer + 0.02, 0.0])) > 0.015


# ---------------------------------------------------- brute-force reach
@pytest.mark.parametrize("lengths, k", [((1.0, 0.9, 0.8, 0.7), 1), ((0.598, 0.623, 0.829, 0.532, 0.788, 0.769), 2)])
def test_brute_force_reachability(lengths, k):
    """FTWS points are reached under sampled failures and locks; points off it are not, under the binding lock."""
    result = ftws_of(lengths, k)
    assert result.has_area
    rng = np.random.default_rng(3)
    sets = ftws.failure_sets(len(lengths), k)
    lo, hi = result.annuli[0]
    for r in rng.uniform(lo + 0.05 * (hi - lo), hi - 0.05 * (hi - lo), 3):
        target = r * np.array([np.cos(1.0), np.sin(1.0)])
        for _ in range(3):
            failed = sets[rng.integers(len(sets))]
            locks = rng.uniform(-np.pi, np.pi, k)
            assert closest_reach(lengths, failed, locks, target) < 1e-8
    # Just outside: the failure set and lock the grid found binding leave the point out of reach.
    g = result.margin.min(axis=0)
    for r in (hi + 0.05, max(lo - 0.05, 0.0)):
        if not (0 < r < result.reach) or result.contains(r):
            continue
        i = int(np.argmin(np.abs(result.radii - r)))
        c = int(np.argmin(result.margin[:, i]))
        assert g[i] < 0
        target = result.radii[i] * np.array([1.0, 0.0])
        locks = result.binding_locks[c, i]
        if 0 in sets[c]:
            # Joint 1 locked too: the margin is over every turn of the base, and the worst turn
            # points the segment fixed to the base along the target or against it.
            free = [j for j in range(len(lengths)) if j not in sets[c]]
            theta = np.zeros(len(lengths))
            theta[list(sets[c])] = locks
            base = tip(np.asarray(lengths)[: free[0]], theta[: free[0]])
            turns = [
                locks - np.array([np.arctan2(base[1], base[0]) + shift] + [0.0] * (k - 1)) for shift in (0.0, np.pi)
            ]
            gap = max(closest_reach(lengths, sets[c], t, target) for t in turns)
        else:
            gap = closest_reach(lengths, sets[c], locks, target)
        # The distance of the target from the reduced arm's reach is minus the margin.
        assert gap == pytest.approx(-g[i], abs=1e-6)


# ------------------------------------- the envelope against brute force
def brute_force_margins(lengths, k, lock_resolution, radii):
    """The margin min over locks of min(rho_max - L_0 - r, |r - L_0| - rho_min) (C, R), per lock and radius.

    The definition written out in numpy: every failure set, every lock of the grid, every radius,
    the reduced arm's segments from its links' directions (complex exponentials of the cumulative
    angles), no envelope.  Also returns a function giving the margins (C, R) at given locks (C, R, k).
    """
    a = np.asarray(lengths, dtype=np.float64)
    n = a.size
    sets = ftws.failure_sets(n, k)
    angles = -np.pi + 2 * np.pi * np.arange(lock_resolution) / lock_resolution
    grid = np.stack(np.meshgrid(*[angles] * k, indexing="ij"), axis=-1).reshape(-1, k)  # (L, k)

    def terms(failed, locks):  # locks (..., k) -> L_0, rho_max, rho_min (...)
        theta = np.zeros(locks.shape[:-1] + (n,))
        theta[..., list(failed)] = locks
        links = a * np.exp(1j * np.cumsum(theta, axis=-1))
        free = [j for j in range(n) if j not in failed]
        bounds = free + [n]
        base = np.abs(links[..., : free[0]].sum(axis=-1))
        moving = np.stack([np.abs(links[..., lo:hi].sum(axis=-1)) for lo, hi in zip(bounds[:-1], bounds[1:])], -1)
        rho_max = moving.sum(axis=-1)
        return base, rho_max, np.maximum(0.0, 2 * moving.max(axis=-1) - rho_max)

    def margins(failed, locks, r):
        base, rho_max, rho_min = terms(failed, locks)
        return np.minimum(rho_max - base - r, np.abs(r - base) - rho_min)

    brute = np.stack([margins(f, grid[:, None, :], radii[None, :]).min(axis=0) for f in sets])
    at_locks = lambda locks: np.stack([margins(f, locks[c], radii) for c, f in enumerate(sets)])  # noqa: E731
    return brute, at_locks


@pytest.mark.parametrize("lengths, k", random_arms(4, seed=11) + [((0.65, 0.407, 0.393, 0.91, 0.381, 0.3), 2)])
def test_envelope_matches_brute_force_margins(lengths, k):
    """The margins, minimized along the locks' lower envelope, equal the brute-force minimum per lock and radius.

    Equal to rounding (the envelope subtracts r from L_0 + rho_min where the definition subtracts rho_min
    from |r - L_0|); the binding locks attain the margin (on a tie, any lock attaining it may be kept).
    """
    result = ftws_of(lengths, k)
    brute, at_locks = brute_force_margins(lengths, k, LOCKS[k], result.radii)
    np.testing.assert_allclose(result.margin, brute, atol=1e-12, rtol=0)
    np.testing.assert_allclose(at_locks(result.binding_locks), brute, atol=1e-12, rtol=0)


# ---------------------------------------------------------- mechanics
def test_chunk_size_does_not_change_the_result():
    a = ftws_of((1.0, 0.9, 0.8, 0.7, 0.6), 2)
    b = ftws_of((1.0, 0.9, 0.8, 0.7, 0.6), 2, chunk_size=97)
    np.testing.assert_array_equal(a.margin, b.margin)
    np.testing.assert_array_equal(a.annuli, b.annuli)


def test_catalog_entry_defaults():
    result = ftws.locked_joint_ftws(
        ftws.catalog["equal-4r"], lock_resolution=LOCKS[1], radii=RADII, progress=False, dtype=np.float64
    )
    assert result.failures == 1 and result.name == "equal-4r"
    np.testing.assert_allclose(result.annuli, [[0.0, 2.0]], atol=1e-12)


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"failures": 3}, ValueError, "failures"),
        ({"failures": 0}, ValueError, "failures"),
        ({"lock_resolution": 1}, ValueError, "lock_resolution"),
        ({"radii": 0}, ValueError, "radii"),
        ({"tol": -1.0}, ValueError, "tol must be a finite number >= 0, got -1.0"),
    ],
)
def test_bad_input(kwargs, error, match):
    with pytest.raises(error, match=match):
        ftws.locked_joint_ftws(ftws.Planar([1, 1, 1, 1]), **({"failures": 1} | kwargs), progress=False)


def test_spatial_arm_is_refused():
    with pytest.raises(TypeError, match="spatial_ftws"):
        ftws.locked_joint_ftws(ftws.catalog["pk1996-5dof"].robot, 1)


# ------------------------------------------------------ files, CLI, plot
def test_save_load_round_trip_and_cache(tmp_path):
    path = tmp_path / "ftws.h5"
    first = ftws.locked_joint_ftws(
        ftws.Planar([1, 1, 1, 1]),
        1,
        lock_resolution=LOCKS[1],
        radii=RADII,
        progress=False,
        dtype=np.float64,
        cache=path,
    )
    assert first.metadata["cache"] == "miss"
    again = ftws.locked_joint_ftws(
        ftws.Planar([1, 1, 1, 1]),
        1,
        lock_resolution=LOCKS[1],
        radii=RADII,
        progress=False,
        dtype=np.float64,
        cache=path,
    )
    assert again.metadata["cache"] == "hit"
    loaded = ftws.load(path)
    for result in (again, loaded):
        assert isinstance(result, ftws.LockedJointFTWS)
        for name in (
            "annuli",
            "raw_annuli",
            "boundary_kind",
            "critical_radii",
            "closure_values",
            "radii",
            "margin",
            "binding_locks",
        ):
            np.testing.assert_array_equal(getattr(result, name), getattr(first, name))
        assert result.robot.describe() == first.robot.describe() and result.snap_tol == first.snap_tol
    assert loaded.metadata["request"]["kind"] == "locked_joint_ftws" and "jax_version" in loaded.metadata
    with pytest.raises(ValueError, match="different result"):
        ftws.locked_joint_ftws(
            ftws.Planar([1, 1, 1, 1]), 1, lock_resolution=12, radii=RADII, progress=False, cache=path
        )


def test_cli_writes_result_and_figure(tmp_path, capsys):
    from ftws.cli.main import main

    out = tmp_path / "four.h5"
    rc = main(
        [
            "ftws",
            "planar:1,1,1,1",
            "-k",
            "1",
            "--lock-resolution",
            str(LOCKS[1]),
            "--radii",
            str(RADII),
            "--dtype",
            "float64",
            "-o",
            str(out),
        ]
    )
    text = capsys.readouterr().out
    assert rc == 0 and "disk r <= 2" in text and "critical" in text
    assert out.exists() and out.with_suffix(".png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    np.testing.assert_allclose(ftws.load(out).annuli, [[0.0, 2.0]], atol=1e-12)
    assert main(["info", str(out)]) == 0 and "disk r <= 2" in capsys.readouterr().out
    assert main(["ftws", "planar:1,1,1,1", "-k", "3"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "failures" in err and "Traceback" not in err


def test_plot_draws_annuli_and_critical_circles():
    from matplotlib.patches import Circle, Wedge

    result = ftws_of((1, 1, 1, 1, 1), 2)
    fig = ftws.plot_locked_ftws(result)
    plane = fig.axes[0]
    circles = [p for p in plane.patches if isinstance(p, Circle) and not isinstance(p, Wedge)]
    radii = sorted(round(c.get_radius(), 9) for c in circles)
    # The FTWS circle r = 1 (no area) and every positive critical / closure value.
    expected = sorted(
        [1.0] + [round(r, 9) for r in np.concatenate([result.critical_radii, result.closure_values]) if r > 0]
    )
    assert radii == expected
    assert len(fig.axes) == 2 and fig.axes[1].lines  # the margin panel


# ---------------------------------------------------------- joint limits
def _values(rng, count):
    return np.linspace(-np.pi, np.pi, count, endpoint=False) if rng is None else np.linspace(rng[0], rng[1], count)


def brute_force_tolerant_radii(lengths, limits, radii):
    """Per failure set {j} (k = 1, joint 1 turning fully), whether each radius is reached at every lock.

    Dense numpy grids inside the limits: with joint 1 free the reduced arm reaches every distance
    between the least and greatest |p| of its other free joints; with joint 1 locked (at 0, any other
    lock turns the set about the base) a radius counts when every point of its circle lies within
    the covering radius of the dense set of tips (a k-d tree), no occupancy cells.
    """
    a = np.asarray(lengths, float)
    n = a.size

    def tips(angles):  # angles: n arrays broadcastable to one shape (relative joint angles)
        phi, out = 0.0, 0.0
        for length, q in zip(a, angles):
            phi = phi + q
            out = out + length * np.exp(1j * phi)
        return out

    out = []
    for j in range(n):
        free = [i for i in range(1, n) if i != j]
        if j == 0:
            res = 160
            mesh = np.meshgrid(*[_values(limits[i], res) for i in free], indexing="ij")
            angles = [np.zeros(1)] * n
            for i, m in zip(free, mesh):
                angles[i] = m.ravel()
            points = tips(angles)
            steps = [(2 * np.pi if limits[i] is None else limits[i][1] - limits[i][0]) / (res - 1) for i in free]
            # Covering radius of the grid's tips: half a step per joint times the length after it.
            cover = sum(0.5 * h * a[i:].sum() for h, i in zip(steps, free))
            tree = cKDTree(np.stack([points.real, points.imag], -1))
            angle = np.linspace(0, 2 * np.pi, 720, endpoint=False)
            circle = radii[:, None] * np.exp(1j * angle)[None, :]
            dist, _ = tree.query(np.stack([circle.real.ravel(), circle.imag.ravel()], -1))
            out.append((dist.reshape(radii.size, -1) <= cover).all(axis=1))
            continue
        mesh = np.meshgrid(*[_values(limits[i], 200) for i in free], indexing="ij")
        ok = np.ones(radii.size, bool)
        for lock in _values(limits[j], 400):
            angles = [np.zeros(1)] * n
            angles[j] = np.full(1, lock)
            for i, m in zip(free, mesh):
                angles[i] = m.ravel()
            d = np.abs(tips(angles))
            ok &= (radii >= d.min()) & (radii <= d.max())
        out.append(ok)
    return np.asarray(out)


def limited_ftws(lengths, limits, **kw):
    kw = {"lock_resolution": 240, "radii": 200, "progress": False, "dtype": np.float64} | kw
    return ftws.locked_joint_ftws(ftws.Planar(lengths, limits=limits), 1, **kw)


def spans(flags, radii):
    """(first, last) radius of each run of True."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], flags.astype(int), [0]])))
    return np.stack([radii[edges[::2]], radii[edges[1::2] - 1]], -1)


@pytest.mark.parametrize(
    "limits",
    [
        [None, None, (-2.0, 2.5), None],  # a joint 1 lock binds nothing; joints 2 and 4 locked bind
        [None, (-2.6, 2.6), (-2.4, 2.8), (-2.9, 2.2)],
    ],
)
def test_limited_ftws_matches_brute_force(limits):
    lengths = (1.0, 1.0, 1.0, 1.0)
    result = limited_ftws(lengths, limits)
    radii = result.radii
    exact = brute_force_tolerant_radii(lengths, limits, radii)
    # Each failure set's tolerant radii, and the FTWS, agree up to the grids' resolution.
    tol = 0.15  # two occupancy cells (8 / 81) or the brute force's covering radius, whichever is larger
    for c in range(len(lengths)):
        got = spans(result.margin[c] >= 0, radii)
        want = spans(exact[c], radii)
        assert got.shape == want.shape == (1, 2), (c, got, want)
        np.testing.assert_allclose(got, want, atol=tol)
    want = spans(exact.all(axis=0), radii)
    np.testing.assert_allclose(result.annuli, want, atol=tol)
    assert (result.boundary_kind[:, 1] == "grid").all()
    # The limits matter: the unlimited arm's FTWS is the disk r <= 2.
    free = ftws_of(lengths, 1)
    np.testing.assert_allclose(free.annuli, [[0.0, 2.0]], atol=1e-6)
    assert result.annuli[0, 0] > 2 * tol  # an inner boundary where the unlimited arm has none


def test_limits_of_a_full_turn_are_no_limits():
    lengths = (1.0, 0.9, 0.8, 0.7)
    full = [None, (-np.pi, np.pi), (-4.0, 3.0), (0.0, 2 * np.pi)]
    limited = ftws.locked_joint_ftws(
        ftws.Planar(lengths, limits=full), 1, lock_resolution=240, radii=256, progress=False, dtype=np.float64
    )
    free = ftws_of(lengths, 1)
    np.testing.assert_array_equal(limited.annuli, free.annuli)
    np.testing.assert_array_equal(limited.margin, free.margin)
    assert limited.robot.limits is not None  # the arm mapped is the one given


def test_a_limited_first_joint_is_refused():
    arm = ftws.Planar([1.0, 1.0, 1.0, 1.0], limits=[(-2.0, 2.0), None, None, None])
    with pytest.raises(ValueError, match=r"joint 1 limited to \[-2, 2\]"):
        ftws.locked_joint_ftws(arm, 1, progress=False)


def test_limited_result_round_trips(tmp_path):
    limits = [None, None, (-2.0, 2.5), None]
    path = tmp_path / "limited.h5"
    first = limited_ftws((1.0, 1.0, 1.0, 1.0), limits, lock_resolution=60, radii=64, resolution=48, cache=path)
    again = limited_ftws((1.0, 1.0, 1.0, 1.0), limits, lock_resolution=60, radii=64, resolution=48, cache=path)
    assert first.metadata["cache"] == "miss" and again.metadata["cache"] == "hit"
    np.testing.assert_array_equal(again.annuli, first.annuli)
    assert again.robot.limits == first.robot.limits
    assert "about two cells" in dict(locked_summary(again))["joint limits"]
