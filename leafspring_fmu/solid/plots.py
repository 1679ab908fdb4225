"""Figures of the solid spring: a 3D von Mises field and side views of mode shapes (PNG)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..figures import new_figure, save_figure
from .mesh import SolidMesh


def _outer_faces(mesh: SolidMesh) -> np.ndarray:
    """Quadrilaterals ``(n_faces, 4)`` of node indices: top, bottom and +y side faces."""
    faces = []
    for lm in mesh.leaves:
        n = lm.nodes                                  # (n_sec, n_t + 1, n_w + 1)
        for grid in (n[:, -1, :], n[:, 0, :], n[:, :, -1]):
            faces.append(np.stack([grid[:-1, :-1], grid[1:, :-1], grid[1:, 1:], grid[:-1, 1:]],
                                  axis=-1).reshape(-1, 4))
    return np.concatenate(faces)


def stress_field(mesh: SolidMesh, von_mises: np.ndarray, displacement: np.ndarray,
                 path: str | Path, title: str) -> None:
    """3D view of the deformed leaves coloured by nodal von Mises stress (Pa, (n_nodes,))."""
    from matplotlib import colormaps
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    faces = _outer_faces(mesh)
    xyz = (mesh.coordinates + displacement) * 1e3                             # mm
    value = von_mises[faces].mean(axis=1) / 1e6                               # MPa
    norm = Normalize(0.0, value.max())
    jet = colormaps["jet"]
    fig = new_figure(12.0, 5.0, layout="tight")
    ax = fig.add_subplot(projection="3d")
    ax.add_collection3d(Poly3DCollection(xyz[faces][:, :, [0, 1, 2]],
                                         facecolors=jet(norm(value)), linewidths=0))
    lo, hi = xyz.min(axis=0), xyz.max(axis=0)
    ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), zlim=(lo[2], hi[2]),
           xlabel="x (mm)", ylabel="y (mm)", zlabel="z (mm, drawn x3)", title=title)
    ax.set_box_aspect((hi - lo) * np.array([1.0, 1.5, 3.0]))
    ax.view_init(elev=22, azim=-62)
    fig.colorbar(ScalarMappable(norm, jet), ax=ax, shrink=0.6,
                 label="von Mises (MPa)")
    save_figure(fig, path, dpi=130)


def mode_shapes(mesh: SolidMesh, frequencies: np.ndarray, shapes: np.ndarray,
                path: str | Path, scale: float = 0.08) -> None:
    """Side views (x–z) of section centroids for each mode; ``shapes`` (n_nodes, 3, n_modes)."""
    n = len(frequencies)
    fig = new_figure(9.0, 1.7 * n, layout="tight")
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)
    for i, ax in enumerate(axes[:, 0]):
        amp = scale / np.abs(shapes[:, [0, 2], i]).max()
        for lm in mesh.leaves:
            nodes = lm.nodes.reshape(lm.shape[0], -1)                         # (n_sec, n)
            base = mesh.coordinates[nodes].mean(axis=1)                       # (n_sec, 3)
            moved = base + amp * shapes[nodes, :, i].mean(axis=1)
            ax.plot(base[:, 0] * 1e3, base[:, 2] * 1e3, color="0.75", lw=1)
            ax.plot(moved[:, 0] * 1e3, moved[:, 2] * 1e3, lw=1.5)
        ax.set_ylabel("z (mm)")
        ax.set_title(f"mode {i + 1}: {frequencies[i]:.1f} Hz", fontsize=9, loc="left")
    axes[-1, 0].set_xlabel("x (mm)")
    save_figure(fig, path)
