"""Pore throats and the drainage microstructures (thesis §6.2.2, Table 6.1): throat sizes of
a hexagonal array (every throat = spacing - D, boundary-crossing edges left out), Gaussian
fits on synthetic samples, the generator's gap, faces, periodicity and porosity in 2D and 3D,
and Table 6.1 within 10 % for the presets A, B, C (the issue's acceptance 5)."""

import math

import numpy as np
import pytest

from dsph.analysis.references import THESIS_TABLE_6_1
from dsph.analysis.throats import (
    _images,
    gaussian_fit,
    packing_statistics,
    reference_capillary_pressure,
    throat_sizes,
)
from dsph.geometry.fibres import DRAINAGE, DRAINAGE_BOX, drainage_sample, random_packing
from dsph.geometry.microstructure import GeometryError
from dsph.geometry.packing import GrainPacking, load_packing, save_packing
from dsph.geometry.sphere_packing import random_sphere_packing


def hexagonal(a, columns, rows, margin, periodic_x):
    """Triangular lattice of spacing a: rows at y = (j + 1/2) h, odd rows shifted by a / 2;
    periodic along y (rows even), along x either periodic (L = columns a) or bounded with
    `margin` between the outermost centres and the faces."""
    h = a * math.sqrt(3) / 2
    i, j = np.meshgrid(np.arange(columns), np.arange(rows), indexing="ij")
    x = (i + 0.5 * (j % 2)) * a + (0.25 * a if periodic_x else margin)
    y = (j + 0.5) * h
    width = columns * a if periodic_x else 2 * margin + (columns - 0.5) * a
    return np.column_stack([x.ravel(), y.ravel()]), (width, rows * h)


@pytest.mark.parametrize("periodic_x", [False, True])
def test_hexagonal_array_every_throat_is_spacing_minus_diameter(periodic_x):
    a, d, columns, rows = 1.0, 0.4, 7, 6
    centres, box = hexagonal(a, columns, rows, 0.3 * a, periodic_x)
    t = throat_sizes(centres, np.full(len(centres), d), box, (periodic_x, True))
    np.testing.assert_allclose(t.sizes, a - d, rtol=0, atol=1e-12)
    # the lattice's edges inside the box: rows' neighbours and the zig-zags between rows;
    # those joining the last row to the first (and, periodic along x, the last column to
    # the first) cross a boundary and are left out, as are all edges to mirror images
    assert len(t.sizes) == rows * (columns - 1) + (rows - 1) * (2 * columns - 1)
    assert t.crossing > 0


def test_long_edges_along_a_face_are_not_throats():
    # without the mirror images the zig-zag face of the array would be closed by edges
    # sqrt(3) a long; the face's hollows are pores open to the reservoir, not throats
    centres, box = hexagonal(1.0, 5, 4, 0.3, False)
    t = throat_sizes(centres, np.full(len(centres), 0.4), box, (False, True))
    lengths = np.linalg.norm(centres[t.pairs[:, 0]] - centres[t.pairs[:, 1]], axis=1)
    assert lengths.max() == pytest.approx(1.0, abs=1e-12)


def test_gaussian_fit_recovers_mean_and_std_of_synthetic_samples():
    # 5000 draws: the sampling error of the mean is 0.14 / sqrt(5000) = 0.002 and that of
    # the histogram fit's width about 2 %; tolerances are a few times those
    x = np.random.default_rng(3).normal(0.42, 0.14, 5000)
    fit = gaussian_fit(x)
    assert fit.mean == pytest.approx(0.42, abs=0.008)
    assert fit.std == pytest.approx(0.14, rel=0.06)
    assert fit.counts.sum() == 5000 and len(fit.edges) == len(fit.counts) + 1
    with pytest.raises(ValueError, match="at least 5"):
        gaussian_fit(x[:3])


def test_reference_capillary_pressure():
    assert reference_capillary_pressure(0.41e-3, 0.05, 30.0) == pytest.approx(
        2 * math.cos(math.pi / 6) * 0.05 / 0.41e-3, rel=1e-14)
    with pytest.raises(ValueError, match="positive"):
        reference_capillary_pressure(0.0, 0.05, 30.0)


def all_gaps(p):
    """Every pair's surface distance, minimum image along the periodic axes only."""
    c, d, box = p.centres, p.diameters, np.asarray(p.box)
    r = c[:, None, :] - c[None, :, :]
    r -= np.where(p.periodic, box * np.round(r / box), 0.0)
    gaps = np.sqrt((r**2).sum(-1)) - 0.5 * (d[:, None] + d[None, :])
    return gaps[np.triu_indices(len(d), 1)]


@pytest.mark.parametrize("name", list(DRAINAGE))
def test_drainage_sample_honours_gap_faces_periodicity_and_porosity(name):
    p = drainage_sample(name)
    spec = DRAINAGE[name]
    assert p.periodic == (False, True) and p.box == DRAINAGE_BOX
    assert len(p.diameters) == spec["count"]
    assert p.porosity == pytest.approx(spec["porosity"], abs=1e-12)  # exact by construction
    # the shift to the porosity keeps the standard deviation of the draws (step 1)
    draws = np.random.default_rng(spec["seed"]).normal(spec["diameter"], spec["diameter_std"],
                                                       spec["count"])
    assert np.std(p.diameters) == pytest.approx(np.std(draws), rel=1e-12)
    assert all_gaps(p).min() >= spec["min_gap"] * (1 - 1e-9)
    x, r = p.centres[:, 0], 0.5 * p.diameters
    assert (x - r).min() >= spec["face_gap"] * (1 - 1e-9)
    assert (DRAINAGE_BOX[0] - x - r).min() >= spec["face_gap"] * (1 - 1e-9)
    y = p.centres[:, 1]
    assert ((y >= 0) & (y < DRAINAGE_BOX[1])).all()
    assert ((y < r) | (y > DRAINAGE_BOX[1] - r)).any()  # fibres do straddle the period


def test_signed_distance_is_periodic_along_e2_only():
    p = drainage_sample("A")
    L_W, L_H = p.box
    pts = np.random.default_rng(1).random((2000, 2)) * [L_W + 4e-3, L_H] - [2e-3, 0.0]
    r = pts[:, None, :] - p.centres[None, :, :]
    r[..., 1] -= L_H * np.round(r[..., 1] / L_H)
    brute = (np.sqrt((r**2).sum(-1)) - 0.5 * p.diameters).min(axis=1)
    np.testing.assert_allclose(p.signed_distance(pts), brute, atol=1e-15)
    np.testing.assert_allclose(p.signed_distance(pts + [0.0, L_H]), brute, atol=1e-15)


def test_table_6_1_within_ten_percent_for_the_presets():
    for name in DRAINAGE:
        s = packing_statistics(drainage_sample(name))
        ref = THESIS_TABLE_6_1[name]
        measured = {"m_N": s.m_N, "v_N": s.v_N, "m_F": s.m_F, "v_F": s.v_F,
                    "porosity": s.porosity}
        for key, value in measured.items():
            assert value == pytest.approx(ref[key], rel=0.10), (name, key)


def test_spreading_gives_bell_shaped_throats_where_plain_separation_piles_them_at_the_gap():
    keys = dict(porosity=0.455, count=88, diameter_std=0.2e-3, min_gap=0.1e-3,
                face_gap=0.4e-3, periodic=(False, True), seed=12)
    plain = throat_sizes(*_geometry(random_packing(DRAINAGE_BOX, 1.63e-3, **keys))).sizes
    spread = throat_sizes(*_geometry(random_packing(DRAINAGE_BOX, 1.63e-3, shell=0.7e-3,
                                                    **keys))).sizes
    assert np.mean(plain < 0.101e-3) > 0.3 and np.mean(spread < 0.101e-3) < 0.05


def _geometry(p):
    return p.centres, p.diameters, p.box, p.periodic


def test_random_sphere_packing_3d_gap_faces_periodicity_porosity_and_throats():
    box = (4e-3, 3e-3, 3e-3)
    p = random_sphere_packing(box, 1e-3, porosity=0.6, diameter_std=0.15e-3,
                              min_gap=0.05e-3, face_gap=0.1e-3, shell=0.2e-3, seed=5)
    assert p.dim == 3 and p.periodic == (False, True, True)
    assert p.porosity == pytest.approx(0.6, abs=1e-12)
    assert all_gaps(p).min() >= 0.05e-3 * (1 - 1e-9)
    assert p.face_gap() >= 0.1e-3 * (1 - 1e-9)
    t = throat_sizes(*_geometry(p))
    assert t.sizes.min() >= 0.05e-3 * (1 - 1e-9)
    # a point's nearest neighbour is always a Delaunay neighbour: whenever a sphere's nearest
    # centre among spheres and images is another sphere, the pair is a throat
    ext = _images(p.centres, np.asarray(box), np.asarray(p.periodic))
    dist = np.linalg.norm(p.centres[:, None] - ext[None], axis=-1)
    n = len(p.centres)
    dist[np.arange(n), np.arange(n)] = np.inf
    nearest = dist.argmin(axis=1)
    real = nearest < n
    pairs = {tuple(e) for e in t.pairs.tolist()}
    assert real.sum() > n // 2
    assert all(tuple(sorted((i, int(j)))) in pairs for i, j in zip(np.flatnonzero(real),
                                                                   nearest[real],
                                                                   strict=True))


def test_packing_file_round_trip(tmp_path):
    p = drainage_sample("B")
    save_packing(p, tmp_path / "b.npz")
    q = load_packing(tmp_path / "b.npz")
    np.testing.assert_array_equal(q.centres, p.centres)
    assert q.box == p.box and q.periodic == p.periodic
    np.savez(tmp_path / "bad.npz", centres=p.centres)
    with pytest.raises(GeometryError, match="lacks diameters, box, periodic"):
        load_packing(tmp_path / "bad.npz")


def test_bad_input_is_refused_with_the_fix():
    with pytest.raises(GeometryError, match="no faces; remove face_gap"):
        random_packing((1.0, 1.0), 0.1, porosity=0.8, face_gap=0.01)
    with pytest.raises(GeometryError, match="shell .* below min_gap"):
        random_packing((1.0, 1.0), 0.1, porosity=0.8, min_gap=0.02, shell=0.01)
    with pytest.raises(GeometryError, match="does not fit across"):
        random_packing((0.1, 1.0), 0.09, count=2, face_gap=0.01, periodic=(False, True))
    with pytest.raises(GeometryError, match="crosses a face of the bounded axis e1"):
        GrainPacking([[0.01, 0.5]], [0.1], (1.0, 1.0), (False, True))
    with pytest.raises(GeometryError, match="unknown drainage sample 'D'"):
        drainage_sample("D")
