"""The reduced-body file: a versioned ``.npz`` of the reduced leaves and their mesh.

The analogue of the MSC.ADAMS modal neutral file. It is keyed by a hash of what the
reduction depends on (leaves, geometry, material, resolution, cut-off and the format
version), so :func:`cached_reduced_spring` reuses it until one of those changes. Layout
(SI units, shapes in brackets; ``k`` = leaf index, 0 = main leaf)::

    format_version ()  design_hash ()  cutoff_hz ()  seconds ()  station_spacing () m, NaN:
                                    no contact stations (absent in files written before them)
    resolution (3,)            element length (m), elements through thickness, across width
    coordinates (n_nodes, 3)   elements (n_elem, 8)   element_leaf (n_elem,)
    leaf{k}.interface_names (n_i,)  leaf{k}.interface_positions (n_i, 2)  x, z (m)
    leaf{k}.stiffness (n_q, n_q)    leaf{k}.mass (n_q, n_q)   q = [u_x, u_z, theta_y per
                                    interface node, then fixed-interface mode amplitudes]
    leaf{k}.frequencies (n_modes,)  leaf{k}.nodes (n_leaf_nodes,)
    leaf{k}.displacement (n_q, n_leaf_nodes, 3)   leaf{k}.stress (n_q, n_leaf_nodes, 6)
"""
from __future__ import annotations

import hashlib
import os
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ..design import Design
from .dummy import PAD_LENGTH, PATCH_LENGTH
from .mesh import Resolution, resolution as as_resolution
from .reduction import DEFAULT_CUTOFF_HZ, ReducedLeaf, ReducedSpring, reduce_spring

FORMAT_VERSION = 1
_LEAF_ARRAYS = ("interface_positions", "stiffness", "mass", "frequencies", "nodes",
                "displacement", "stress")


def design_hash(design: Design, resolution: Resolution, cutoff_hz: float,
                station_spacing: float | None = None) -> str:
    """SHA-256 of everything the reduced bodies depend on (bump ``FORMAT_VERSION`` when
    the mesh, element or reduction code changes what they contain); ``station_spacing``
    (m, None: none) of the contact stations (``dummy.contact_stations``)."""
    key = (FORMAT_VERSION, [asdict(leaf) for leaf in design.leaves],
           asdict(design.geometry), asdict(design.material), asdict(resolution),
           float(cutoff_hz), PAD_LENGTH, PATCH_LENGTH)
    if station_spacing is not None:                 # the keys of bodies without stations stay
        key += (float(station_spacing),)
    return hashlib.sha256(repr(key).encode()).hexdigest()


def save(path: str | Path, spring: ReducedSpring) -> None:
    """Write ``spring`` to ``path`` (``.npz``)."""
    r = spring.resolution
    arrays = dict(format_version=FORMAT_VERSION, design_hash=spring.design_hash,
                  cutoff_hz=spring.cutoff_hz, seconds=spring.seconds,
                  station_spacing=np.nan if spring.station_spacing is None else spring.station_spacing,
                  resolution=np.array([r.element_length, r.n_thickness, r.n_width]),
                  coordinates=spring.coordinates, elements=spring.elements,
                  element_leaf=spring.element_leaf, n_leaves=len(spring.leaves))
    for leaf in spring.leaves:
        arrays[f"leaf{leaf.leaf}.interface_names"] = np.array(leaf.interface_names)
        for name in _LEAF_ARRAYS:
            arrays[f"leaf{leaf.leaf}.{name}"] = getattr(leaf, name)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, **arrays)
    os.replace(tmp, path)


def load(path: str | Path) -> ReducedSpring:
    """Read a reduced-body file; raises ValueError on another format version."""
    with np.load(path, allow_pickle=False) as f:
        if int(f["format_version"]) != FORMAT_VERSION:
            raise ValueError(f"{path}: reduced-body format version {int(f['format_version'])}, "
                             f"expected {FORMAT_VERSION}")
        h, n_t, n_w = f["resolution"]
        leaves = tuple(ReducedLeaf(k, tuple(str(s) for s in f[f"leaf{k}.interface_names"]),
                                   *(f[f"leaf{k}.{name}"] for name in _LEAF_ARRAYS))
                       for k in range(int(f["n_leaves"])))
        spacing = float(f["station_spacing"]) if "station_spacing" in f.files else np.nan
        return ReducedSpring(str(f["design_hash"]), Resolution(float(h), int(n_t), int(n_w)),
                             float(f["cutoff_hz"]), f["coordinates"], f["elements"],
                             f["element_leaf"], leaves, float(f["seconds"]),
                             None if np.isnan(spacing) else spacing)


def default_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/leafspring_fmu/solid`` (default ``~/.cache/...``)."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "leafspring_fmu" / "solid"


def cached_reduced_spring(design: Design, resolution: str | Resolution = "coarse",
                          cutoff_hz: float = DEFAULT_CUTOFF_HZ,
                          cache_dir: str | Path | None = None,
                          progress: bool = False,
                          station_spacing: float | None = None
                          ) -> tuple[ReducedSpring, Path, bool]:
    """The reduced spring from the cache, or reduced now and saved (with contact stations
    ``station_spacing`` (m) apart, ``dummy.contact_stations``; None: none).

    Returns ``(spring, path, reused)``.
    """
    res = as_resolution(resolution)
    digest = design_hash(design, res, cutoff_hz, station_spacing)
    path = Path(cache_dir or default_cache_dir()) / f"{design.name}-{digest[:16]}.npz"
    if path.is_file():
        spring = load(path)
        if spring.design_hash == digest:
            return spring, path, True
    spring = reduce_spring(design, res, cutoff_hz, digest, progress, station_spacing)
    save(path, spring)
    return spring, path, False
