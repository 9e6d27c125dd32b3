"""Procedural object templates: names, closed meshes, sizes, and the analytic signed distance."""

import numpy as np
import pytest
import trimesh

from repho_ros.errors import InputError
from repho_ros.synth.objects import (
    BEHAVE_OBJECT_NAMES,
    INTERCAP_OBJECT_NAMES,
    KNOWN_OBJECT_NAMES,
    OBJECT_NAMES,
    Part,
    make_object,
    template,
    template_sdf,
    union_of_boxes_mesh,
)


def test_names_cover_behave_and_intercap():
    assert len(BEHAVE_OBJECT_NAMES) == 20 and len(INTERCAP_OBJECT_NAMES) == 10
    assert len(KNOWN_OBJECT_NAMES) == 27  # suitcase, toolbox and stool are in both
    for name in (
        "boxsmall",
        "boxmedium",
        "boxlarge",
        "boxlong",
        "boxtiny",
        "stool",
        "basketball",
        "yogaball",
        "suitcase",
    ):
        assert name in OBJECT_NAMES
    assert set(OBJECT_NAMES) <= set(KNOWN_OBJECT_NAMES)


@pytest.mark.parametrize("name", OBJECT_NAMES)
def test_every_template_is_closed_and_mean_centred(name):
    mesh = make_object(name)
    assert mesh.is_watertight and mesh.is_volume
    assert np.abs(np.asarray(mesh.vertices).mean(axis=0)).max() < 1e-12
    assert mesh.volume > 0


def test_sizes_are_behave_like():
    assert np.allclose(template("boxmedium").extents_m, [0.42, 0.32, 0.30])
    assert np.allclose(template("basketball").extents_m, [0.24] * 3, atol=1e-9)
    assert np.allclose(template("yogaball").extents_m, [0.64] * 3, atol=1e-9)
    stool = template("stool").extents_m
    assert stool[2] == pytest.approx(0.46) and stool[0] == pytest.approx(0.36)
    suitcase = template("suitcase").extents_m
    assert suitcase[2] > 0.62  # body plus the handle on top


def test_make_object_returns_an_independent_copy():
    a = make_object("boxsmall")
    a.vertices[0] += 1.0
    assert not np.allclose(make_object("boxsmall").vertices[0], a.vertices[0])


def test_unknown_object_is_one_clear_input_error():
    with pytest.raises(InputError, match="unknown object 'boxhuge'.*boxlarge"):
        make_object("boxhuge")


def test_box_sdf_by_hand():
    # boxmedium: half extents (0.21, 0.16, 0.15), centred at the origin.
    pts = np.array([[0.0, 0.0, 0.0], [0.31, 0.0, 0.0], [0.0, 0.0, -0.2], [0.31, 0.26, 0.0], [0.2, 0.0, 0.0]])
    assert np.allclose(template_sdf("boxmedium", pts), [-0.15, 0.10, 0.05, np.hypot(0.1, 0.1), -0.01])


def test_sphere_and_cylinder_sdf_by_hand():
    assert np.allclose(template_sdf("basketball", np.array([[0.0, 0.0, 0.3], [0.02, 0.0, 0.0]])), [0.18, -0.10])
    # trashbin: radius 0.15, height 0.4, axis z through the (mean-centred) origin
    c = np.asarray(template("trashbin").parts[0].centre)
    assert np.allclose(template_sdf("trashbin", c + np.array([[0.25, 0.0, 0.0], [0.0, 0.0, 0.3]])), [0.10, 0.10])
    # yogamat lies along x: 0.31 half length, 0.075 radius
    c = np.asarray(template("yogamat").parts[0].centre)
    assert np.allclose(template_sdf("yogamat", c + np.array([[0.41, 0.0, 0.0], [0.0, 0.0, 0.175]])), [0.10, 0.10])


@pytest.mark.parametrize("name", ["stool", "suitcase", "basketball", "chairwood"])
def test_analytic_sdf_matches_the_mesh_outside_and_in_sign(name):
    rng = np.random.default_rng(0)
    mesh = make_object(name)
    pts = rng.uniform(-0.6, 0.6, (300, 3)) * mesh.extents.max()
    sdf = template_sdf(name, pts)
    far = np.abs(sdf) > 2e-3  # away from the surface, where sphere facets do not matter
    assert np.array_equal((sdf < 0)[far], mesh.contains(pts[far]))
    outside = sdf > 2e-3
    mesh_dist = -trimesh.proximity.signed_distance(mesh, pts[outside])
    assert np.allclose(sdf[outside], mesh_dist, atol=1e-3)


def test_union_of_touching_boxes_is_one_manifold():
    # two unit cubes sharing a face: one 2x1x1 box with 12 triangles on its outside only
    parts = [Part("box", (0.5, 0.5, 0.5), (0.5, 0.5, 0.5)), Part("box", (1.5, 0.5, 0.5), (0.5, 0.5, 0.5))]
    mesh = union_of_boxes_mesh(parts)
    assert mesh.is_watertight and mesh.is_volume
    assert mesh.volume == pytest.approx(2.0)
    assert mesh.area == pytest.approx(10.0)
