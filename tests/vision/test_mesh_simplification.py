"""Visual-mesh simplification (the ``fast`` render profile's meshes), of a compiled model or before the
compile as mesh files: a textured UV sphere keeps its shape, outward normals and texture
parametrisation; colliding meshes and the simulated model are left alone."""

import copy
from xml.etree import ElementTree

import mujoco
import numpy as np

from lerobot_skelwam.vision import mesh_simplification
from lerobot_skelwam.vision.mesh_simplification import simplify_visual_meshes, visual_only_meshes


def _uv_sphere(n_lat: int = 40, n_lon: int = 80):
    """Unit sphere, unwelded (three own vertices per face, as MuJoCo stores OBJ meshes), texture
    coordinates (longitude / 2 pi, latitude / pi) with a seam at longitude 0."""
    lat, lon = np.linspace(0, np.pi, n_lat + 1), np.linspace(0, 2 * np.pi, n_lon + 1)
    grid = np.stack(np.meshgrid(lat, lon, indexing="ij"), -1)
    xyz = np.stack([np.sin(grid[..., 0]) * np.cos(grid[..., 1]), np.sin(grid[..., 0]) * np.sin(grid[..., 1]), np.cos(grid[..., 0])], -1)
    uv = np.stack([grid[..., 1] / (2 * np.pi), grid[..., 0] / np.pi], -1)
    i, j = np.meshgrid(np.arange(n_lat), np.arange(n_lon), indexing="ij")
    quads = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)]
    tris = [quads[0], quads[1], quads[2], quads[0], quads[2], quads[3]]
    corners = np.stack([np.stack(t, -1) for t in tris], 2).reshape(-1, 2)  # (faces * 3, 2) grid indices
    return xyz[corners[:, 0], corners[:, 1]], uv[corners[:, 0], corners[:, 1]]


def _model() -> mujoco.MjModel:
    verts, uv = _uv_sphere()
    spec = mujoco.MjSpec()
    for name in ("visual", "collision"):
        spec.add_mesh(name=name, uservert=verts.reshape(-1).tolist(), usertexcoord=uv.reshape(-1).tolist(),
                      userface=np.arange(len(verts)).tolist(), userfacetexcoord=np.arange(len(verts)).tolist())
    body = spec.worldbody.add_body(name="ball")
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname="visual", contype=0, conaffinity=0, group=1)
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname="collision", group=0)
    return spec.compile()


def test_textured_sphere_keeps_shape_normals_and_texture_coordinates_and_collision_meshes_are_untouched():
    simulated = _model()
    model = copy.copy(simulated)
    visual, collision = model.mesh("visual").id, model.mesh("collision").id
    assert list(visual_only_meshes(model)) == [visual]
    before = int(model.mesh_facenum[visual])
    removed = simplify_visual_meshes(model, max_triangles=800)
    after = int(model.mesh_facenum[visual])
    assert removed == before - after and after <= 1200 and before >= 6000  # the seam is kept, so it may stay a little above

    fa, va = model.mesh_faceadr[visual], model.mesh_vertadr[visual]
    faces = model.mesh_face[fa : fa + after]
    # MuJoCo centres meshes on their volume: the sphere's centre is the mesh origin
    p = model.mesh_vert[va : va + model.mesh_vertnum[visual]].astype(np.float64)
    assert np.abs(np.linalg.norm(p, axis=1) - 1).max() < 0.03  # the vertices stay on the sphere

    na = model.mesh_normaladr[visual]
    normals = model.mesh_normal[na : na + model.mesh_normalnum[visual]][model.mesh_facenormal[fa : fa + after]]
    corners = p[faces]
    radial = corners / np.linalg.norm(corners, axis=-1, keepdims=True)
    assert np.einsum("fcd,fcd->fc", normals, radial).min() > 0.95  # smooth, outward normals

    ta = model.mesh_texcoordadr[visual]
    uv = model.mesh_texcoord[ta : ta + model.mesh_texcoordnum[visual]][model.mesh_facetexcoord[fa : fa + after]]
    latitude = np.arccos(np.clip(radial[..., 2], -1, 1)) / np.pi
    assert np.abs(uv[..., 1] - latitude).max() < 0.02  # the texture parametrisation follows the surface
    longitude = np.mod(np.arctan2(radial[..., 1], radial[..., 0]), 2 * np.pi) / (2 * np.pi)
    off_seam = (np.abs(radial[..., 1]) > 0.05).all(-1) | (radial[..., 0] < 0).all(-1)
    assert np.abs(uv[..., 0] - longitude)[off_seam].max() < 0.02
    assert np.abs(uv[..., 0].max(-1) - uv[..., 0].min(-1)).max() < 0.2  # no face spans the seam

    assert model.mesh_facenum[collision] == simulated.mesh_facenum[collision] == before
    assert np.array_equal(model.mesh_vert[model.mesh_vertadr[collision] :][: model.mesh_vertnum[collision]],
                          simulated.mesh_vert[simulated.mesh_vertadr[collision] :][: simulated.mesh_vertnum[collision]])
    assert simulated.mesh_facenum[visual] == before  # the copy was changed, not the simulated model


def test_a_new_process_reads_the_simplified_meshes_another_one_wrote(tmp_path, monkeypatch):
    """The first simplification writes each mesh's result to the cache folder; a process that has not
    simplified it yet (here: the in-process cache emptied) loads it from there, giving the same model
    arrays, and does not simplify again."""
    monkeypatch.setenv("SKELWAM_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(mesh_simplification, "_SIMPLIFIED", {})
    first = copy.copy(_model())
    removed = simplify_visual_meshes(first, max_triangles=800)
    assert removed > 0 and len(list((tmp_path / "simplified_meshes").rglob("*.npz"))) == 1

    monkeypatch.setattr(mesh_simplification, "_SIMPLIFIED", {})

    def simplify_again(*args, **kwargs):
        raise AssertionError("simplified again instead of read from the cache folder")

    monkeypatch.setattr(mesh_simplification, "simplify_mesh", simplify_again)
    second = copy.copy(_model())
    assert simplify_visual_meshes(second, max_triangles=800) == removed
    for name in ("mesh_vert", "mesh_face", "mesh_normal", "mesh_facenormal", "mesh_texcoord", "mesh_facetexcoord", "mesh_facenum"):
        assert np.array_equal(getattr(first, name), getattr(second, name)), name


def _world_corners(model: mujoco.MjModel, geom: int) -> dict[str, np.ndarray]:
    """Geom ``geom``'s mesh per face corner in the world frame: positions (m), normals, texture coordinates."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    i = model.geom_dataid[geom]
    fa, nf = model.mesh_faceadr[i], model.mesh_facenum[i]
    R, p = data.geom_xmat[geom].reshape(3, 3), data.geom_xpos[geom]
    verts = model.mesh_vert[model.mesh_vertadr[i] :][: model.mesh_vertnum[i]].astype(np.float64) @ R.T + p
    normals = model.mesh_normal[model.mesh_normaladr[i] :][: model.mesh_normalnum[i]] @ R.T
    uv = model.mesh_texcoord[model.mesh_texcoordadr[i] :][: model.mesh_texcoordnum[i]]
    return {"position": verts[model.mesh_face[fa : fa + nf]], "normal": normals[model.mesh_facenormal[fa : fa + nf]],
            "uv": uv[model.mesh_facetexcoord[fa : fa + nf]]}


def test_a_scene_compiled_from_simplified_mesh_files_draws_what_simplifying_it_in_place_draws(tmp_path, monkeypatch):
    """``with_simplified_visual_meshes`` points a visual-only mesh (non-uniformly scaled) at a simplified
    OBJ copy: compiled, its faces lie where ``simplify_visual_meshes`` puts them in the model compiled
    from the original (same normals and texture coordinates); the colliding mesh of the same file, the
    masses and the inertias are the original's; the in-place pass then finds nothing left to do."""
    monkeypatch.setenv("SKELWAM_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(mesh_simplification, "_SIMPLIFIED", {})
    monkeypatch.setattr(mesh_simplification, "_FILES", {})
    verts, uv = _uv_sphere()
    source = tmp_path / "sphere.obj"
    faces = "\n".join(f"f {3 * k + 1}/{3 * k + 1} {3 * k + 2}/{3 * k + 2} {3 * k + 3}/{3 * k + 3}" for k in range(len(verts) // 3))
    source.write_text("\n".join([*(f"v {x} {y} {z}" for x, y, z in verts), *(f"vt {u} {v}" for u, v in uv), faces]) + "\n")
    xml = f"""<mujoco><compiler inertiagrouprange="0 0"/>
      <asset><mesh name="visual" file="{source}" scale="0.3 0.2 0.25"/><mesh name="collision" file="{source}" scale="0.3 0.2 0.25"/></asset>
      <worldbody><body name="ball" pos="0.1 0.2 0.3" quat="0.9 0.1 0.3 0.2"><freejoint/>
        <geom name="drawn" type="mesh" mesh="visual" contype="0" conaffinity="0" group="1" pos="0.01 0 0.02"/>
        <geom name="solid" type="mesh" mesh="collision" group="0"/></body></worldbody></mujoco>"""
    rewritten = mesh_simplification.with_simplified_visual_meshes(xml, max_triangles=800)
    files = {m.get("name"): m.get("file") for m in ElementTree.fromstring(rewritten).iter("mesh")}
    assert files["collision"] == str(source) and files["visual"] != str(source) and files["visual"].endswith(".obj")

    in_place = mujoco.MjModel.from_xml_string(xml)
    removed = simplify_visual_meshes(in_place, max_triangles=800)
    from_files = mujoco.MjModel.from_xml_string(rewritten)
    assert removed > 0 and simplify_visual_meshes(from_files, max_triangles=800) == 0
    drawn, solid = in_place.geom("drawn").id, in_place.geom("solid").id
    assert from_files.mesh_facenum[from_files.geom_dataid[drawn]] == in_place.mesh_facenum[in_place.geom_dataid[drawn]] < len(verts) // 3
    a, b = _world_corners(in_place, drawn), _world_corners(from_files, drawn)
    assert np.abs(a["position"] - b["position"]).max() < 1e-6
    assert np.abs(a["normal"] - b["normal"]).max() < 1e-5
    assert np.abs(a["uv"] - b["uv"]).max() < 1e-6
    assert np.array_equal(_world_corners(in_place, solid)["position"], _world_corners(from_files, solid)["position"])
    for name in ("body_mass", "body_inertia", "body_ipos", "body_iquat"):
        assert np.array_equal(getattr(in_place, name), getattr(from_files, name)), name


def test_meshes_nothing_names_are_dropped_before_the_compile_and_nothing_else_changes(tmp_path):
    """``without_unused_meshes`` drops the meshes no element names (as LIBERO's floor arena declares one
    whose geom is commented out) and keeps those a geom or a default class names: the compiled model
    holds only the used meshes' vertices, and its bodies, geoms and kept meshes are the original's."""
    verts, _ = _uv_sphere(8, 16)
    source = tmp_path / "ball.obj"
    faces = "\n".join(f"f {3 * k + 1} {3 * k + 2} {3 * k + 3}" for k in range(len(verts) // 3))
    source.write_text("\n".join([*(f"v {x} {y} {z}" for x, y, z in verts), faces]) + "\n")
    xml = f"""<mujoco><asset><mesh name="drawn" file="{source}"/><mesh name="by_default" file="{source}" scale="2 2 2"/>
        <mesh name="unused" file="{source}" scale="3 3 3"/></asset>
      <default><default class="shell"><geom type="mesh" mesh="by_default"/></default></default>
      <worldbody><body name="a" pos="0 0 1"><freejoint/><geom type="mesh" mesh="drawn"/><geom class="shell" pos="0 0 0.5"/></body>
      </worldbody></mujoco>"""
    kept = mesh_simplification.without_unused_meshes(xml)
    assert [m.get("name") for m in ElementTree.fromstring(kept).iter("mesh")] == ["drawn", "by_default"]
    assert mesh_simplification.without_unused_meshes(kept) == kept
    original, lighter = mujoco.MjModel.from_xml_string(xml), mujoco.MjModel.from_xml_string(kept)
    assert (original.nmesh, lighter.nmesh) == (3, 2) and lighter.nmeshvert == original.nmeshvert * 2 // 3
    for name in ("body_mass", "body_inertia", "body_ipos", "body_iquat", "geom_pos", "geom_size", "geom_dataid"):
        assert np.array_equal(getattr(original, name), getattr(lighter, name)), name
    assert np.array_equal(original.mesh_vert[: lighter.nmeshvert], lighter.mesh_vert)
