"""Cheaper visual meshes for rendering: quadric edge-collapse simplification (``fast-simplification``)
of a model's visual-only meshes, either written back into a compiled model's mesh arrays
(``simplify_visual_meshes``) or, before a compile, as simplified mesh files that the model's MJCF
names instead of the originals (``with_simplified_visual_meshes``), so the compiled model, MuJoCo's
asset cache and the compile itself never hold the full meshes.

Software GL (OSMesa / llvmpipe) pays per triangle, so a LIBERO scene (~280k visible triangles) costs
about the same at 64 px as at 224 px. Only meshes that no colliding geom uses are touched (nothing
physical reads them: robosuite's scenes take inertia from group-0 geoms only), so a simulated model can be
simplified for drawing. Simplifying a model again changes nothing.
Vertices stay in the mesh frame (metres); normals are recomputed per face corner with a crease angle,
texture seams are kept as borders.
"""

from __future__ import annotations

import functools
import hashlib
import os
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import mujoco
import numpy as np

from .._assets import cache_folder

CREASE_DEGREES = 60.0  # corners of faces turned further apart than this keep separate normals
_WELD_DECIMALS = 7  # vertices closer than 1e-7 (mesh units) are one vertex before simplifying


_SIMPLIFIED: dict[tuple[bytes, int], tuple] = {}  # mesh content digest, budget -> simplify_mesh's result
_FILES: dict[tuple, Path | None] = {}  # source path, size, mtime, scale, budget -> simplified_mesh_file's result
_WRITTEN: set[tuple[bytes, int]] = set()  # content digests (and budgets) of meshes as simplify_visual_meshes left them
_ARRAYS = ("P", "faces", "normals", "normal_faces", "uv", "uv_faces")  # simplify_mesh's result, by name
_FORMAT = 1  # of the files in simplified_meshes/: raise it when simplify_mesh's result changes


@functools.cache
def _fast_simplification_version() -> str:
    from importlib.metadata import version

    return version("fast-simplification")


def _simplified_meshes_dir() -> Path:
    """Where simplified meshes are kept between processes: ``default_cache_dir()/simplified_meshes``, one
    folder per format and fast-simplification version (made if missing)."""
    return cache_folder(f"simplified_meshes/format{_FORMAT}_fast-simplification{_fast_simplification_version()}")


def _cached_simplification(digest: bytes, max_triangles: int, parts: list[np.ndarray]) -> tuple:
    """``simplify_mesh`` of the mesh ``parts`` (vertices, faces[, uv, uv faces]) whose content digest is
    ``digest``: from this process's cache, else from the disk cache (written by any process, atomically),
    else computed and written there."""
    key = (digest, max_triangles)
    if key in _SIMPLIFIED:
        return _SIMPLIFIED[key]
    path = _simplified_meshes_dir() / f"{digest.hex()}_{max_triangles}.npz"
    try:
        with np.load(path) as stored:
            result = tuple(stored[name] if name in stored else None for name in _ARRAYS)
    except (OSError, ValueError, zipfile.BadZipFile):  # not there yet (or unreadable): compute it
        verts, faces, *uv = parts
        result = simplify_mesh(verts.astype(np.float64), faces, max_triangles, *uv)
        partial = path.with_name(f".{path.stem}.{os.getpid()}.npz")
        np.savez(partial, **{name: a for name, a in zip(_ARRAYS, result) if a is not None})
        os.replace(partial, path)
    _SIMPLIFIED[key] = result
    return result


def simplify_mesh(V: np.ndarray, F: np.ndarray, max_triangles: int, T: np.ndarray | None = None, TF: np.ndarray | None = None):
    """Simplify one triangle mesh to ``max_triangles`` faces, or as close as its borders allow.

    Args:
        V (n, 3) vertices, F (m, 3) faces; T (k, 2) texture coordinates with faces TF (m, 3), or None.
        A textured mesh is welded per (position, texture coordinate), so its texture seams are borders
        that the simplification keeps; each new vertex takes the mean texture coordinate of the
        vertices collapsed into it.

    Returns:
        (P (n', 3), faces (m', 3), normals (r, 3), normal faces (m', 3), uv (s, 2) or None, uv faces (m', 3) or None).
    """
    import fast_simplification

    corners = V[F].reshape(-1, 3) if T is None else np.concatenate([V[F].reshape(-1, 3), T[TF].reshape(-1, 2)], axis=1)
    welded, inverse = np.unique(np.round(corners, _WELD_DECIMALS), axis=0, return_inverse=True)
    Fw = inverse.reshape(F.shape)
    X = welded[:, :3]
    doubled_area = np.linalg.norm(np.cross(X[Fw[:, 1]] - X[Fw[:, 0]], X[Fw[:, 2]] - X[Fw[:, 0]]), axis=1)
    Fw = Fw[doubled_area > 1e-12 * max(float(np.ptp(X, axis=0).max()), 1e-9) ** 2]  # degenerate faces draw nothing
    if T is None:
        P, Fs = fast_simplification.simplify(welded, Fw, target_count=max_triangles, agg=7.0)
        Fs = Fs.astype(np.int32)
        return (P.astype(np.float32), Fs, *_corner_normals(P, Fs), None, None)
    P, Fs, collapses = fast_simplification.simplify(welded[:, :3], Fw, target_count=max_triangles, agg=7.0,
                                                    preserve_border=True, return_collapses=True)
    Fs = Fs.astype(np.int32)
    normals, normal_faces = _corner_normals(P, Fs)
    _, _, mapping = fast_simplification.replay_simplification(welded[:, :3], Fw, collapses)
    used = mapping >= 0  # vertices of no face map nowhere
    count = np.maximum(np.bincount(mapping[used], minlength=len(P)), 1)
    uv = np.stack([np.bincount(mapping[used], welded[used, 3 + k], minlength=len(P)) / count for k in range(2)], axis=1)
    return P.astype(np.float32), Fs, normals, normal_faces, uv.astype(np.float32), Fs


def _dedupe(rows: np.ndarray, face_shape) -> tuple[np.ndarray, np.ndarray]:
    unique, inverse = np.unique(rows.astype(np.float32), axis=0, return_inverse=True)
    return unique, inverse.reshape(face_shape).astype(np.int32)


def _corner_normals(P: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per face corner: the area-weighted mean normal of the faces at its vertex that turn at most
    ``CREASE_DEGREES`` from its own face (smooth surfaces stay smooth, edges stay sharp)."""
    weighted = np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]])
    unit = weighted / np.maximum(np.linalg.norm(weighted, axis=1, keepdims=True), 1e-30)
    corner_vertex, corner_face = F.reshape(-1), np.repeat(np.arange(len(F)), 3)
    order = np.argsort(corner_vertex, kind="stable")
    counts = np.bincount(corner_vertex, minlength=len(P))
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    degree = counts[corner_vertex]
    pair_corner = np.repeat(np.arange(len(corner_vertex)), degree)
    offsets = np.arange(len(pair_corner)) - np.repeat(np.cumsum(degree) - degree, degree)
    pair_face = corner_face[order][starts[corner_vertex][pair_corner] + offsets]
    keep = np.einsum("ij,ij->i", unit[pair_face], unit[corner_face[pair_corner]]) >= np.cos(np.radians(CREASE_DEGREES))
    normals = np.zeros((len(corner_vertex), 3))
    for axis in range(3):
        normals[:, axis] = np.bincount(pair_corner[keep], weighted[pair_face[keep], axis], minlength=len(corner_vertex))
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-30)
    return _dedupe(normals, F.shape)


def _mesh_parts(model: mujoco.MjModel, i: int) -> list[np.ndarray]:
    """Mesh ``i``'s vertices and faces, and its texture coordinates and their faces when it has them."""
    fa, nf, va = model.mesh_faceadr[i], int(model.mesh_facenum[i]), model.mesh_vertadr[i]
    parts = [model.mesh_vert[va : va + model.mesh_vertnum[i]], model.mesh_face[fa : fa + nf]]
    ta, nt = model.mesh_texcoordadr[i], int(model.mesh_texcoordnum[i])
    if ta >= 0 and nt > 0:
        parts += [model.mesh_texcoord[ta : ta + nt], model.mesh_facetexcoord[fa : fa + nf]]
    return parts


def _digest(parts: list[np.ndarray]) -> bytes:
    return hashlib.blake2b(b"".join(a.tobytes() for a in parts)).digest()


def visual_only_meshes(model: mujoco.MjModel) -> np.ndarray:
    """Indices of meshes drawn only by geoms that collide with nothing (contype = conaffinity = 0)."""
    is_mesh = model.geom_type == mujoco.mjtGeom.mjGEOM_MESH
    used = np.unique(model.geom_dataid[is_mesh])
    colliding = np.unique(model.geom_dataid[is_mesh & ((model.geom_contype | model.geom_conaffinity) != 0)])
    return np.setdiff1d(used, colliding)


def from_simplified_file(model: mujoco.MjModel, i: int) -> bool:
    """Whether mesh ``i`` was compiled from a file ``simplified_mesh_file`` wrote (simplified already)."""
    at = int(model.mesh_pathadr[i])
    return at >= 0 and model.paths[at:].split(b"\0", 1)[0].decode().startswith(str(_simplified_meshes_dir()))


def simplified_mesh_file(source: Path, scale: tuple[float, float, float], max_triangles: int) -> Path | None:
    """An OBJ file of the mesh file ``source``, as a model that scales it by ``scale`` compiles it,
    simplified as ``simplify_visual_meshes`` would simplify that compiled mesh (the same digest, so the
    same result), or None when the mesh has no more faces than ``max_triangles`` or simplifying removes
    none. The file is in the source's own units and frame, so the model's ``scale`` and geom poses stay
    right, and the compiled mesh is the one ``simplify_visual_meshes`` would leave, up to rounding.
    Written once per machine into the simplified meshes folder (atomically), keyed by the source's
    path, size and modification time, the scale and the budget; a file MuJoCo cannot compile alone is
    left as it is (None)."""
    stat = source.stat()
    key = (str(source), stat.st_size, stat.st_mtime_ns, tuple(scale), max_triangles)
    if key in _FILES:
        return _FILES[key]
    stem = hashlib.blake2b(repr(key).encode(), digest_size=16).hexdigest()
    obj, unchanged = _simplified_meshes_dir() / f"{stem}.obj", _simplified_meshes_dir() / f"{stem}.unchanged"
    if not obj.exists() and not unchanged.exists():
        _write_simplified_file(source, np.asarray(scale, dtype=np.float64), max_triangles, obj, unchanged)
    _FILES[key] = obj if obj.exists() else None
    return _FILES[key]


def _write_simplified_file(source: Path, scale: np.ndarray, max_triangles: int, obj: Path, unchanged: Path) -> None:
    spec = mujoco.MjSpec()
    spec.compiler.inertiagrouprange = [0, 0]  # as robosuite compiles: the drawn geom has no inertia
    spec.add_mesh(name="mesh", file=str(source), scale=scale.tolist())
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname="mesh", contype=0, conaffinity=0, group=1)
    try:
        model = spec.compile()
    except ValueError:
        unchanged.touch()
        return
    nf, parts = int(model.mesh_facenum[0]), _mesh_parts(model, 0)
    P, Fs, N, NF, UV, UVF = _cached_simplification(_digest(parts), max_triangles, parts) if nf > max_triangles else (None,) * 6
    if Fs is None or len(Fs) >= nf:
        unchanged.touch()
        return
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, model.mesh_quat[0])
    R, p = R.reshape(3, 3), model.mesh_pos[0]  # the compiled mesh frame in the scaled file's: v = R v_mesh + p
    # MuJoCo multiplies a file's vertices and normals by the scale as it reads them, so divide it out
    normals = (N @ R.T) / scale
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-30)
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in (P @ R.T + p) / scale]
    lines += [f"vn {x:.9g} {y:.9g} {z:.9g}" for x, y, z in normals]
    if UV is None:
        lines += [f"f {a + 1}//{na + 1} {b + 1}//{nb + 1} {c + 1}//{nc + 1}" for (a, b, c), (na, nb, nc) in zip(Fs, NF)]
    else:
        lines += [f"vt {u:.9g} {1.0 - v:.9g}" for u, v in UV]  # MuJoCo flips an OBJ's v as it reads it
        lines += [" ".join(["f"] + [f"{v + 1}/{t + 1}/{n + 1}" for v, t, n in zip(*corners)]) for corners in zip(Fs, UVF, NF)]
    partial = obj.with_name(f".{obj.stem}.{os.getpid()}.obj")
    partial.write_text("\n".join(lines) + "\n")
    os.replace(partial, obj)


def _mesh_users(root: ElementTree.Element) -> tuple[set[str], set[str]]:
    """Names of the meshes that MJCF tree ``root`` draws only with explicitly non-colliding geoms
    (``contype="0" conaffinity="0"``), and of those any other element names (a colliding geom, a default)."""
    drawn, other = set(), set()
    for element in root.iter():
        if (name := element.get("mesh")) is not None:
            visual = element.tag == "geom" and element.get("contype") == "0" and element.get("conaffinity") == "0"
            (drawn if visual else other).add(name)
    return drawn - other, other


def without_unused_meshes(xml: str) -> str:
    """MJCF text ``xml`` without the named meshes nothing names (MuJoCo reads and compiles them all the same:
    LIBERO's floor arena declares a 181k-vertex living-room mesh whose geom is commented out)."""
    root = ElementTree.fromstring(xml)
    used = set().union(*_mesh_users(root))
    unused = [(asset, mesh) for asset in root.iter("asset") for mesh in asset.findall("mesh")
              if mesh.get("name") is not None and mesh.get("name") not in used]
    for asset, mesh in unused:
        asset.remove(mesh)
    return ElementTree.tostring(root, encoding="unicode") if unused else xml


def with_simplified_visual_meshes(xml: str, max_triangles: int) -> str:
    """MJCF text ``xml`` with each visual-only mesh (a mesh every referring geom of which has explicit
    ``contype="0" conaffinity="0"``) read from ``simplified_mesh_file`` instead of its own file. Meshes
    with relative paths or a reference frame, colliding or otherwise used meshes and small ones are
    left alone."""
    root = ElementTree.fromstring(xml)
    asset = root.find("asset")
    if asset is None:
        return xml
    visual_only, _ = _mesh_users(root)
    changed = False
    for mesh in asset.iter("mesh"):
        file = mesh.get("file")
        if mesh.get("name") in visual_only and file and os.path.isabs(file) and mesh.get("refpos") is None and mesh.get("refquat") is None:
            scale = tuple(float(v) for v in mesh.get("scale", "1 1 1").split())
            if (simplified := simplified_mesh_file(Path(file), scale, max_triangles)) is not None:
                mesh.set("file", str(simplified))
                mesh.attrib.pop("content_type", None)  # robosuite names an STL source's type; the copy is OBJ
                changed = True
    return ElementTree.tostring(root, encoding="unicode") if changed else xml


def simplify_visual_meshes(model: mujoco.MjModel, max_triangles: int) -> int:
    """Simplify, in place, every visual-only mesh of ``model`` with more than ``max_triangles`` faces
    (to that many, or as close as the mesh's borders and texture seams allow).
    A mesh whose simplified arrays would not fit its slots in the model is left as it is, and so is a
    mesh this function already simplified to that budget or one read from ``simplified_mesh_file``.
    Results are cached per mesh content, in the process (a rebuilt scene, LIBERO's hard reset, pays
    nothing) and on disk (the project's cache folder: a new process loads them, about 2 s saved on a
    LIBERO scene's first render). Returns the number of triangles removed."""
    removed = 0
    for i in visual_only_meshes(model):
        nf = int(model.mesh_facenum[i])
        if nf <= max_triangles or from_simplified_file(model, i):
            continue
        parts = _mesh_parts(model, i)
        digest = _digest(parts)
        if (digest, max_triangles) in _WRITTEN:
            continue
        P, Fs, N, NF, UV, UVF = _cached_simplification(digest, max_triangles, parts)
        textured = len(parts) == 4
        fits = len(P) <= model.mesh_vertnum[i] and len(N) <= model.mesh_normalnum[i] and len(Fs) < nf
        if textured:
            fits = fits and len(UV) <= model.mesh_texcoordnum[i]
        if not fits:
            continue
        fa, va, na, ta = model.mesh_faceadr[i], model.mesh_vertadr[i], model.mesh_normaladr[i], model.mesh_texcoordadr[i]
        k = len(Fs)
        model.mesh_vert[va : va + len(P)], model.mesh_vertnum[i] = P, len(P)
        model.mesh_face[fa : fa + k], model.mesh_facenum[i] = Fs, k
        model.mesh_normal[na : na + len(N)], model.mesh_normalnum[i] = N, len(N)
        model.mesh_facenormal[fa : fa + k] = NF
        if textured:
            model.mesh_texcoord[ta : ta + len(UV)], model.mesh_texcoordnum[i] = UV, len(UV)
            model.mesh_facetexcoord[fa : fa + k] = UVF
        _WRITTEN.add((_digest(_mesh_parts(model, i)), max_triangles))
        removed += nf - k
    return removed
