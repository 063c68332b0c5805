"""Fibre packings, segmented images and the porous-flow builder: porosity against the exact
value within the discretisation bound, periodic images consistent, minimum gap respected,
wall shell k h thick, and input errors that name the problem."""

import math

import numpy as np
import pytest
from PIL import Image

from dsph.cases import make_case
from dsph.config import ConfigError, load, resolve
from dsph.geometry.fibres import NARVAEZ, random_packing, square_array
from dsph.geometry.image import SegmentedImage, load_segmented
from dsph.geometry.microstructure import GeometryError


def brute_distance(x, centres, diameters, box):
    best = np.full(len(x), np.inf)
    for c, d in zip(centres, diameters, strict=True):
        r = x - c
        r -= np.asarray(box) * np.round(r / np.asarray(box))
        best = np.minimum(best, np.hypot(r[:, 0], r[:, 1]) - d / 2)
    return best


def fibre_case(tmp_resolution=60, **keys):
    return make_case(resolve({
        "case": {"builder": "fibres", "dim": 2},
        "fibres": {"resolution": tmp_resolution, **keys},
        "body_force": {"acceleration": [0.01, 0.0]},
        "fluid": {"density": 1000.0, "viscosity": 1e-3}, "time": {"t_end": 1.0}}))


def test_square_array_porosity_and_diameter():
    p = square_array(0.3, 2.0)
    assert p.porosity == pytest.approx(0.7, abs=1e-14)
    assert p.length_scale == pytest.approx(2.0 * math.sqrt(4 * 0.3 / math.pi), rel=1e-14)
    with pytest.raises(GeometryError, match="pi/4"):
        square_array(0.8, 1.0)


def test_narvaez_packing_porosity_count_and_gap():
    box = (1.0, NARVAEZ["aspect"])
    d = math.sqrt(4 * (1 - NARVAEZ["porosity"]) * box[0] * box[1] / (math.pi * 266))
    p = random_packing(box, d, count=266, min_gap=0.25 * d, seed=4)
    assert len(p.diameters) == 266
    assert p.porosity == pytest.approx(0.6373, abs=1e-12)
    assert p.min_gap() >= 0.25 * d * (1 - 1e-12)
    # the gap is checked independently of the packing's own tree, on every pair
    c = p.centres
    r = c[:, None, :] - c[None, :, :]
    r -= np.asarray(box) * np.round(r / np.asarray(box))
    dist = np.hypot(r[..., 0], r[..., 1]) + np.eye(len(c)) * 10
    assert dist.min() - d >= 0.25 * d * (1 - 1e-12)


def test_random_packing_is_repeatable_and_distributed_diameters_hit_the_porosity():
    a = random_packing((1.0, 1.0), 0.05, porosity=0.7, diameter_std=0.01, min_gap=0.01,
                       seed=11)
    b = random_packing((1.0, 1.0), 0.05, porosity=0.7, diameter_std=0.01, min_gap=0.01,
                       seed=11)
    np.testing.assert_array_equal(a.centres, b.centres)
    # drawing stops at the first fibre that reaches the solid area: one fibre's worth over
    assert 0.7 - math.pi * a.diameters.max() ** 2 / 4 <= a.porosity <= 0.7
    assert np.std(a.diameters) == pytest.approx(0.01, rel=0.3)
    assert a.min_gap() >= 0.01 * (1 - 1e-9)


def test_too_dense_for_the_gap_is_refused():
    with pytest.raises(GeometryError, match="too dense"):
        random_packing((1.0, 1.0), 0.1, porosity=0.3, min_gap=0.1, seed=1, max_sweeps=300)


def test_fibre_signed_distance_is_periodic_and_exact():
    p = random_packing((1.0, 0.5), 0.06, porosity=0.75, diameter_std=0.015, seed=2)
    x = np.random.default_rng(0).random((3000, 2)) * [1.0, 0.5]
    sd = p.signed_distance(x)
    np.testing.assert_allclose(sd, brute_distance(x, p.centres, p.diameters, p.box),
                               atol=1e-14)
    np.testing.assert_allclose(p.signed_distance(x + [1.0, -0.5]), sd, atol=1e-12)


@pytest.mark.parametrize("keys", [
    {"arrangement": "square", "porosity": 0.6},
    {"arrangement": "random", "porosity": 0.7, "diameter": 0.1e-3, "min_gap": 0.2},
])
def test_fibre_builder_porosity_within_the_discretisation_bound(keys):
    case = fibre_case(**keys)
    geo = case.geometry
    init = case.build(0, (0.0, geo.hi[0]), 0)
    fluid = init.kind == 0
    area = np.prod(np.subtract(geo.hi, geo.lo))
    phi_disc = fluid.sum() * case.dx**2 / area
    perimeter = float(np.sum(np.pi * geo.diameters))
    # a site is misclassified only within sqrt(2) dx / 2 of a surface
    assert abs(phi_disc - geo.porosity) <= perimeter * math.sqrt(2) * case.dx / area
    dist = geo.signed_distance(init.x)
    assert (dist[~fluid] >= -case.shell).all() and (dist[fluid] > 0).all()


def test_fibre_builder_errors_name_the_key():
    with pytest.raises(ConfigError, match=r"\[fibres\] count: the narvaez preset fixes it"):
        fibre_case(arrangement="narvaez", count=100)
    with pytest.raises(ConfigError, match=r"\[fibres\] diameter: give the"):
        fibre_case(arrangement="random", porosity=0.7)
    with pytest.raises(ConfigError, match=r"\[fibres\] count: a square array"):
        fibre_case(arrangement="square", porosity=0.7, count=3)
    with pytest.raises(ConfigError, match="not a whole number of particle spacings"):
        fibre_case(arrangement="narvaez", tmp_resolution=101)


def test_drainage_sample_as_a_periodic_fibre_array_keeps_its_fibres():
    """arrangement = drainage: the drainage preset's fibres, periodic along both axes (its
    face gaps meet across e1), S2 a whole number of dx and S1 within dx / 2 of the sample."""
    from dsph.geometry.fibres import drainage_sample

    case = fibre_case(arrangement="drainage", packing="C15", tmp_resolution=73)
    sample, geo = drainage_sample("C15"), case.geometry
    assert geo.periodic == (True, True)
    assert np.array_equal(geo.centres, sample.centres)
    assert np.array_equal(geo.diameters, sample.diameters)
    s1, s2 = np.subtract(geo.hi, geo.lo)
    assert s2 == pytest.approx(8.7e-3, rel=1e-12)
    assert s2 / case.dx == pytest.approx(round(s2 / case.dx), abs=1e-9)
    assert abs(s1 - 6e-3) <= 0.5 * case.dx and s1 / case.dx == pytest.approx(73, abs=1)
    with pytest.raises(ConfigError, match=r"\[fibres\] packing: give it with arrangement"):
        fibre_case(arrangement="random", packing="C15", porosity=0.7, diameter=1e-4)
    with pytest.raises(ConfigError, match=r"\[fibres\] porosity: the drainage preset"):
        fibre_case(arrangement="drainage", packing="C15", porosity=0.5)


# ---------------------------------------------------------------- images
def disc_image(n=40, radius=12):
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    return ((i - n / 2 + 0.5) ** 2 + (j - n / 2 + 0.5) ** 2 < radius**2).astype(np.uint8)


@pytest.mark.parametrize("ext", [".png", ".tif", ".npy", ".raw"])
def test_images_load_in_every_format(tmp_path, ext):
    img = disc_image()
    path = tmp_path / f"img{ext}"
    if ext == ".npy":
        np.save(path, img)
    elif ext == ".raw":
        img.tofile(path)
    else:
        Image.fromarray(img).save(path)
    got = load_segmented(path, shape=img.shape if ext == ".raw" else None)
    np.testing.assert_array_equal(got, img)


def test_image_errors_say_what_is_wrong(tmp_path):
    with pytest.raises(GeometryError, match="no such image file"):
        load_segmented(tmp_path / "missing.png")
    grey = tmp_path / "grey.png"
    Image.fromarray(disc_image() * 255).save(grey)
    with pytest.raises(GeometryError, match=r"voxel values 0, 255; .* image.threshold"):
        load_segmented(grey)
    np.testing.assert_array_equal(load_segmented(grey, threshold=128), disc_image())
    raw = tmp_path / "x.raw"
    disc_image().tofile(raw)
    with pytest.raises(GeometryError, match="1600 bytes, but shape \\[30, 30\\]"):
        load_segmented(raw, shape=(30, 30))
    with pytest.raises(GeometryError, match="needs image.shape"):
        load_segmented(raw)
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not a png")
    with pytest.raises(GeometryError, match="cannot read it as .png"):
        load_segmented(bad)
    with pytest.raises(GeometryError, match="every voxel is solid"):
        SegmentedImage(np.ones((8, 8), dtype=np.uint8), 1e-6)


def test_image_distance_matches_the_disc_it_draws():
    n, radius, voxel = 40, 12, 1e-6
    img = SegmentedImage(disc_image(n, radius), voxel)
    assert img.porosity == pytest.approx(1 - disc_image(n, radius).mean())
    g = (np.arange(n) + 0.5) * voxel
    x = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
    exact = -(radius * voxel - np.hypot(x[:, 0] - n / 2 * voxel, x[:, 1] - n / 2 * voxel))
    sd = img.signed_distance(x, depth=5 * voxel)
    near = np.abs(exact) < 4 * voxel
    # staircase voxels: the distance is right to about a voxel, and the sign exactly
    assert np.abs(sd[near] - exact[near]).max() < 1.5 * voxel
    assert np.all((sd > 0) == (disc_image(n, radius).ravel() == 0))
    np.testing.assert_allclose(img.signed_distance(x + [n * voxel, 0.0], depth=5 * voxel), sd)


def test_image_case_runs_from_a_relative_path(tmp_path):
    np.save(tmp_path / "rock.npy", disc_image())
    case_file = tmp_path / "case.toml"
    case_file.write_text('[case]\nbuilder = "image"\ndim = 2\n[image]\npath = "rock.npy"\n'
                         'voxel_size = 1e-6\nrefinement = 2\n[body_force]\n'
                         'acceleration = [0.01, 0.0]\n[time]\nt_end = 1.0\n')

    case = make_case(load(case_file))
    init = case.build(0, (0.0, 40e-6), 0)
    assert case.dx == pytest.approx(0.5e-6)
    fluid = (init.kind == 0).sum() * case.dx**2 / (40e-6) ** 2
    assert fluid == pytest.approx(case.geometry.porosity, abs=1e-12)  # voxels split exactly
    with pytest.raises(ConfigError, match=r"\[image\] path: .* is a 2D image; set \[case\] dim"):
        make_case(resolve({"case": {"builder": "image", "dim": 3},
                           "image": {"path": str(tmp_path / "rock.npy")},
                           "body_force": {"acceleration": [0.01, 0, 0]},
                           "time": {"t_end": 1.0}}))
