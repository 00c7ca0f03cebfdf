"""The pieces of K and their gradients: what the local optimizer linearizes.

For a configuration q the fault tolerance is

    K(q) = min over failure sets F of sigma_F(q),

sigma_F the smallest singular value of the Jacobian with the columns of the
joints in F removed.  With G_F = J W_F J^T (W_F the diagonal 0/1 mask of the
surviving joints) the reduced Gram matrix, sigma_F = sqrt(lambda_min(G_F)),
and where lambda_min is simple

    d lambda_min = tr(P_F dG_F),   d sigma_F = d lambda_min / (2 sigma_F),

P_F the projector on its eigenvector.  Where it is double, tr(P dG) with P
the average of the two projectors (I / 2 for a 2 x 2 Gram matrix) is an
element of the subdifferential, a valid subgradient.  Computing it this way
(rather than differentiating an SVD, or sqrt and hypot in closed form) gives
no NaN at isotropic or singular points, where those derivatives are 0 / 0.

Only the gridded joints move (:class:`JointSpace`); the others stay at the
grid's fixed values.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from ftws.kernel import measures
from ftws.kinematics import forward as kinematics


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class JointSpace:
    """The joints refinement moves (a grid's, without its resolution, so grids share compiled code).

    A pytree: which joints move and which turn fully (``joints``, ``periodic``) are its structure, the
    values of the others and the limits (``fixed`` (n,), ``lower``, ``upper`` (n_q,)) its data, so that
    arms with other joint limits share the compiled optimizer.  Hashable, so also usable as a static
    argument.
    """

    joints: tuple[int, ...] = dataclasses.field(metadata=dict(static=True))
    fixed: tuple[float, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    periodic: tuple[bool, ...] = dataclasses.field(metadata=dict(static=True))

    @classmethod
    def of(cls, grid) -> JointSpace:
        return cls(tuple(grid.joints), tuple(grid.fixed), tuple(grid.lower), tuple(grid.upper), tuple(grid.periodic))


def full_q(grid, x):
    """All n angles from the gridded ones; the others stay at the grid's fixed values."""
    q = jnp.asarray(grid.fixed, x.dtype)
    return q.at[jnp.asarray(grid.joints)].set(x)


def _min_eigenprojector(gram, lam):
    """Projector on an eigenvector of the smallest eigenvalue ``lam`` (C,) of symmetric (m, m) matrices (C, m, m).

    Elementwise for m = 2 and m = 3 (no LAPACK call in the optimizer's loop); at a
    multiple eigenvalue any projector on a unit vector of its eigenspace (or their average, I / 2 for
    m = 2) is an element of the subdifferential of lambda_min.  m >= 4: LAPACK's ``eigh``.
    """
    m = gram.shape[-1]
    if m == 2:
        a, b, c = gram[:, 0, 0], gram[:, 0, 1], gram[:, 1, 1]
        half_gap = jnp.hypot(0.5 * (a - c), b)
        lam_max = 0.5 * (a + c) + half_gap
        simple = half_gap > 1e-12 * (a + c)
        denom = jnp.where(simple, 2 * half_gap, 1.0)
        eye = jnp.eye(2, dtype=gram.dtype)
        proj = (lam_max[:, None, None] * eye - gram) / denom[:, None, None]
        return jnp.where(simple[:, None, None], proj, 0.5 * eye)
    if m == 3:
        u = jax.vmap(_null_vector_3)(gram - lam[:, None, None] * jnp.eye(3, dtype=gram.dtype))
        return u[:, :, None] * u[:, None, :]
    _, vecs = jnp.linalg.eigh(gram)
    u = vecs[:, :, 0]
    return u[:, :, None] * u[:, None, :]


def _null_vector_3(a):
    """A unit vector u with a u ~ 0 for a symmetric (3, 3) ``a`` of rank at most 2 (to rounding).

    Rank 2: the longest cross product of two rows (each row is orthogonal to the null space).  Rank 1,
    all those products ~ 0: a vector orthogonal to the longest row, the longest of its cross products
    with the coordinate axes.  Rank 0: e_1.
    """
    rows = [a[0], a[1], a[2]]
    pairs = jnp.stack([jnp.cross(rows[0], rows[1]), jnp.cross(rows[0], rows[2]), jnp.cross(rows[1], rows[2])])
    row_norms = jnp.sum(a * a, axis=1)
    longest = a[jnp.argmax(row_norms)]
    axes = jnp.cross(longest[None, :], jnp.eye(3, dtype=a.dtype))
    pair_norms, axis_norms = jnp.sum(pairs * pairs, axis=1), jnp.sum(axes * axes, axis=1)
    scale = jnp.max(row_norms)  # |a|^2 of the longest row: cross products of rows scale as its square
    # A pair's cross product is a null vector when a has rank 2; below rounding of |a|^4 it is not.
    rank2 = jnp.max(pair_norms) > (1e-20 if a.dtype == jnp.float64 else 1e-10) * scale * scale
    v = jnp.where(rank2, pairs[jnp.argmax(pair_norms)], axes[jnp.argmax(axis_norms)])
    v = jnp.where(scale > 0, v, jnp.eye(3, dtype=a.dtype)[0])
    return v / jnp.sqrt(jnp.sum(v * v))


def kinematics_and_derivatives(robot, grid, x):
    """p (d,), J (m, n) and their derivatives dp/dx (d, n_q), dJ/dx (m, n, n_q) at gridded angles x (n_q,).

    One forward-mode pass through the kinematics, which give the tip and the Jacobian's columns
    together: the tip's derivatives, which a constraint on the tip needs, come with the Jacobian's.
    """

    def tip_and_jacobian(x):
        return kinematics.position_and_jacobian_single(robot, full_q(grid, x))

    basis = jnp.eye(x.shape[0], dtype=x.dtype)
    (p, jac), (dp, djac) = jax.vmap(lambda t: jax.jvp(tip_and_jacobian, (x,), (t,)), out_axes=(None, -1))(basis)
    return p, jac, dp, djac


def sigma_gradients(jac, djac, failures: int):
    """sigma_F (C,) by the grid's kernel and d sigma_F / dx (C, n_q), from J (m, n) and dJ/dx (m, n, n_q)."""
    n = jac.shape[1]
    sig = measures.reduced_sigma_min_single(jac, failures)
    keep = jnp.asarray(measures.keep_masks(n, failures, 1), jac.dtype)  # (C, n)
    gram = jnp.einsum("ac,fc,bc->fab", jac, keep, jac)
    proj = _min_eigenprojector(gram, sig * sig)
    # d lambda_F = tr(P_F dG_F) = 2 sum P_ab dJ_bc w_c J_ac; d sigma = d lambda / (2 sigma).
    dlam = 2 * jnp.einsum("fab,bcj,fc,ac->fj", proj, djac, keep, jac)
    floor = 1e-12 * (1 + jnp.max(sig))
    grad = dlam / (2 * jnp.maximum(sig, floor))[:, None]
    assert grad.shape == (sig.shape[0], djac.shape[2]), grad.shape
    return sig, grad


def sigmas_and_gradients(robot, grid, x, failures: int):
    """sigma_F (C,) by the grid's kernel and d sigma_F / dx (C, n_q) at gridded angles x (n_q,)."""
    _, jac, _, djac = kinematics_and_derivatives(robot, grid, x)
    return sigma_gradients(jac, djac, failures)


def sigmas(robot, grid, x, failures: int):
    """sigma_F (C,) at gridded angles x (n_q,), by the same kernel as the grid."""
    return measures.reduced_sigma_min_single(kinematics.jacobian_single(robot, full_q(grid, x)), failures)


def squared_distance(robot, grid, center, x):
    """|p(q) - center|^2, the squared distance of the end effector from ``center`` ((2,) or (3,) like p,
    or 0.0: the base), at gridded angles x (n_q,)."""
    p = kinematics.position_single(robot, full_q(grid, x)) - center
    return jnp.sum(p * p)
