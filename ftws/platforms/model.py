"""The Gough-Stewart platform: struts, poses, inverse kinematics, the inverse Jacobian M and strut-failure measures.

Strut i joins the base point a_i (base frame) to the platform point b_i
(platform frame).  At the platform pose (p, R) its vector is
s_i = p + R b_i - a_i, its length l_i = |s_i| and its unit vector
u_i = s_i / l_i; the strokes bound l_min,i <= l_i <= l_max,i.  Strut rates
are l_i' = u_i . p' + ((R b_i) x u_i) . w (w the angular velocity in the base
frame), so the inverse Jacobian M (n x 6) has rows [u_i^T, ((R b_i) x u_i)^T].
Its second block has length units; as for the full-pose task of a serial arm,
the angular velocity is measured as L w with a ``length_scale`` L (length per
radian), which divides that block: rows [u_i^T, ((R b_i) x u_i)^T / L].

A strut whose actuator fails becomes passive: its row of M goes, i.e. the
column i of J = M^T.  So the measures of serial arms apply to J (m = 6):
^F sigma_6, K_k = min over the k-sets F, and the relative manipulability
^F rho = sqrt(det(^F M^T ^F M) / det(M^T M)) (which does not depend on L).

A pose is a position (x, y, z) and roll-pitch-yaw angles (radians) about the
fixed base axes, R = Rz(yaw) Ry(pitch) Rx(roll): a (..., 6) array
[x, y, z, roll, pitch, yaw]; a (..., 4, 4) homogeneous transform is accepted
wherever a pose is.  Sets of orientations may also be given by the
tilt-and-torsion angles (:func:`rotation_tilt`): a tilt about a horizontal
axis through the platform centre, and a torsion about the platform's normal.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math

import numpy as np

from ftws.kernel import measures

AXES = ("x", "y", "z", "roll", "pitch", "yaw")
# A reduced M whose relative manipulability is below this has lost rank 6 as far as float32 can tell:
# the rho kernel's absolute error is about eps_float32 cond(M) (see :func:`relative_manipulability_rows`).
RANK_RHO = 1e-3


# ------------------------------------------------------------ poses
def rotation_rpy(roll, pitch, yaw, xp=np):
    """R = Rz(yaw) Ry(pitch) Rx(roll) as 3 rows of 3 entries, each broadcast over the angles' shapes.

    ``xp`` is numpy or jax.numpy (inside compiled kernels).
    """
    cr, sr, cp, sp, cy, sy = xp.cos(roll), xp.sin(roll), xp.cos(pitch), xp.sin(pitch), xp.cos(yaw), xp.sin(yaw)
    return (
        (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
        (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
        (-sp, cp * sr, cp * cr),
    )


def rotation_tilt(tilt, azimuth, torsion, xp=np):
    """R = Rz(azimuth) Ry(tilt) Rz(torsion - azimuth) as 3 rows of 3 entries (the tilt-and-torsion angles).

    Rz(azimuth) Ry(tilt) Rz(-azimuth) turns the platform by ``tilt`` about the horizontal axis
    (-sin azimuth, cos azimuth, 0) through its centre, so that its normal R e_z leans by ``tilt`` towards
    the azimuth; the torsion Rz(torsion) turns it about its own normal first.  The tilt is the angle
    between the platform's normal and the base's: cos(tilt) = R[2][2].  Radians, broadcast over the
    angles' shapes; ``xp`` is numpy or jax.numpy.
    """
    ct, st = xp.cos(tilt), xp.sin(tilt)
    ca, sa = xp.cos(azimuth), xp.sin(azimuth)
    cs, ss = xp.cos(torsion - azimuth), xp.sin(torsion - azimuth)
    return (
        (ca * ct * cs - sa * ss, -ca * ct * ss - sa * cs, ca * st),
        (sa * ct * cs + ca * ss, -sa * ct * ss + ca * cs, sa * st),
        (-st * cs, st * ss, ct),
    )


def rotation_product(a, b):
    """The product of two rotations given as 3 rows of 3 entries (arrays or numbers), as 3 rows of 3."""
    return tuple(tuple(a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j] for j in range(3)) for i in range(3))


def tilt_matrix(tilt, azimuth, torsion, centre=None) -> np.ndarray:
    """(..., 3, 3): the rotations :func:`rotation_tilt` (tilt, azimuth, torsion) times ``centre`` (3, 3).

    ``centre`` (default the identity) is the orientation the cone is about: R = R_tilt R_centre, the tilt
    about the base's horizontal axes through the platform centre.
    """
    rows = rotation_tilt(*(np.asarray(x, dtype=np.float64) for x in (tilt, azimuth, torsion)))
    r = np.stack([np.stack(np.broadcast_arrays(*row), axis=-1) for row in rows], axis=-2)
    return r if centre is None else r @ np.asarray(centre, dtype=np.float64)


def pose_matrix(pose) -> np.ndarray:
    """The 4 x 4 transforms (..., 4, 4) of poses (..., 6) [x, y, z, roll, pitch, yaw] (or transforms, returned)."""
    p, r = as_pose(pose)
    out = np.zeros(p.shape[:-1] + (4, 4))
    out[..., :3, :3] = r
    out[..., :3, 3] = p
    out[..., 3, 3] = 1.0
    return out


def pose_vector(pose) -> np.ndarray:
    """Poses (..., 6) [x, y, z, roll, pitch, yaw] of poses or 4 x 4 transforms (pitch in [-pi/2, pi/2])."""
    p, r = as_pose(pose)
    return np.concatenate([p, rpy_of(r)], axis=-1)


def rpy_of(r) -> np.ndarray:
    """(..., 3): the roll, pitch, yaw (radians, pitch in [-pi/2, pi/2]) of rotations (..., 3, 3)."""
    r = np.asarray(r, dtype=np.float64)
    roll = np.arctan2(r[..., 2, 1], r[..., 2, 2])
    pitch = -np.arcsin(np.clip(r[..., 2, 0], -1.0, 1.0))
    yaw = np.arctan2(r[..., 1, 0], r[..., 0, 0])
    return np.stack([roll, pitch, yaw], axis=-1)


def as_pose(pose, name: str = "pose") -> tuple[np.ndarray, np.ndarray]:
    """(positions (..., 3), rotations (..., 3, 3)) of poses (..., 6) or transforms (..., 4, 4), float64."""
    try:
        x = np.asarray(pose, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be an array of poses (..., 6) or 4 x 4 transforms, got {pose!r}") from None
    if x.ndim >= 2 and x.shape[-2:] == (4, 4):
        if not np.all(np.isfinite(x)):
            raise ValueError(f"{name} must be finite, got {pose!r}")
        r = x[..., :3, :3]
        if not np.allclose(r @ np.swapaxes(r, -1, -2), np.eye(3), atol=1e-6) or np.any(np.linalg.det(r) <= 0):
            raise ValueError(f"{name}: the 3 x 3 block of a 4 x 4 transform must be a rotation, got {pose!r}")
        return x[..., :3, 3], r
    if x.ndim >= 1 and x.shape[-1] == 6:
        if not np.all(np.isfinite(x)):
            raise ValueError(f"{name} must be finite, got {pose!r}")
        rows = rotation_rpy(x[..., 3], x[..., 4], x[..., 5])
        return x[..., :3], np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)
    raise ValueError(
        f"{name} must have shape (..., 6) ([x, y, z, roll, pitch, yaw]) or (..., 4, 4), got shape {x.shape}"
    )


# ------------------------------------------------------------ the platform
def _points(name: str, value) -> np.ndarray:
    try:
        x = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be an (n, 3) array of points, got {value!r}") from None
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"{name} must be an (n, 3) array of points, got shape {x.shape}")
    if x.shape[0] < 6:
        raise ValueError(
            f"{name} has {x.shape[0]} points: a platform needs n >= 6 struts to control all six degrees of freedom"
        )
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return x


def _distinct(name: str, points: np.ndarray, tol: float) -> None:
    for i, j in itertools.combinations(range(len(points)), 2):
        if np.linalg.norm(points[i] - points[j]) <= tol:
            raise ValueError(
                f"{name}: coincident attachment points {i + 1} and {j + 1}, both at {points[i].tolist()}; "
                "each strut needs its own joint"
            )


def _strokes(stroke, n: int) -> tuple[np.ndarray, np.ndarray]:
    try:
        lo, hi = stroke
        lo = np.broadcast_to(np.asarray(lo, dtype=np.float64), (n,)).copy()
        hi = np.broadcast_to(np.asarray(hi, dtype=np.float64), (n,)).copy()
    except (TypeError, ValueError):
        raise ValueError(
            f"stroke must be (l_min, l_max), each a number or one per strut ({n}), got {stroke!r}"
        ) from None
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo > 0)):
        raise ValueError(f"stroke must have finite l_min > 0 and l_max, got {stroke!r}")
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"stroke of strut {i + 1}: l_min = {lo[i]:g} > l_max = {hi[i]:g}, got stroke={stroke!r}")
    return lo, hi


@dataclasses.dataclass(frozen=True, eq=False)
class StewartPlatform:
    """A Gough-Stewart platform with n >= 6 struts (a redundantly actuated one for n > 6).

    ``base`` (n, 3): the base points a_i in the base frame; ``platform`` (n,
    3): the platform points b_i in the platform frame (lengths, in the
    platform's unit).  ``stroke`` = (l_min, l_max), each a number (common) or
    one per strut, 0 < l_min <= l_max.  ``home`` the home pose, a pose
    [x, y, z, roll, pitch, yaw] (radians) or a 4 x 4 transform (default: the
    identity); stored as a 4 x 4 transform, it must lie inside the strokes.
    ``length_scale`` L (length per radian, default 1.0) divides the angular
    block of M (module doc).  ``name``, ``unit`` (e.g. "m"), ``reference``
    and ``description`` say what the platform is.

    Example (the cylindrical octopod, an OGSP with two groups of four)::

        gsp = ftws.catalog["ogsp-4-4"].robot
        gsp.inverse_jacobian(gsp.home).shape  # (8, 6)
        gsp.relative_manipulability(gsp.home, failures=1)  # 0.5 for each of the 8 struts
    """

    base: np.ndarray
    platform: np.ndarray
    stroke: tuple = (0.5, 2.0)
    home: np.ndarray | None = None
    length_scale: float = 1.0
    name: str | None = None

    def __post_init__(self):
        base, platform = _points("base", self.base), _points("platform", self.platform)
        if base.shape != platform.shape:
            raise ValueError(
                f"base and platform must have one point per strut each, got {base.shape[0]} and {platform.shape[0]}"
            )
        size = max(float(np.max(np.abs(base))), float(np.max(np.abs(platform))), 1e-300)
        _distinct("base", base, 1e-9 * size)
        _distinct("platform", platform, 1e-9 * size)
        n = base.shape[0]
        lo, hi = _strokes(self.stroke, n)
        scale = self.length_scale
        if isinstance(scale, bool) or not isinstance(scale, (int, float, np.floating)) or not 0 < scale < math.inf:
            raise ValueError(f"length_scale must be a positive finite number (length per radian), got {scale!r}")
        home = pose_matrix(np.zeros(6) if self.home is None else self.home)
        if home.shape != (4, 4):
            raise ValueError(f"home must be one pose (6,) or one 4 x 4 transform, got shape {home.shape}")
        for key, value in (("base", base), ("platform", platform), ("home", home)):
            value.setflags(write=False)
            object.__setattr__(self, key, value)
        object.__setattr__(self, "stroke", (lo, hi))
        object.__setattr__(self, "length_scale", float(scale))
        lengths = self.strut_lengths(home)
        outside = np.flatnonzero((lengths < lo * (1 - 1e-12)) | (lengths > hi * (1 + 1e-12)))
        if outside.size:
            i = int(outside[0])
            raise ValueError(
                f"home pose {pose_vector(home).round(6).tolist()} is outside the strokes: strut {i + 1} has length "
                f"{lengths[i]:.6g}, its stroke is [{lo[i]:.6g}, {hi[i]:.6g}]"
            )

    # ------------------------------------------------------------ sizes
    @property
    def n_struts(self) -> int:
        return int(self.base.shape[0])

    @property
    def n_joints(self) -> int:
        """The number of actuated struts (the columns of J = M^T), as ``n_joints`` is for a serial arm."""
        return self.n_struts

    @property
    def task_dim(self) -> int:
        """6: a platform pose has six coordinates."""
        return 6

    @property
    def l_min(self) -> np.ndarray:
        return self.stroke[0]

    @property
    def l_max(self) -> np.ndarray:
        return self.stroke[1]

    def failure_sets(self, failures: int) -> tuple[tuple[int, ...], ...]:
        """The C(n, k) sets of k failed struts (0-based), in ``itertools.combinations`` order."""
        return measures.failure_sets(self.n_struts, self.check_failures(failures))

    def check_failures(self, failures) -> int:
        """``failures`` as an int if 0 <= k <= n - 6 (with more, rank 6 is lost for sure; k = 0: no failure)."""
        n = self.n_struts
        if isinstance(failures, bool) or not isinstance(failures, (int, np.integer)):
            raise TypeError(f"failures must be an integer, got {failures!r}")
        if not 0 <= failures <= n - 6:
            raise ValueError(
                f"failures must be between 0 and n - 6 = {n - 6} for this {n}-strut platform (after more than "
                f"n - 6 strut failures fewer than 6 struts are left), got {failures}"
                if n > 6
                else f"a 6-strut platform tolerates no strut failure (failures must be 0 = n - 6: the intact "
                f"platform), got failures={failures}"
            )
        return int(failures)

    # ------------------------------------------------------------ kinematics
    def struts(self, pose) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(lengths (..., n), unit vectors u_i (..., n, 3), R b_i (..., n, 3)) at poses (..., 6) or (..., 4, 4)."""
        p, r = as_pose(pose)
        rb = np.einsum("...jk,ik->...ij", r, self.platform)
        s = p[..., None, :] + rb - self.base
        lengths = np.linalg.norm(s, axis=-1)
        return lengths, s / lengths[..., None], rb

    def strut_lengths(self, pose) -> np.ndarray:
        """The strut lengths l_i (..., n) at poses (..., 6) or transforms (..., 4, 4) (inverse kinematics)."""
        return self.struts(pose)[0]

    @property
    def home_directions(self) -> np.ndarray:
        """The strut unit vectors u_i at the home pose, (n, 3)."""
        return self.struts(self.home)[1]

    def within_strokes(self, pose) -> np.ndarray:
        """(...) bool: every strut length within its stroke, and every strut on its home side, at the pose.

        On its home side: the z component (along the base's normal) of u_i keeps its sign at home, so no
        strut passes through the base plane.  Lengths alone admit the assembly mirrored through the base,
        which no joint reaches.
        """
        lengths, u, _ = self.struts(pose)
        home_side = u[..., 2] * self.home_directions[:, 2] > 0
        return np.all((lengths >= self.l_min) & (lengths <= self.l_max) & home_side, axis=-1)

    def inverse_jacobian(self, pose) -> np.ndarray:
        """M (..., n, 6): rows [u_i^T, ((R b_i) x u_i)^T / length_scale], so that l' = M [p'; L w]."""
        _, u, rb = self.struts(pose)
        return np.concatenate([u, np.cross(rb, u) / self.length_scale], axis=-1)

    def jacobian(self, pose) -> np.ndarray:
        """J = M^T (..., 6, n): the matrix whose columns a strut failure removes."""
        return np.swapaxes(self.inverse_jacobian(pose), -1, -2)

    # ------------------------------------------------------------ measures
    def reduced_sigmas(self, pose, failures: int = 1, *, dtype=None) -> np.ndarray:
        """^F sigma_6 (..., C(n, k)): the smallest singular value of M without the struts of each failure set F.

        Columns in :meth:`failure_sets` order; units those of M (unitless
        rows [u, (R b) x u / L]).  ``dtype`` as for :func:`ftws.reduced_sigmas`.
        With ``failures`` = 0 the one column is the intact M's sigma_6 (numpy SVD).
        """
        if self.check_failures(failures) == 0:
            m = self.inverse_jacobian(pose).astype(np.float64 if dtype is None else np.dtype(dtype))
            return np.linalg.svd(m, compute_uv=False)[..., -1:]
        return measures.reduced_sigmas_of(self.jacobian(pose), self.check_failures(failures), dtype=dtype)

    def fault_tolerance(self, pose, failures: int = 1, *, dtype=None) -> np.ndarray:
        """K_k (...): the worst case over the k-sets of struts lost of the reduced M's sigma_6 (k = 0: M's)."""
        if self.check_failures(failures) == 0:
            return self.reduced_sigmas(pose, 0, dtype=dtype)[..., 0]
        return measures.fault_tolerance_of(self.jacobian(pose), self.check_failures(failures), dtype=dtype)

    def relative_manipulability(self, pose, failures: int = 1, *, dtype=None) -> np.ndarray:
        """^F rho = sqrt(det(^F M^T ^F M) / det(M^T M)) (..., C(n, k)); unitless, independent of ``length_scale``.

        With ``failures`` = 0 nothing is lost: 1 where M has rank 6, 0 where it is singular.
        """
        if self.check_failures(failures) == 0:
            return (self.robust_rank(pose, 0) == 6).astype(np.float64)[..., None]
        return measures.relative_manipulability_of(self.jacobian(pose), self.check_failures(failures), dtype=dtype)

    def robust_rank(self, pose, failures: int = 1, *, rtol: float = 1e-9) -> np.ndarray:
        """The smallest rank of ^F M over the k-sets F (...), by numpy SVD: 6 means robustly fault tolerant to k.

        A singular value counts when above ``rtol`` times the intact M's largest.
        """
        m = self.inverse_jacobian(pose)
        sets = self.failure_sets(failures)
        keep = np.asarray([[i for i in range(self.n_struts) if i not in f] for f in sets])  # (C, n - k)
        sigma = np.linalg.svd(m[..., keep, :], compute_uv=False)  # (..., C, 6)
        top = np.linalg.svd(m, compute_uv=False)[..., :1, None]
        return np.min(np.sum(sigma > rtol * top, axis=-1), axis=-1)

    # ------------------------------------------------------------ files
    def describe(self) -> dict:
        """Everything that determines the platform's kinematics (the cache key and result files hold it)."""
        return {
            "type": "StewartPlatform",
            "base": self.base.tolist(),
            "platform": self.platform.tolist(),
            "l_min": self.l_min.tolist(),
            "l_max": self.l_max.tolist(),
            "home": np.asarray(self.home).tolist(),
            "length_scale": self.length_scale,
        }

    @classmethod
    def from_description(cls, desc: dict, name: str | None = None) -> StewartPlatform:
        """Inverse of :meth:`describe`."""
        return cls(
            base=desc["base"],
            platform=desc["platform"],
            stroke=(desc["l_min"], desc["l_max"]),
            home=np.asarray(desc["home"]),
            length_scale=desc["length_scale"],
            name=name,
        )

    def kernel_parameters(self, dtype) -> tuple:
        """The arrays the compiled kernels read (traced, so another platform of n struts reuses the program)."""
        values = (self.base, self.platform, self.l_min, self.l_max, 1.0 / self.length_scale, self.home_directions)
        return tuple(np.asarray(x, dtype) for x in values)

    def __repr__(self) -> str:
        return f"StewartPlatform({self.n_struts} struts{', ' + repr(self.name) if self.name else ''})"


# ------------------------------------------------------------ compiled kernels (structure of arrays)
def _cross(u, v):
    return (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])


def strut_rows(parameters, position, rpy, xp, rotation=None):
    """The rows of M and the strut lengths at poses given per coordinate (jittable, elementwise).

    ``parameters``: :meth:`StewartPlatform.kernel_parameters`; ``position`` and ``rpy``: 3 arrays each
    (any broadcastable shapes); ``rotation`` (3 rows of 3 arrays), when given, is the orientation
    instead of ``rpy``.  Returns (rows: n tuples of 6 arrays, lengths: n arrays).
    """
    base, platform, inv_scale = parameters[0], parameters[1], parameters[4]
    r = rotation_rpy(*rpy, xp=xp) if rotation is None else rotation
    rows, lengths = [], []
    for i in range(base.shape[0]):
        rb = tuple(r[j][0] * platform[i, 0] + r[j][1] * platform[i, 1] + r[j][2] * platform[i, 2] for j in range(3))
        s = tuple(position[j] + rb[j] - base[i, j] for j in range(3))
        length = xp.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2])
        u = tuple(x / length for x in s)
        rows.append(u + tuple(x * inv_scale for x in _cross(rb, u)))
        lengths.append(length)
    return rows, lengths


def within_strokes_rows(parameters, rows, lengths, xp):
    """Whether every strut lies within its stroke and on its home side (elementwise; see ``within_strokes``)."""
    lo, hi, home = parameters[2], parameters[3], parameters[5]
    inside = [
        (length >= lo[i]) & (length <= hi[i]) & (row[2] * home[i, 2] > 0)
        for i, (row, length) in enumerate(zip(rows, lengths))
    ]
    return functools.reduce(xp.logical_and, inside)


def _det_small(a, xp):
    """det of a k x k matrix given as nested lists of arrays, by elimination without pivoting (a PSD matrix)."""
    a = [list(row) for row in a]
    k = len(a)
    det = None
    tiny = xp.finfo(a[0][0].dtype).tiny
    for s in range(k):
        pivot = a[s][s]
        det = pivot if det is None else det * pivot
        inv = 1 / xp.where(xp.abs(pivot) > tiny, pivot, 1)
        for i in range(s + 1, k):
            f = a[i][s] * inv
            for j in range(s + 1, k):
                a[i][j] = a[i][j] - f * a[s][j]
    return det


def relative_manipulability_rows(rows, failures: int, xp):
    """^F rho for every k-set F (a list of C(n, k) arrays) from the rows of M (elementwise, no LAPACK).

    By the determinant lemma det(G - M_F^T M_F) = det(G) det(I - P_FF), with G = M^T M and
    P = M G^-1 M^T the projection onto M's columns: ^F rho^2 = det(I_k - P_FF) (for k = 1,
    1 - P_ii, a strut's leverage).  The columns of M are scaled to unit norm first (rho does not
    change under M -> M D), then G = L L^T by an unrolled Cholesky and P_ij = y_i . y_j with
    L y_i = m_i.  The absolute error of rho^2 is about eps cond(M)^2 before the scaling, far less
    after it on a well-proportioned platform; where the intact M is singular (a pivot <= 0) rho is 0.
    """
    n = len(rows)
    dtype = rows[0][0].dtype
    tiny = xp.finfo(dtype).tiny
    eps = xp.finfo(dtype).eps
    norms = [xp.sqrt(sum_rows(rows, c, c)) for c in range(6)]
    inv = [1 / xp.where(x > tiny, x, 1) for x in norms]
    m = [[row[c] * inv[c] for c in range(6)] for row in rows]
    chol: list[list] = [[None] * 6 for _ in range(6)]
    singular = None
    for j in range(6):
        # A unit diagonal after the scaling: a pivot below ~eps is a rank-deficient M.
        d = sum_rows(m, j, j)
        for t in range(j):
            d = d - chol[j][t] * chol[j][t]
        bad = d <= 6 * eps
        singular = bad if singular is None else singular | bad
        diag = xp.sqrt(xp.where(bad, 1, d))
        chol[j][j] = diag
        for i in range(j + 1, 6):
            off = sum_rows(m, i, j)
            for t in range(j):
                off = off - chol[i][t] * chol[j][t]
            chol[i][j] = off / diag
    y = []
    for row in m:
        yi: list = []
        for j in range(6):
            acc = row[j]
            for t in range(j):
                acc = acc - chol[j][t] * yi[t]
            yi.append(acc / chol[j][j])
        y.append(yi)

    @functools.cache
    def leverage(i, j):
        return functools.reduce(lambda acc, t: acc + y[i][t] * y[j][t], range(1, 6), y[i][0] * y[j][0])

    out = []
    for failed in measures.failure_sets(n, failures):
        block = [[(1 if i == j else 0) - leverage(min(i, j), max(i, j)) for j in failed] for i in failed]
        det = _det_small(block, xp) if failed else xp.ones_like(norms[0])  # nothing lost: rho = 1
        out.append(xp.where(singular, 0, xp.sqrt(xp.maximum(det, 0))))
    return out


def sum_rows(m, a: int, b: int):
    """sum_i m[i][a] m[i][b]: an entry of M^T M from the rows of M (elementwise)."""
    return functools.reduce(lambda acc, row: acc + row[a] * row[b], m[1:], m[0][a] * m[0][b])
