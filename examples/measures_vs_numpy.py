"""Raw fault tolerance of random configurations: ftws.fault_tolerance against numpy's SVD.

    python examples/measures_vs_numpy.py [--quick] [--out DIR]

For random configurations of a planar 3R arm (one failure) and of a 7-DOF DH arm (positional task, one
failure), K_1 = min over failed joints of sigma_min of the reduced Jacobian, once from ftws (float32 and
float64) and once from ``numpy.linalg.svd`` of Jacobians built here in numpy; draws K against K and the
error in units of sigma_max into ``fault_tolerance_vs_numpy.png``.  ``--quick``: fewer configurations,
a temporary folder.
"""

from __future__ import annotations

import argparse
import itertools
import tempfile
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

import ftws
from ftws.plot.style import save_figure

RESULTS = Path(__file__).resolve().parent.parent / "results"


def planar_jacobian(lengths, q):
    """(N, 2, n) positional Jacobian of a planar arm: column i sums the links from joint i outward."""
    phi = np.cumsum(q, axis=-1)
    x, y = lengths * np.cos(phi), lengths * np.sin(phi)
    # d p / d q_i = sum_{j >= i} (-y_j, x_j)
    return np.stack([-np.cumsum(y[:, ::-1], axis=1)[:, ::-1], np.cumsum(x[:, ::-1], axis=1)[:, ::-1]], axis=1)


def dh_jacobian(d, a, alpha, q):
    """(N, 3, n) positional Jacobian of a revolute DH arm: z_{i-1} x (p - o_{i-1}) per joint."""
    count, n = q.shape
    frame = np.broadcast_to(np.eye(4), (count, 4, 4)).copy()
    origins, axes = [], []
    for i in range(n):
        origins.append(frame[:, :3, 3].copy())
        axes.append(frame[:, :3, 2].copy())
        ct, st, ca, sa = np.cos(q[:, i]), np.sin(q[:, i]), np.cos(alpha[i]), np.sin(alpha[i])
        link = np.zeros((count, 4, 4))
        link[:, 0] = np.stack([ct, -st * ca, st * sa, a[i] * ct], axis=1)
        link[:, 1] = np.stack([st, ct * ca, -ct * sa, a[i] * st], axis=1)
        link[:, 2, 1:] = sa, ca, d[i]
        link[:, 3, 3] = 1.0
        frame = frame @ link
    tip = frame[:, :3, 3]
    return np.stack([np.cross(z, tip - o) for z, o in zip(axes, origins)], axis=2)


def numpy_k(jac, failures):
    """K_k from numpy: the smallest singular value of every reduced Jacobian, minimized over failure sets."""
    n = jac.shape[-1]
    sigmas = [
        np.linalg.svd(np.delete(jac, failed, axis=-1), compute_uv=False)[..., -1]
        for failed in itertools.combinations(range(n), failures)
    ]
    return np.min(sigmas, axis=0), np.linalg.svd(jac, compute_uv=False)[..., 0]


def main(argv=None) -> list[Path]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer configurations, a temporary folder")
    parser.add_argument("--out", type=Path, help="folder for the figure (default results/)")
    args = parser.parse_args(argv)
    out = args.out or (Path(tempfile.mkdtemp(prefix="ftws-example-")) if args.quick else RESULTS)
    count = 2_000 if args.quick else 100_000
    rng = np.random.default_rng(0)

    lengths = np.array([2**0.5, 2**0.5, (2 / 3) ** 0.5])
    d, a = np.array([0.3, 0.0, 0.4, 0.0, 0.4, 0.0, 0.1]), np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    alpha = np.array([-1, 1, -1, 1, -1, 1, 0]) * np.pi / 2
    arms = (
        ("planar 3R", ftws.Planar(lengths), lambda q: planar_jacobian(lengths, q)),
        ("7-DOF DH, position", ftws.DH(d=d, a=a, alpha=alpha), lambda q: dh_jacobian(d, a, alpha, q)),
    )
    figure = Figure(figsize=(9, 6.5), layout="constrained")
    axes = figure.subplots(2, 2)
    for row, (label, arm, jacobian) in enumerate(arms):
        q = rng.uniform(-np.pi, np.pi, (count, arm.n_joints))
        reference, sigma_max = numpy_k(jacobian(q), 1)
        for dtype, colour in ((np.float32, "tab:orange"), (np.float64, "tab:blue")):
            k = ftws.fault_tolerance(arm, q, failures=1, dtype=dtype)
            error = np.abs(k - reference) / sigma_max
            name = np.dtype(dtype).name
            print(f"{label}, {name}: worst |K - K_numpy| / sigma_max = {error.max():.2e} over {count:,} configurations")
            axes[row, 0].plot(reference, k, ".", ms=1.5, color=colour, label=name)
            axes[row, 1].hist(np.log10(np.maximum(error, 1e-18)), bins=60, color=colour, alpha=0.6, label=name)
        axes[row, 0].set(xlabel="K_1 from numpy.linalg.svd", ylabel="K_1 from ftws", title=label)
        axes[row, 1].set(
            xlabel="log10 |K - K_numpy| / sigma_max (exact agreement drawn at -18)",
            ylabel="configurations",
            title=label,
        )
        for ax in axes[row]:
            ax.legend(fontsize=8)
    path = out / "fault_tolerance_vs_numpy.png"
    save_figure(figure, path, dpi=110)
    print(f"wrote {path}")
    return [path]


if __name__ == "__main__":
    main()
