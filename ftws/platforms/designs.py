"""Platform designs: symmetric orthogonal Gough-Stewart platforms (OGSPs), the classic 6-6 hexapod, the catalog's.

**OGSPs** (McInroy & Jafari 2006, used by Ukidve, McInroy & Jafari 2008).
The struts come in groups j of n_j >= 3, each with angles phi_j (from the
base z axis), beta_j (about it) and offsets x_j, y_j.  Strut i of group j
has beta_ij = beta_j + 2 pi (i - 1) / n_j,

    u_ij = (sin phi_j cos beta_ij, sin phi_j sin beta_ij, cos phi_j),
    v_ij = x_j (sin beta_ij, -cos beta_ij, 0) + y_j (cos phi_j cos beta_ij, cos phi_j sin beta_ij, -sin phi_j),

and the rows [u_ij^T, v_ij^T] of M at home.  With sum_j n_j sin(phi_j) x_j = 0
and sum_j n_j sin(2 phi_j) y_j = 0, M^T M is diagonal: sigma_1^2 = sigma_2^2 =
(1/2) sum n_j sin^2 phi_j, sigma_3^2 = sum n_j cos^2 phi_j, sigma_4^2 =
sigma_5^2 = (1/2) sum n_j (x_j^2 + y_j^2 cos^2 phi_j), sigma_6^2 =
sum n_j y_j^2 sin^2 phi_j.  The physical platform: b_i = u_i x v_i + t_i u_i
with t_i putting b_i on the plane z = 0 (then b_i x u_i = v_i, as u_i is
orthogonal to v_i), and a_i = b_i - l_0 u_i for a nominal strut length l_0,
at the home pose p = 0, R = I.
"""

from __future__ import annotations

import math

import numpy as np

from ftws.platforms.model import StewartPlatform

OGSP_REFERENCE = "McInroy & Jafari 2006 (the OGSP family), as used by Ukidve, McInroy & Jafari 2008"
# Every catalog OGSP tilts its struts by arccos(1/sqrt(3)) from the base axis: then
# sigma_1^2 = sigma_2^2 = sigma_3^2 = n / 3 whatever the groups (module doc).
ISOTROPIC_PHI = math.acos(1 / math.sqrt(3))


def _per_group(name: str, value, groups: int) -> np.ndarray:
    x = np.broadcast_to(np.asarray(value, dtype=np.float64), (groups,)).copy() if np.ndim(value) == 0 else None
    if x is None:
        try:
            x = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise TypeError(f"{name} must be a number or one number per group, got {value!r}") from None
        if x.shape != (groups,):
            raise ValueError(f"{name} must be a number or one per group ({groups}), got {value!r}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return x


def ogsp_rows(groups, phi, x, y, beta=None) -> np.ndarray:
    """The rows [u^T, v^T] (n, 6) of M at home of the OGSP with these groups and per-group values (module doc).

    ``groups`` [n_1, n_2, ...], each n_j >= 3; ``phi``, ``x``, ``y`` and
    ``beta`` (radians; lengths for x, y) a number or one per group; ``beta``
    default beta_j = pi j / (2 n_j) (group j turned by j quarter-steps, so
    that no two platform points coincide).
    """
    try:
        sizes = [int(g) for g in groups]
    except (TypeError, ValueError):
        raise TypeError(f"groups must be a list of strut counts [n_1, n_2, ...], got {groups!r}") from None
    if not sizes or any(isinstance(g, bool) or int(g) != g or g < 3 for g in groups):
        raise ValueError(f"groups must be strut counts n_j >= 3 (a group's rows have rank 3), got {groups!r}")
    j = len(sizes)
    phi, x, y = (_per_group(k, v, j) for k, v in (("phi", phi), ("x", x), ("y", y)))
    beta = (
        np.asarray([math.pi * g / (2 * s) for g, s in enumerate(sizes)])
        if beta is None
        else _per_group("beta", beta, j)
    )
    rows = []
    for g, size in enumerate(sizes):
        b = beta[g] + 2 * np.pi * np.arange(size) / size
        sp, cp = math.sin(phi[g]), math.cos(phi[g])
        u = np.stack([sp * np.cos(b), sp * np.sin(b), np.full(size, cp)], axis=-1)
        v = x[g] * np.stack([np.sin(b), -np.cos(b), np.zeros(size)], axis=-1) + y[g] * np.stack(
            [cp * np.cos(b), cp * np.sin(b), np.full(size, -sp)], axis=-1
        )
        rows.append(np.concatenate([u, v], axis=-1))
    return np.concatenate(rows)


def ogsp(
    groups,
    phi,
    x,
    y,
    beta=None,
    *,
    strut_length: float = 1.5,
    stroke=None,
    length_scale: float = 1.0,
    name: str | None = None,
    tol: float = 1e-9,
) -> StewartPlatform:
    """The symmetric orthogonal GSP of ``groups`` [n_1, n_2, ...] with per-group ``phi``, ``x``, ``y``, ``beta``.

    Its M at home (p = 0, R = I) has the rows of :func:`ogsp_rows` (with
    ``length_scale`` 1) and M^T M is diagonal; the orthogonality conditions
    sum n_j sin(phi_j) x_j = 0 and sum n_j sin(2 phi_j) y_j = 0 are checked
    (to ``tol`` times the largest term).  Platform points on the plane z = 0,
    base points ``strut_length`` l_0 (default 1.5) below them along each
    strut; ``stroke`` default (0.75 l_0, 1.25 l_0).

    Example (the cylindrical octopod [4 4], isotropic: M^T M = (8/3) I)::

        gsp = ogsp([4, 4], ISOTROPIC_PHI, [0.5**0.5, -(0.5**0.5)], [0.5**0.5, -(0.5**0.5)])
    """
    rows = ogsp_rows(groups, phi, x, y, beta)
    sizes = np.asarray([int(g) for g in groups], dtype=np.float64)
    j = len(sizes)
    phi_, x_, y_ = (_per_group(k, v, j) for k, v in (("phi", phi), ("x", x), ("y", y)))
    for label, terms in (
        ("sum_j n_j sin(phi_j) x_j", sizes * np.sin(phi_) * x_),
        ("sum_j n_j sin(2 phi_j) y_j", sizes * np.sin(2 * phi_) * y_),
    ):
        if abs(terms.sum()) > tol * max(1.0, float(np.max(np.abs(terms)))):
            raise ValueError(
                f"{label} = {terms.sum():.6g}, not 0: with these groups {list(groups)}, phi {phi_.tolist()}, "
                f"x {x_.tolist()} and y {y_.tolist()} M^T M is not diagonal"
            )
    u, v = rows[:, :3], rows[:, 3:]
    if np.any(np.abs(u[:, 2]) < 1e-9):
        raise ValueError(f"phi = 90 deg puts struts in the platform plane; got phi {phi_.tolist()}")
    if not (isinstance(strut_length, (int, float)) and 0 < strut_length < math.inf):
        raise ValueError(f"strut_length must be a positive finite length, got {strut_length!r}")
    w = np.cross(u, v)
    b = w - (w[:, 2] / u[:, 2])[:, None] * u  # on z = 0
    a = b - strut_length * u
    stroke = (0.75 * strut_length, 1.25 * strut_length) if stroke is None else stroke
    return StewartPlatform(base=a, platform=b, stroke=stroke, length_scale=length_scale, name=name)


def isotropic_ogsp(groups, **kwargs) -> StewartPlatform:
    """The two-group OGSP [p, q] whose M at home is isotropic, M^T M = (n / 3) I.

    phi = arccos(1/sqrt(3)) for both groups, x_1 = y_1 = c = sqrt(q / (2 p)), x_2 = y_2 = -p c / q (the
    orthogonality conditions), beta default; ``kwargs`` as for :func:`ogsp`.
    """
    if len(groups) != 2:
        raise ValueError(f"isotropic_ogsp takes two groups [p, q], got {groups!r}")
    p, q = (int(g) for g in groups)
    c = math.sqrt(q / (2 * p))
    offsets = [c, -p * c / q]
    return ogsp([p, q], ISOTROPIC_PHI, offsets, offsets, **kwargs)


def hexapod(
    base_radius: float = 1.0,
    platform_radius: float = 0.6,
    base_spread: float = math.radians(20),
    platform_spread: float = math.radians(20),
    height: float = 1.0,
    stroke_fraction: float = 0.2,
    *,
    name: str | None = None,
    length_scale: float = 1.0,
) -> StewartPlatform:
    """The classic 6-6 Gough-Stewart platform: base and platform joints in three pairs, struts in a zig-zag.

    Base joints on a circle of ``base_radius`` at 120 k -+ ``base_spread`` / 2,
    platform joints on one of ``platform_radius`` at 60 + 120 k -+
    ``platform_spread`` / 2 (radians), each base joint joined to the nearer
    platform joint of the next pair; home ``height`` above the base (the pose
    [0, 0, height, 0, 0, 0]); every stroke the home length -+
    ``stroke_fraction`` of it.  Six struts: it tolerates no failure.
    """
    half_a, half_b = base_spread / 2, platform_spread / 2
    k = np.radians([0, 0, 120, 120, 240, 240])
    side = np.asarray([-1, 1, -1, 1, -1, 1])
    theta_a = k + side * half_a
    theta_b = k + side * (math.pi / 3 - half_b)
    a = np.stack([base_radius * np.cos(theta_a), base_radius * np.sin(theta_a), np.zeros(6)], axis=-1)
    b = np.stack([platform_radius * np.cos(theta_b), platform_radius * np.sin(theta_b), np.zeros(6)], axis=-1)
    home = np.asarray([0, 0, height, 0, 0, 0], dtype=np.float64)
    lengths = np.linalg.norm(b + home[:3] - a, axis=-1)
    stroke = ((1 - stroke_fraction) * lengths, (1 + stroke_fraction) * lengths)
    return StewartPlatform(a, b, stroke=stroke, home=home, length_scale=length_scale, name=name)


def catalog_platforms() -> list[dict]:
    """The catalog's platforms: the fields of one catalog entry each (name, robot, failures, reference, ...)."""
    unit_note = "unit-free (lengths in the unit of the offsets x_j, y_j; length_scale 1)"
    out = []
    for groups, failures, note in (
        ((4, 4), 1, "the cylindrical octopod; any one strut lost keeps rho = 0.5, the n = 8 optimum"),
        ((5, 4), 1, "a 5-strut failure keeps rho = sqrt(2/5) = 0.632, a 4-strut one 0.5"),
        ((5, 3), 1, "a 5-strut failure keeps rho = sqrt(2/5); any failure in the 3-group is singular"),
        ((4, 3), 1, "7 struts; a 4-strut failure keeps rho = 0.5; any failure in the 3-group is singular"),
        ((3, 3), 0, "6 struts (an orthogonal hexapod): tolerates no failure"),
    ):
        p, q = groups
        name = f"ogsp-{p}-{q}"
        out.append(
            dict(
                name=name,
                robot=isotropic_ogsp(groups, name=name),
                failures=failures,
                reference=OGSP_REFERENCE,
                description=f"Gough-Stewart [{p} {q}] OGSP, M^T M = ({p + q}/3) I at home: {note}; {unit_note}",
            )
        )
    out.append(
        dict(
            name="hexapod-6-6",
            robot=hexapod(name="hexapod-6-6"),
            failures=0,
            reference="the classic 6-6 geometry (Merlet, Parallel Robots, 2006); a generic example, not a product",
            description="Gough-Stewart 6-6 hexapod, base radius 1, platform radius 0.6, home height 1, "
            "strokes -+20%: tolerates no failure; unit-free",
        )
    )
    return out
