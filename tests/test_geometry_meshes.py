"""Meshes: watertight bodies in their frames, GLB round trip, committed assets, device JSON."""

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

import gyroviz.geometry as G
from gyroviz.assets import GlbError, glb_files, read_glb
from gyroviz.cli import main
from gyroviz.geometry.materials import DENSITY

ROOT = Path(__file__).resolve().parents[1]
BODIES = ("substrate", "anchors", "gimbal", "plate")


@pytest.fixture(scope="module")
def meshes():
    return G.build_meshes()


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("assets")
    assert main(["mesh", "--out", str(out)]) == 0
    return out


@pytest.mark.parametrize("geometry", [G.Geometry(), G.Geometry(proof_mass_height=0.0),
                                      G.Geometry(thickness=40.0, gap=5.0, proof_mass_height=60.0)])
def test_every_part_is_a_closed_volume(geometry):
    parts = G.build_parts(geometry)
    assert set(parts) >= {"substrate", "anchors", "gimbal", "plate"}
    for p in parts.values():
        assert p.mesh.is_watertight and p.mesh.is_winding_consistent and p.mesh.is_volume, p.name
        assert p.mesh.volume > 0
    assert parts["anchors"].mesh.body_count == 2          # two clamp pads, each on two anchors
    assert parts["gimbal"].mesh.body_count == 1           # frame and inner bars in one piece


def test_bodies_keys_colours_and_frames(meshes):
    assert tuple(meshes) == BODIES
    for body, mesh in meshes.items():
        assert mesh.is_watertight
        colours = {tuple(c) for c in mesh.visual.face_colors}
        want = {G.COLORS[n] for n in G.BODIES[body] if n in G.build_parts()}
        assert colours == want, body
    assert len({G.COLORS[n] for n in G.COLORS}) == len(G.COLORS)
    g = G.Geometry()
    # metres, centred on O: the gimbal turns about x, the plate about y, both through O
    um = 1e-6
    np.testing.assert_allclose(meshes["gimbal"].bounds, [[-g.frame_outer_x / 2 * um, -g.frame_outer_y / 2 * um, -10 * um],
                                                         [g.frame_outer_x / 2 * um, g.frame_outer_y / 2 * um, 10 * um]])
    np.testing.assert_allclose(meshes["plate"].bounds.sum(axis=0), 0.0, atol=1e-15)
    # the outer bars lie on the x axis and meet the frame; the inner bars on y, meeting the plate
    v = meshes["anchors"].vertices / um
    bar = v[np.abs(v[:, 0]) < g.pad_x0]
    np.testing.assert_allclose(np.abs(bar[:, 1]), g.outer_bar_width / 2)
    np.testing.assert_allclose(np.abs(bar[:, 2]), g.thickness / 2)
    assert np.abs(bar[:, 0]).min() == pytest.approx(g.frame_outer_x / 2)
    v = meshes["gimbal"].vertices / um
    bar = v[np.abs(v[:, 1]) < g.frame_inner_y / 2]
    np.testing.assert_allclose(np.abs(bar[:, 0]), g.inner_bar_width / 2)
    assert np.abs(bar[:, 1]).min() == pytest.approx(g.plate_y / 2)


def test_glb_round_trip_keeps_the_geometry_and_colours(exported):
    parts = G.build_parts()
    for body in BODIES:
        loaded = G.load_glb(exported / f"{body}.glb")
        assert set(loaded) == {n for n in G.BODIES[body] if n in parts}
        for name, mesh in loaded.items():
            ref = parts[name].mesh
            assert mesh.is_watertight
            np.testing.assert_allclose(mesh.vertices, ref.vertices, rtol=0, atol=5e-11)  # float32 in metres
            np.testing.assert_array_equal(mesh.faces, ref.faces)
            assert mesh.volume == pytest.approx(ref.volume, rel=1e-5)
            assert tuple(mesh.visual.material.baseColorFactor) == G.COLORS[name]


def test_shipped_meshes_are_what_gyroviz_mesh_writes(exported, tmp_path):
    """The same solids, part by part: volume, area, bounds, colour. Not the same bytes: the
    boolean engine's triangulation is not part of its result (manifold3d 4 cuts the gimbal
    frame into 72 triangles where 3 made 80, with the same vertices, volume and area)."""
    shipped = glb_files()
    assert tuple(shipped) == BODIES
    for body in BODIES:
        (tmp_path / f"{body}.glb").write_bytes(shipped[body])
        ours, fresh = G.load_glb(tmp_path / f"{body}.glb"), G.load_glb(exported / f"{body}.glb")
        stale = f"gyroviz/assets/{body}.glb is stale: run `gyroviz mesh --out gyroviz/assets` and commit it"
        assert set(ours) == set(fresh), stale
        for name, mesh in ours.items():
            ref = fresh[name]
            assert mesh.is_watertight, stale
            assert mesh.volume == pytest.approx(ref.volume, rel=1e-6), stale
            assert mesh.area == pytest.approx(ref.area, rel=1e-6), stale
            np.testing.assert_allclose(mesh.bounds, ref.bounds, rtol=0, atol=5e-11, err_msg=stale)
            assert tuple(mesh.visual.material.baseColorFactor) == tuple(ref.visual.material.baseColorFactor)


def test_numpy_glb_reader_agrees_with_trimesh(exported):
    """The package's own reader against trimesh's loader, on every part of every body."""
    for body in BODIES:
        ref = G.load_glb(exported / f"{body}.glb")
        parts = read_glb((exported / f"{body}.glb").read_bytes())
        assert sorted(p.name for p in parts) == sorted(ref)
        for part in parts:
            np.testing.assert_array_equal(part.vertices, ref[part.name].vertices)
            np.testing.assert_array_equal(part.faces, ref[part.name].faces)
            assert part.color == pytest.approx(np.array(G.COLORS[part.name]) / 255)


def test_glb_reader_applies_node_transforms_and_refuses_other_files():
    mesh = trimesh.creation.box(extents=(1.0, 2.0, 3.0))
    scene = trimesh.Scene()
    turn = trimesh.transformations.rotation_matrix(0.7, [0.3, -0.5, 0.8])
    turn[:3, 3] = (0.1, -0.2, 0.3)
    scene.add_geometry(mesh, node_name="box", geom_name="box", transform=turn)
    (part,) = read_glb(scene.export(file_type="glb"))
    np.testing.assert_allclose(part.vertices, trimesh.transform_points(mesh.vertices, turn), atol=1e-6)
    with pytest.raises(GlbError, match=r"not a binary glTF 2.0 file"):
        read_glb(b"PK\x03\x04" + bytes(40))
    with pytest.raises(GlbError, match="too short"):
        read_glb(b"glTF")


def test_viewer_and_recorder_share_the_shipped_meshes(tmp_path):
    from gyroviz.recording.foxglove_scene import mesh_glbs
    from gyroviz.viewer.body_meshes import device_meshes

    glbs, source = mesh_glbs()
    meshes, viewer_source = device_meshes()
    assert source == viewer_source == "gyroviz.assets"
    for body in BODIES:
        (tmp_path / f"{body}.glb").write_bytes(glbs[body])
        ref = G.load_glb(tmp_path / f"{body}.glb")        # trimesh reads what the recorder writes
        names = [n for n in G.BODIES[body] if n in ref]        # the file's node order
        tris = np.concatenate([ref[n].vertices[ref[n].faces].reshape(-1, 3) for n in names])
        np.testing.assert_allclose(meshes[body].positions, tris, atol=1e-12)


def test_device_json_agrees_with_trimesh_mass_properties_of_the_glb_files(exported, capsys):
    assert main(["device", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    materials = {p.name: p.material for p in G.build_parts().values()}
    moments = {}
    for body in ("gimbal", "plate"):
        total_I, total_m = np.zeros((3, 3)), 0.0
        for name, mesh in G.load_glb(exported / f"{body}.glb").items():
            mesh.density = DENSITY[materials[name]]
            total_I += mesh.moment_inertia_frame(np.eye(4))   # trimesh's own parallel-axis move to O
            total_m += mesh.mass
        moments[body] = np.diag(total_I)
        assert report["masses_kg"][body] == pytest.approx(total_m, rel=1e-5)
    I, d = report["inertia_kg_m2"], report["nondimensional"]
    np.testing.assert_allclose([I["Ix"], I["Iy"], I["Iz"]], moments["gimbal"], rtol=1e-5)
    np.testing.assert_allclose([I["Jx"], I["Jy"], I["Jz"]], moments["plate"], rtol=1e-5)
    (Ix, Iy, Iz), (Jx, Jy, Jz) = moments["gimbal"], moments["plate"]
    assert d["j3"] == pytest.approx((Jx + Jy - Jz) / Jy, rel=1e-4)
    assert d["j2"] == pytest.approx((Jz - Jx - Jy) / (Ix + Jx), rel=1e-4)
    assert d["j1"] == pytest.approx((Iz + Jz - Iy - Jy) / (Ix + Jx), rel=1e-4)
    assert report["params"] == G.device_params().to_dict()


def test_mesh_command_accepts_a_geometry_file(tmp_path, capsys):
    path = tmp_path / "g.toml"
    path.write_text("[geometry]\nproof_mass_height = 0\n")
    assert main(["mesh", "--geometry", str(path), "--out", str(tmp_path / "o")]) == 0
    assert "proof_mass" not in G.load_glb(tmp_path / "o" / "plate.glb")
    assert not list((tmp_path / "o").glob("*.part"))
