"""Hydraulically disconnected wetting clusters and their classification (thesis §6.4,
(6.6)-(6.7)): the serial core, plain numpy / scipy on plain arrays.

- Clusters: connected components of the particles of one phase (the wetting phase w), two
  particles being connected when they are at most `connection` dx apart (minimum image along
  periodic axes). The default 1.5 dx joins lattice neighbours and diagonals (8-connectivity in
  2D, 18 in 3D) and is cut by a layer of the other phase one particle thick.
- Connected to the wetting reservoir: a cluster with any particle in the reservoir region
  (a mask the caller gives, e.g. X1 > x_res); the others form Omega_w,D.
- Per disconnected cluster i: particles, volume V_i = Σ 1/n_j, centroid (unwrapped across the
  periodic faces, reported inside the box), the convex hull of its particles taken as
  squares / cubes of side dx (so that a layer one particle thick has a hull) and its volume
  V^conv, the hull ratio V / V^conv, the minimum bounding box Omega^bbox
  (`bounding_box.py`) and P_C^bbox = <p>^n - <p>^w over the particles of n and of w inside
  the box ((6.2) with Omega_a^cuc ∩ Omega^bbox; volume averages Σ V p / Σ V; all particles of
  the phase unless the caller passes a `bulk` mask).
- Class (6.7): film if V / V^conv < film_ratio (0.1), else cap if P_C^bbox > 0, pendular if
  P_C^bbox < 0. Two outcomes (6.7) leaves open are kept apart, never merged into a class:
  `unresolved` (P_C^bbox undefined: no particle of n or of w in the box, or exactly 0) and
  `spanning` (the cluster wraps round a periodic axis: no finite hull or box).
- Totals: counts and saturations S^t = V^t / V_f of each class, V_f the sample's fluid volume
  (the caller's).

Unwrapping: every particle carries an integer image vector K (position = x_w + K L, x_w in the
box); within a cluster the K follow from the graph's edges (a spanning tree, by a breadth-first
search and pointer jumping), and a cluster whose edges disagree with its tree wraps round the
torus (`spanning`). Each cluster's images are then shifted so that the lowest one along every
periodic axis is 0: a frame that depends on neither the tree nor the decomposition, so the
distributed analysis (`dsph/analysis/distributed_clusters.py`) computes the same positions,
bit for bit.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components
from scipy.spatial import ConvexHull, QhullError, cKDTree

from dsph.analysis.bounding_box import OrientedBox, bounding_box
from dsph.analysis.euler import euler_characteristics
from dsph.analysis.periodic import (
    into_tree_box,
    periodic_lengths,
    periodic_tree,
    wrap_into_box,
)
from dsph.domain import Domain

FILM, CAP, PENDULAR, UNRESOLVED, SPANNING = range(5)
CLASS_NAMES = ("film", "cap", "pendular", "unresolved", "spanning")
CONNECTION = 1.5  # connection distance in dx
FILM_RATIO = 0.1  # critical hull ratio of (6.7)


def pairs_within(xw: np.ndarray, domain: Domain, radius: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pairs (i < j) of wrapped positions at most `radius` apart (minimum image), and the
    image m (pairs, dim) of each (int8): x_j + m L - x_i is their minimum-image displacement."""
    tree, _, _ = periodic_tree(xw, domain, radius)
    pairs = tree.query_pairs(radius, output_type="ndarray")
    i, j = pairs[:, 0].astype(np.int64), pairs[:, 1].astype(np.int64)
    return i, j, minimum_images(xw, i, j, domain)


def minimum_images(xw: np.ndarray, i: np.ndarray, j: np.ndarray, domain: Domain
                   ) -> np.ndarray:
    """m (int8, (len(i), dim)) with x_j + m L - x_i the minimum image of x_j - x_i."""
    m = np.zeros((len(i), domain.dim), dtype=np.int8)
    for a in np.flatnonzero(domain.periodic):
        m[:, a] = -np.rint((xw[j, a] - xw[i, a]) / domain.length[a])
    return m


# ------------------------------------------------------------------ graph with images
EdgeImages = Callable[[np.ndarray, np.ndarray], np.ndarray]


def components_with_images(n: int, i: np.ndarray, j: np.ndarray, m: np.ndarray,
                           edge_images: EdgeImages | None = None
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Connected components of n nodes joined by edges (i, j) that carry an image m: the
    images phi (n, dim) of the nodes must satisfy phi_j - phi_i = m on every edge.

    edge_images(p, v), if given, is m of the edges (p, v) (what the tree needs, e.g. from
    positions); otherwise it is looked up among (i, j, m). Returns labels (n,) (components
    numbered by their lowest node), phi (int64) relative to each component's lowest node
    (along a breadth-first tree) and, per component, whether some edge disagrees with the
    tree: the component wraps round a periodic axis."""
    dim = m.shape[1]
    if n == 0:
        return (np.zeros(0, dtype=np.int64), np.zeros((0, dim), dtype=np.int64),
                np.zeros(0, dtype=bool))
    graph = coo_matrix((np.ones(len(i), dtype=np.int8), (i, j)), shape=(n, n)).tocsr()
    ncomp, labels = connected_components(graph, directed=False)
    del graph
    labels = labels.astype(np.int64)
    roots = np.unique(labels, return_index=True)[1]
    # a super-root (node n) joined to each component's lowest node: one breadth-first search
    # gives a spanning tree of every component
    rows = np.concatenate([i, np.full(ncomp, n, dtype=np.int64)])
    cols = np.concatenate([j, roots])
    tree_graph = coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)),
                            shape=(n + 1, n + 1)).tocsr()
    del rows, cols
    _, pred = breadth_first_order(tree_graph, n, directed=False, return_predecessors=True)
    del tree_graph
    pred = pred.astype(np.int64)
    pred[n] = n
    step = np.zeros((n + 1, dim), dtype=np.int64)
    inner = np.flatnonzero(pred[:n] != n)
    if edge_images is None:
        step[inner] = _looked_up_images(pred[inner], inner, n, i, j, m)
    else:
        step[inner] = edge_images(pred[inner], inner)
    # pointer jumping: phi_v = sum of the edge images on the tree path from the root to v
    anc = pred
    while np.any(anc != n):
        step += step[anc]
        anc = anc[anc]
    phi = step[:n]
    bad = np.zeros(len(i), dtype=bool)
    for a in range(dim):
        bad |= phi[j, a] - phi[i, a] != m[:, a]
    wraps = np.zeros(ncomp, dtype=bool)
    wraps[labels[i[bad]]] = True
    return labels, phi, wraps


def _looked_up_images(parent: np.ndarray, child: np.ndarray, n: int, i: np.ndarray,
                      j: np.ndarray, m: np.ndarray) -> np.ndarray:
    """m of the edges parent -> child among (i, j, m): forwards m, backwards -m."""
    width = n + 1
    keys = np.concatenate([i * width + j, j * width + i])
    values = np.concatenate([m, -m]).astype(np.int64)
    order = np.argsort(keys, kind="stable")
    at = np.searchsorted(keys[order], parent * width + child)
    return values[order[at]]


def group(labels: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(order, groups, starts, ends): rows sorted by label, the labels present and the range
    of each one's rows in the order."""
    order = np.argsort(labels, kind="stable")
    sorted_labels = labels[order]
    starts = np.flatnonzero(np.r_[True, sorted_labels[1:] != sorted_labels[:-1]]) \
        if len(labels) else np.zeros(0, dtype=np.int64)
    ends = np.r_[starts[1:], len(labels)] if len(labels) else np.zeros(0, dtype=np.int64)
    return order, sorted_labels[starts], starts, ends


# ------------------------------------------------------------------ sums per cluster
@dataclass
class ClusterSums:
    """Sums over the particles of clusters (one row per cluster present): additive, minima
    or maxima, so that the parts held by several ranks combine into the whole."""

    cluster: np.ndarray  # cluster id
    particles: np.ndarray  # int64
    min_id: np.ndarray  # lowest particle id: the cluster's name in the table
    reservoir: np.ndarray  # int64 0 / 1: some particle in the reservoir region
    min_image: np.ndarray  # (c, dim) lowest image along each axis: the canonical frame
    volume: np.ndarray  # Σ V
    volume_x: np.ndarray  # (c, dim) Σ V x_w
    volume_image: np.ndarray  # (c, dim) Σ V K

    @classmethod
    def of_particles(cls, labels: np.ndarray, ids: np.ndarray, volume: np.ndarray,
                     xw: np.ndarray, images: np.ndarray, reservoir: np.ndarray
                     ) -> ClusterSums:
        order, present, starts, _ = group(labels)
        return cls._reduce(order, starts, present, np.ones(len(labels), dtype=np.int64),
                           ids, reservoir.astype(np.int64), images, volume,
                           volume[:, None] * xw, volume[:, None] * images)

    @classmethod
    def combine(cls, parts: ClusterSums) -> ClusterSums:
        """Rows of the same cluster (parts from several ranks) merged into one."""
        order, present, starts, _ = group(parts.cluster)
        return cls._reduce(order, starts, present, parts.particles, parts.min_id,
                           parts.reservoir, parts.min_image, parts.volume, parts.volume_x,
                           parts.volume_image)

    @classmethod
    def _reduce(cls, order, starts, present, particles, min_id, reservoir, min_image, volume,
                volume_x, volume_image) -> ClusterSums:
        dim = min_image.shape[1]
        if len(present) == 0:
            return cls.empty(dim)

        def add(a):
            return np.add.reduceat(a[order], starts, axis=0)

        return cls(cluster=present.astype(np.int64), particles=add(particles),
                   min_id=np.minimum.reduceat(min_id[order], starts),
                   reservoir=np.maximum.reduceat(reservoir[order], starts),
                   min_image=np.minimum.reduceat(min_image[order], starts, axis=0),
                   volume=add(volume), volume_x=add(volume_x),
                   volume_image=add(volume_image))

    @classmethod
    def empty(cls, dim: int) -> ClusterSums:
        i, f = np.zeros(0, dtype=np.int64), np.zeros(0)
        return cls(i, i, i, i, np.zeros((0, dim), dtype=np.int64), f, np.zeros((0, dim)),
                   np.zeros((0, dim)))

    def select(self, rows: np.ndarray) -> ClusterSums:
        return ClusterSums(**{f.name: getattr(self, f.name)[rows] for f in fields(self)})

    def to_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """(int64 rows, float64 rows) for sending."""
        ints = np.column_stack([self.cluster, self.particles, self.min_id, self.reservoir,
                                self.min_image])
        floats = np.column_stack([self.volume, self.volume_x, self.volume_image])
        return ints.astype(np.int64), floats.astype(np.float64)

    @classmethod
    def from_rows(cls, ints: np.ndarray, floats: np.ndarray, dim: int) -> ClusterSums:
        return cls(cluster=ints[:, 0], particles=ints[:, 1], min_id=ints[:, 2],
                   reservoir=ints[:, 3], min_image=ints[:, 4:4 + dim], volume=floats[:, 0],
                   volume_x=floats[:, 1:1 + dim], volume_image=floats[:, 1 + dim:1 + 2 * dim])


@dataclass
class Disconnected:
    """The reservoir-disconnected clusters (Omega_w,D), one row each, ordered by min_id."""

    cluster: np.ndarray
    min_id: np.ndarray
    particles: np.ndarray
    spanning: np.ndarray  # bool: wraps round a periodic axis
    min_image: np.ndarray  # (c, dim)
    volume: np.ndarray
    centroid: np.ndarray  # (c, dim), inside the box; NaN for spanning clusters

    @classmethod
    def of_sums(cls, sums: ClusterSums, wraps: np.ndarray, domain: Domain) -> Disconnected:
        """The rows of sums (complete clusters) without a particle in the reservoir; wraps:
        per row of sums."""
        keep = np.flatnonzero(sums.reservoir == 0)
        s = sums.select(keep)
        lper = periodic_lengths(domain)
        vol = s.volume[:, None]
        centroid = (s.volume_x + lper * (s.volume_image - s.min_image * vol)) / vol
        centroid = wrap_into_box(centroid, domain)[0] if len(centroid) else centroid
        spanning = wraps[keep].astype(bool)
        centroid[spanning] = np.nan
        out = cls(cluster=s.cluster, min_id=s.min_id, particles=s.particles,
                  spanning=spanning, min_image=s.min_image, volume=s.volume,
                  centroid=centroid)
        return out.select(np.argsort(out.min_id, kind="stable"))

    def select(self, rows: np.ndarray) -> Disconnected:
        return Disconnected(**{f.name: getattr(self, f.name)[rows] for f in fields(self)})

    def to_rows(self) -> tuple[np.ndarray, np.ndarray]:
        ints = np.column_stack([self.cluster, self.min_id, self.particles,
                                self.spanning.astype(np.int64), self.min_image])
        floats = np.column_stack([self.volume, self.centroid])
        return ints.astype(np.int64), floats.astype(np.float64)

    @classmethod
    def from_rows(cls, ints: np.ndarray, floats: np.ndarray, dim: int) -> Disconnected:
        out = cls(cluster=ints[:, 0], min_id=ints[:, 1], particles=ints[:, 2],
                  spanning=ints[:, 3].astype(bool), min_image=ints[:, 4:4 + dim],
                  volume=floats[:, 0], centroid=floats[:, 1:1 + dim])
        return out.select(np.argsort(out.min_id, kind="stable"))


# ------------------------------------------------------------------ hull and box
def canonical_positions(xw: np.ndarray, canonical_images: np.ndarray, domain: Domain
                        ) -> np.ndarray:
    """Unwrapped positions x_w + (K - K_min) L in a cluster's canonical frame, from the
    images K - K_min: the same arithmetic on every rank, so the same bits."""
    return xw + canonical_images * periodic_lengths(domain)


def hull_candidates(centres: np.ndarray) -> np.ndarray:
    """Rows of centres that may be vertices of the hull of the particles' squares / cubes:
    the vertices of the centres' own hull (all rows when that hull is flat)."""
    dim = centres.shape[1]
    if len(centres) <= 2**dim:
        return np.arange(len(centres))
    try:
        return np.sort(ConvexHull(centres).vertices)
    except QhullError:  # collinear (2D) or coplanar (3D) centres: every row may be one
        return np.arange(len(centres))


def corners(centres: np.ndarray, dx: float) -> np.ndarray:
    """The 2^dim corners of each particle's square / cube of side dx."""
    dim = centres.shape[1]
    offsets = 0.5 * dx * np.array(list(itertools.product((-1.0, 1.0), repeat=dim)))
    return (centres[:, None, :] + offsets[None]).reshape(-1, dim)


@dataclass
class Geometry:
    """Hull volume and minimum bounding box of each of some clusters."""

    cluster: np.ndarray
    hull_volume: np.ndarray
    box_centre: np.ndarray  # (c, dim)
    box_axes: np.ndarray  # (c, dim, dim)
    box_half: np.ndarray  # (c, dim)

    @classmethod
    def of_candidates(cls, cluster: np.ndarray, centres: np.ndarray, dx: float,
                      domain: Domain) -> Geometry:
        """Hull and box of each cluster from its candidate particle centres (rows of
        `centres` labelled by `cluster`, in the cluster's canonical frame)."""
        dim = centres.shape[1]
        order, present, starts, ends = group(cluster)
        hull = np.zeros(len(present))
        centre = np.zeros((len(present), dim))
        axes = np.zeros((len(present), dim, dim))
        half = np.zeros((len(present), dim))
        for k, (s, e) in enumerate(zip(starts, ends, strict=True)):
            # sorted rows: the same candidate set gives the same hull whatever their order
            pts = corners(_sorted_rows(centres[order[s:e]]), dx)
            h = ConvexHull(pts)
            hull[k] = h.volume
            box = bounding_box(pts[h.vertices])
            centre[k], axes[k], half[k] = box.centre, box.axes, box.half
        if len(present):
            centre = wrap_into_box(centre, domain)[0]
        return cls(present.astype(np.int64), hull, centre, axes, half)

    def box(self, k: int) -> OrientedBox:
        return OrientedBox(self.box_centre[k], self.box_axes[k], self.box_half[k])

    def to_rows(self) -> tuple[np.ndarray, np.ndarray]:
        n = len(self.cluster)
        dim = self.box_centre.shape[1]
        floats = np.column_stack([self.hull_volume, self.box_centre,
                                  self.box_axes.reshape(n, dim * dim), self.box_half])
        return self.cluster[:, None].astype(np.int64), floats.astype(np.float64)

    @classmethod
    def from_rows(cls, ints: np.ndarray, floats: np.ndarray, dim: int) -> Geometry:
        n = len(ints)
        c = 1 + dim
        return cls(cluster=ints[:, 0], hull_volume=floats[:, 0], box_centre=floats[:, 1:c],
                   box_axes=floats[:, c:c + dim * dim].reshape(n, dim, dim),
                   box_half=floats[:, c + dim * dim:])

    def aligned_to(self, clusters: np.ndarray) -> Geometry:
        """Rows in the order of `clusters` (NaN rows for clusters without geometry)."""
        dim = self.box_centre.shape[1]
        where = {int(c): k for k, c in enumerate(self.cluster)}
        rows = np.array([where.get(int(c), -1) for c in clusters], dtype=np.int64)
        have = rows >= 0
        out = Geometry(np.asarray(clusters, dtype=np.int64), np.full(len(rows), np.nan),
                       np.full((len(rows), dim), np.nan),
                       np.full((len(rows), dim, dim), np.nan), np.full((len(rows), dim), np.nan))
        for name in ("hull_volume", "box_centre", "box_axes", "box_half"):
            getattr(out, name)[have] = getattr(self, name)[rows[have]]
        return out


def _sorted_rows(a: np.ndarray) -> np.ndarray:
    return a[np.lexsort(a.T[::-1])]


def box_sums(geometry: Geometry, xw: np.ndarray, volume: np.ndarray, pressure: np.ndarray,
             domain: Domain) -> np.ndarray:
    """(boxes, 3): particles, Σ V and Σ V p of the given particles (wrapped positions) inside
    each box, every periodic image of a particle inside it counting once."""
    out = np.zeros((len(geometry.cluster), 3))
    if len(xw) == 0 or len(out) == 0:
        return out
    tree = cKDTree(xw)
    lper = periodic_lengths(domain)
    lo, hi = np.asarray(domain.lo, dtype=float), np.asarray(domain.hi, dtype=float)
    queries, radii, owners, shifts = [], [], [], []
    for b in range(len(out)):
        c, r = geometry.box_centre[b], float(np.linalg.norm(geometry.box_half[b]))
        ranges = [range(int(np.floor((c[a] - r - hi[a]) / lper[a])) + 1,
                        int(np.floor((c[a] + r - lo[a]) / lper[a])) + 1)
                  if lper[a] > 0 else (0,) for a in range(domain.dim)]
        for k in itertools.product(*ranges):
            shift = np.asarray(k) * lper
            queries.append(c - shift)
            radii.append(r)
            owners.append(b)
            shifts.append(shift)
    hits = tree.query_ball_point(np.array(queries), np.array(radii))
    weighted = volume * pressure
    for q, idx in enumerate(hits):
        idx = np.asarray(idx, dtype=np.int64)
        b = owners[q]
        inside = idx[geometry.box(b).contains(xw[idx] + shifts[q])]
        out[b] += (len(inside), volume[inside].sum(), weighted[inside].sum())
    return out


def capillary_pressure(sums_n: np.ndarray, sums_w: np.ndarray) -> np.ndarray:
    """P_C^bbox = Σ V p / Σ V of n minus that of w in each box; NaN where a phase is absent."""
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_n = np.where(sums_n[:, 1] > 0, sums_n[:, 2] / sums_n[:, 1], np.nan)
        mean_w = np.where(sums_w[:, 1] > 0, sums_w[:, 2] / sums_w[:, 1], np.nan)
    return mean_n - mean_w


def classify(hull_ratio: np.ndarray, pc_bbox: np.ndarray, spanning: np.ndarray,
             film_ratio: float = FILM_RATIO) -> np.ndarray:
    """Class codes by (6.7), with `unresolved` where P_C^bbox has no sign and `spanning`
    for clusters without a finite hull."""
    cls = np.full(len(hull_ratio), UNRESOLVED, dtype=np.int64)
    cls[pc_bbox > 0] = CAP
    cls[pc_bbox < 0] = PENDULAR
    cls[hull_ratio < film_ratio] = FILM
    cls[spanning] = SPANNING
    return cls


# ------------------------------------------------------------------ the table
@dataclass
class ClusterTable:
    """One row per reservoir-disconnected wetting cluster, ordered by its lowest particle
    id (which names it)."""

    min_id: np.ndarray
    cls: np.ndarray  # class code, CLASS_NAMES[code]
    particles: np.ndarray
    volume: np.ndarray
    centroid: np.ndarray  # (c, dim) inside the box
    hull_volume: np.ndarray
    hull_ratio: np.ndarray
    pc_bbox: np.ndarray
    box_centre: np.ndarray  # (c, dim) inside the box
    box_axes: np.ndarray  # (c, dim, dim), one unit vector per row
    box_lengths: np.ndarray  # (c, dim) edge lengths along the axes
    box_n: np.ndarray  # particles of n counted in the box (those averaged)
    box_w: np.ndarray  # particles of w counted in the box

    @classmethod
    def build(cls, disc: Disconnected, geometry: Geometry, sums_n: np.ndarray,
              sums_w: np.ndarray, film_ratio: float) -> ClusterTable:
        """From the disconnected clusters, their geometry and box sums (rows aligned)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = np.where(disc.spanning, np.nan, disc.volume / geometry.hull_volume)
        pc = capillary_pressure(sums_n, sums_w)
        return cls(min_id=disc.min_id, cls=classify(ratio, pc, disc.spanning, film_ratio),
                   particles=disc.particles, volume=disc.volume, centroid=disc.centroid,
                   hull_volume=geometry.hull_volume, hull_ratio=ratio, pc_bbox=pc,
                   box_centre=geometry.box_centre, box_axes=geometry.box_axes,
                   box_lengths=2.0 * geometry.box_half,
                   box_n=sums_n[:, 0].astype(np.int64), box_w=sums_w[:, 0].astype(np.int64))

    def __len__(self) -> int:
        return len(self.min_id)

    @property
    def class_names(self) -> list[str]:
        return [CLASS_NAMES[c] for c in self.cls]

    @property
    def dim(self) -> int:
        return self.centroid.shape[1]

    @staticmethod
    def columns(dim: int) -> list[str]:
        """The names of a row's values (`rows`), for a table with or without rows."""
        ax = "xyz"[:dim]
        return (["id", "class", "particles", "volume", "saturation"]
                + [f"centroid_{a}" for a in ax]
                + ["hull_volume", "hull_ratio", "pc_bbox", "box_n", "box_w"]
                + [f"box_centre_{a}" for a in ax]
                + [f"box_length_{i + 1}" for i in range(dim)]
                + [f"box_axis_{i + 1}_{a}" for i in range(dim) for a in ax])

    def rows(self, fluid_volume: float) -> list[dict[str, float | int | str]]:
        """Plain rows for CSV / JSON: id, class, particles, volume, saturation (volume over
        the fluid volume), centroid, hull, P_C^bbox, particles averaged in the box, box
        centre, edge lengths and axes; the values in the order of `columns`."""
        dim = self.dim
        out = []
        for k in range(len(self)):
            values = ([int(self.min_id[k]), CLASS_NAMES[self.cls[k]], int(self.particles[k]),
                       float(self.volume[k]), float(self.volume[k] / fluid_volume)]
                      + self.centroid[k].tolist()
                      + [float(self.hull_volume[k]), float(self.hull_ratio[k]),
                         float(self.pc_bbox[k]), int(self.box_n[k]), int(self.box_w[k])]
                      + self.box_centre[k].tolist() + self.box_lengths[k].tolist()
                      + self.box_axes[k].reshape(dim * dim).tolist())
            out.append(dict(zip(self.columns(dim), values, strict=True)))
        return out


@dataclass
class ClusterAnalysis:
    """The per-cluster table of Omega_w,D, the totals and the Euler characteristic of each
    phase code (euler.py)."""

    table: ClusterTable
    totals: dict[str, float]
    euler: dict[int, int] = field(default_factory=dict)

    def columns(self, phase_names: dict[int, str]) -> dict[str, float]:
        """Totals and euler_<name> of each phase, for a row of diagnostics.csv."""
        out = dict(self.totals)
        out.update({f"euler_{phase_names[p]}": chi for p, chi in self.euler.items()
                    if p in phase_names})
        return out


def totals(table: ClusterTable, clusters: int, connected_volume: float, fluid_volume: float
           ) -> dict[str, float]:
    """Counts and saturations: all clusters, connected and disconnected ones, and per class
    S^t = V^t / V_f (S^F, S^C, S^P of §6.4, then the unresolved and spanning ones)."""
    disconnected = float(np.sum(table.volume))
    out: dict[str, float] = {
        "clusters": int(clusters), "clusters_connected": int(clusters) - len(table),
        "clusters_disconnected": len(table),
        "saturation_w_connected": float(connected_volume / fluid_volume),
        "saturation_w_disconnected": disconnected / fluid_volume}
    for code, name in enumerate(CLASS_NAMES):
        on = table.cls == code
        out[f"clusters_{name}"] = int(np.sum(on))
        out[f"saturation_{name}"] = float(np.sum(table.volume[on])) / fluid_volume
    return out


def no_other_fluid_within(x: np.ndarray, phase: np.ndarray, domain: Domain, radius: float,
                          fluids: tuple[int, int] = (0, 1)) -> np.ndarray:
    """Mask of the particles of the two fluids with no particle of the other fluid within
    radius (minimum image): with radius k h, the bulk particles of `pc_va_bulk`
    (two_phase.py), a `bulk` mask for P_C^bbox."""
    xw, _ = wrap_into_box(x, domain)
    out = np.zeros(len(x), dtype=bool)
    for a, b in (fluids, fluids[::-1]):
        mine, other = np.flatnonzero(phase == a), np.flatnonzero(phase == b)
        if len(other) == 0:
            out[mine] = True
            continue
        tree, origin, size = periodic_tree(xw[other], domain, radius)
        q = into_tree_box(xw[mine] - origin, size, np.asarray(domain.periodic))
        d, _ = tree.query(q, distance_upper_bound=radius)
        out[mine] = ~(d <= radius)
    return out


# ------------------------------------------------------------------ serial entry
def connected_volume(labels: np.ndarray, volume: np.ndarray, disconnected: np.ndarray,
                     sample: np.ndarray | None) -> float:
    """Σ V of the wetting particles (labels: their cluster ids) in clusters joined to the
    reservoir, i.e. not in `disconnected`, and in the sample (mask; None: all)."""
    joined = ~np.isin(labels, disconnected)
    if sample is not None:
        joined &= sample
    return float(np.sum(volume[joined]))


def check_inputs(x: np.ndarray, ids: np.ndarray, phase: np.ndarray, volume: np.ndarray,
                 pressure: np.ndarray, reservoir: np.ndarray, bulk: np.ndarray | None,
                 domain: Domain, dx: float, fluid_volume: float, connection: float,
                 sample: np.ndarray | None = None) -> None:
    """One-line errors for arrays that do not belong together or bad scalars."""
    if x.ndim != 2 or x.shape[1] != domain.dim:
        raise ValueError(f"positions must be (n, {domain.dim}) for this domain, not {x.shape}")
    n = len(x)
    for name, a in (("ids", ids), ("phase", phase), ("volume", volume),
                    ("pressure", pressure), ("reservoir", reservoir), ("bulk", bulk),
                    ("sample", sample)):
        if a is not None and np.shape(a) != (n,):
            raise ValueError(f"{name} must have one value per particle ({n}), not shape "
                             f"{np.shape(a)}")
    if not dx > 0 or not connection > 0:
        raise ValueError(f"dx ({dx}) and the connection distance ({connection} dx) must be "
                         f"positive")
    if not fluid_volume > 0:
        raise ValueError(f"the sample's fluid volume must be positive, not {fluid_volume}")


def analyse(x: np.ndarray, ids: np.ndarray, phase: np.ndarray, volume: np.ndarray,
            pressure: np.ndarray, domain: Domain, dx: float, reservoir: np.ndarray,
            fluid_volume: float, *, bulk: np.ndarray | None = None,
            sample: np.ndarray | None = None, wetting: int = 0,
            non_wetting: int = 1, connection: float = CONNECTION,
            film_ratio: float = FILM_RATIO, euler_phases: Sequence[int] | None = None
            ) -> ClusterAnalysis:
    """The clusters of phase `wetting` among all particles of a snapshot (serial), and the
    Euler characteristics of the phases `euler_phases` (all codes present by default, none
    for an empty sequence).

    x (n, dim) positions, ids (global particle ids), phase codes, volume V = 1 / n_i,
    pressure; reservoir: mask of the particles in the wetting reservoir's region; bulk: mask
    of the particles whose pressures P_C^bbox averages (None: all of n and w); sample: mask
    of the particles of the sample, whose connected wetting volume `saturation_w_connected`
    counts (None: all; the reservoir's own w is not in a sample's saturation); connection
    in units of dx."""
    check_inputs(x, ids, phase, volume, pressure, reservoir, bulk, domain, dx, fluid_volume,
                 connection, sample)
    xw_all, k0_all = wrap_into_box(x, domain)
    w = np.flatnonzero(phase == wetting)
    xw, k0 = xw_all[w], k0_all[w]
    i, j, m = pairs_within(xw, domain, connection * dx)
    labels, phi, wraps = components_with_images(
        len(w), i, j, m, lambda p, v: minimum_images(xw, p, v, domain))
    del i, j, m
    images = k0 + phi
    sums = ClusterSums.of_particles(labels, ids[w], volume[w], xw, images, reservoir[w])
    disc = Disconnected.of_sums(sums, wraps[sums.cluster], domain)
    cluster, cand_xw, cand_k = hull_inputs(disc, labels, xw, images, domain)
    geometry = Geometry.of_candidates(cluster, canonical_positions(cand_xw, cand_k, domain),
                                      dx, domain).aligned_to(disc.cluster)
    sums_n, sums_w = pressure_sums(geometry, xw_all, volume, pressure, phase, bulk, domain,
                                   wetting, non_wetting)
    table = ClusterTable.build(disc, geometry, sums_n, sums_w, film_ratio)
    connected = connected_volume(labels, volume[w], disc.cluster,
                                 None if sample is None else sample[w])
    return ClusterAnalysis(table, totals(table, len(sums.cluster), connected, fluid_volume),
                           {} if euler_phases is not None and len(euler_phases) == 0
                           else euler_characteristics(x, phase, domain, dx, euler_phases))


def hull_inputs(disc: Disconnected, labels: np.ndarray, xw: np.ndarray, images: np.ndarray,
                domain: Domain) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(cluster, x_w, K - K_min) of the hull candidates among these particles (labels,
    wrapped positions, images) of the disconnected clusters that do not span: the candidates
    of each cluster's part held here, with their images in the cluster's canonical frame."""
    dim = domain.dim
    finite = ~disc.spanning
    row_of = {int(c): k for k, c in enumerate(disc.cluster) if finite[k]}
    mine = np.flatnonzero(np.isin(labels, disc.cluster[finite]))
    order, present, starts, ends = group(labels[mine])
    clusters, xs, ks = [np.zeros(0, dtype=np.int64)], [np.zeros((0, dim))], \
        [np.zeros((0, dim), dtype=np.int64)]
    for c, s, e in zip(present, starts, ends, strict=True):
        rows = mine[order[s:e]]
        k = images[rows] - disc.min_image[row_of[int(c)]]
        pick = hull_candidates(canonical_positions(xw[rows], k, domain))
        clusters.append(np.full(len(pick), c, dtype=np.int64))
        xs.append(xw[rows[pick]])
        ks.append(k[pick])
    return np.concatenate(clusters), np.concatenate(xs), np.concatenate(ks)


def pressure_sums(geometry: Geometry, xw: np.ndarray, volume: np.ndarray,
                  pressure: np.ndarray, phase: np.ndarray, bulk: np.ndarray | None,
                  domain: Domain, wetting: int, non_wetting: int
                  ) -> tuple[np.ndarray, np.ndarray]:
    """box_sums of the (bulk) particles of n and of w, boxes of spanning clusters skipped."""
    finite = ~np.isnan(geometry.hull_volume)
    take = np.ones(len(phase), dtype=bool) if bulk is None else np.asarray(bulk, dtype=bool)
    boxes = Geometry(geometry.cluster[finite], geometry.hull_volume[finite],
                     geometry.box_centre[finite], geometry.box_axes[finite],
                     geometry.box_half[finite])
    out = []
    for p in (non_wetting, wetting):
        sel = np.flatnonzero((phase == p) & take)
        s = np.zeros((len(finite), 3))
        s[finite] = box_sums(boxes, xw[sel], volume[sel], pressure[sel], domain)
        out.append(s)
    return out[0], out[1]
