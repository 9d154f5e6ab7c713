"""Canonical views rendered in real LIBERO-Cross10 scenes (MuJoCo through robosuite)."""

import copy
import struct
import zlib

import cv2
import mujoco
import numpy as np
import pytest
import torch

from lerobot_skelwam._assets import libero_assets_with_small_textures
from lerobot_skelwam.exceptions import CacheDirError
from lerobot_skelwam.envs.cross10_tasks import select_tasks
from lerobot_skelwam.envs.libero_cross10 import AGENT_VIEW, WRIST_VIEW, LiberoCross10Env
from lerobot_skelwam.vision import PinholeCamera, draw_centerline
from lerobot_skelwam.vision.camera import R_MUJOCO_OPENCV, T_TCP_WRIST_CAMERA
from lerobot_skelwam.vision.mesh_simplification import visual_only_meshes
from lerobot_skelwam.vision.render_profile import RENDER_PROFILES, downsample_textures

TASK = "cross_spatial_0"


def _env(robot, **kw):
    env = LiberoCross10Env(robot, select_tasks(TASK)[0], action_type="native", observation_mode="both", hard_reset=False, **kw)
    env.reset()
    return env


@pytest.fixture(scope="module")
def ur5e():
    """Rendered exactly as LIBERO renders (the ``libero`` profile), to compare with robosuite's own renders."""
    env = _env("ur5e", render_profile="libero")
    yield env
    env.close()


@pytest.fixture(scope="module")
def ur5e_fast():
    env = _env("ur5e")  # the default profile
    yield env
    env.close()


def _robosuite_context(env):
    """robosuite's own offscreen render context (the env does not build it), as robosuite sets it up for LIBERO."""
    from robosuite.utils.binding_utils import MjRenderContextOffscreen

    if env.sim._render_context_offscreen is None:
        MjRenderContextOffscreen(env.sim, device_id=-1)
        env.sim._render_context_offscreen.vopt.geomgroup[0], env.sim._render_context_offscreen.vopt.geomgroup[1] = 0, 1
    env.sim._render_context_offscreen.gl_ctx.make_current()
    return env.sim._render_context_offscreen


def _T_world_tcp(env) -> np.ndarray:
    p, R = env.tcp_pose_world()
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


def _camera_in_tcp(env) -> np.ndarray:
    d = env.sim.data._data
    mujoco.mj_kinematics(env.sim.model._model, d)  # MuJoCo's poses are from before the last substep, the TCP is FK of now
    T_cam = np.eye(4)
    T_cam[:3, :3], T_cam[:3, 3] = d.cam(WRIST_VIEW).xmat.reshape(3, 3) @ R_MUJOCO_OPENCV, d.cam(WRIST_VIEW).xpos
    return np.linalg.inv(_T_world_tcp(env)) @ T_cam


def _robosuite_robot_segmentation(env, camera: str) -> np.ndarray:
    """robosuite's own segmentation pass (its render context, its robot/mount/gripper instances); the
    pixel decoding is done here in int64 (robosuite 1.4's uint8 arithmetic overflows under NumPy 2)."""
    sim, context = env.sim, _robosuite_context(env)
    h, w = env.observation_height, env.observation_width
    context.render(w, h, camera_id=sim.model.camera_name2id(camera), segmentation=True)
    rgb = np.empty((h, w, 3), np.uint8)
    mujoco.mjr_readPixels(rgb=rgb, depth=None, viewport=mujoco.MjrRect(0, 0, w, h), con=context.con)
    segid = rgb[..., 0].astype(np.int64) + (rgb[..., 1].astype(np.int64) << 8) + (rgb[..., 2].astype(np.int64) << 16)
    geom_of_segid = np.full(context.scn.ngeom + 1, -1)
    for i in range(context.scn.ngeom):
        g = context.scn.geoms[i]
        if g.segid != -1 and g.objtype == mujoco.mjtObj.mjOBJ_GEOM:
            geom_of_segid[g.segid + 1] = g.objid
    geoms = geom_of_segid[np.where(segid <= context.scn.ngeom, segid, 0)]
    robot = env._env.env.robots[0].robot_model
    instances = {robot.name, *(m.name for m in robot.models)}
    robot_geoms = [g for g, inst in env._env.env.model.geom_ids_to_instances.items() if inst in instances]
    return np.isin(geoms, robot_geoms)[::-1]  # OpenGL rows are bottom-up


def _marker_pixels(env, points: np.ndarray) -> np.ndarray:
    """Pixel centroids (N, 2) of 4 mm spheres at ``points`` (N, 3) rendered by MuJoCo in the external
    camera (robot hidden), one at a time."""
    views, data = env._ensure_views(), env.sim.data._data
    out = []
    for p in points:
        views._update(data, AGENT_VIEW, hide_robot=True)
        scene = views.renderer.scene
        mujoco.mjv_initGeom(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_SPHERE, np.array([0.004, 0, 0]), p,
                            np.eye(3).reshape(9), np.array([1, 0, 1, 1], np.float32))
        scene.geoms[scene.ngeom].emission = 1.0
        scene.ngeom += 1
        with_marker = views.renderer.render().astype(int)
        without = views.render(data, AGENT_VIEW, hide_robot=True).astype(int)
        v, u = np.nonzero(np.abs(with_marker - without).sum(-1) > 30)
        assert len(u) >= 4, f"marker at {p} not visible"
        out.append([u.mean(), v.mean()])
    return np.array(out)


def test_wrist_camera_is_libero_pandas_eye_in_hand_and_every_target_carries_it(ur5e):
    panda = _env("panda", cameras=False)
    try:
        assert np.abs(_camera_in_tcp(panda) - T_TCP_WRIST_CAMERA).max() < 1e-3
    finally:
        panda.close()
    assert np.abs(_camera_in_tcp(ur5e) - T_TCP_WRIST_CAMERA).max() < 1e-5  # the model file's float precision


def test_free_canonical_wrist_camera_renders_like_the_scene_camera(ur5e):
    """The GL camera set from a pinhole pose reproduces MuJoCo's own fixed camera (same pose and fovy)."""
    views, data = ur5e._ensure_views(), ur5e.sim.data._data
    free = views.render(data, PinholeCamera.canonical_wrist(_T_world_tcp(ur5e), 224, 224))
    fixed = views.render(data, WRIST_VIEW)
    assert np.abs(free.astype(int) - fixed.astype(int)).mean() < 0.5


def test_observed_layouts_native_as_robosuite_renders_canonical_turned(ur5e):
    """Native keys are robosuite's own camera renders (LIBERO's bottom-up rows); canonical keys are
    turned by 180 degrees, so that LeRobot's LIBERO processor hands them to the policy upright."""
    obs = ur5e._observation()["pixels"]
    upright = ur5e.images()
    _robosuite_context(ur5e)
    for camera, key in ur5e.camera_name_mapping.items():
        theirs = ur5e.sim.render(camera_name=camera.removesuffix("_image"), width=224, height=224)
        differ = np.abs(obs[key].astype(int) - theirs.astype(int)).max(-1) > 1  # two GL contexts: a few edge pixels
        assert differ.mean() < 1e-3, (key, differ.sum())
    for key in ("external", "wrist"):
        assert np.array_equal(obs[key], upright[key][::-1, ::-1])


def test_drawn_skeleton_lands_within_a_pixel_of_mujocos_projection(ur5e):
    points = ur5e.centerline_world()
    camera = ur5e._ensure_views().external_pinhole(ur5e.sim.data._data)
    uv, depth = camera.project(points)
    inside = (depth > 0) & (uv[:, 0] > 3) & (uv[:, 0] < 220) & (uv[:, 1] > 3) & (uv[:, 1] < 220)
    assert inside.sum() >= 3
    err = np.linalg.norm(_marker_pixels(ur5e, points[inside]) - uv[inside], axis=1)
    assert err.max() < 1.0, err
    # the TCP sample is MuJoCo's grip site; the drawn discs sit at the projected samples
    grip = ur5e.sim.data._data.site("gripper0_grip_site").xpos
    assert np.linalg.norm(points[-1] - grip) < 1e-6
    external = ur5e.images()["external"]
    for u, v in np.round(uv[inside]).astype(int):
        assert np.abs(external[v, u].astype(int) - (255, 255, 255)).max() < 60 or external[v, u, 0] > 200


@pytest.mark.parametrize(("profile", "min_iou"), [("libero", 0.98), ("fast", 0.96)])
def test_mask_matches_robosuites_segmentation_and_no_robot_pixel_survives(profile, min_iou, ur5e, ur5e_fast):
    """robosuite segments LIBERO's full meshes (the ``libero`` env, in the same paired trial's state): the
    same geometry under ``libero``, simplified silhouettes (a pixel off along the edges) under ``fast``,
    whose own renders the mask must still clear."""
    env = ur5e if profile == "libero" else ur5e_fast
    for e in {ur5e, env}:
        e.reset(options={"trial": 0})
    views, data = env._ensure_views(), env.sim.data._data
    mine = views.robot_mask(data, AGENT_VIEW)
    theirs = _robosuite_robot_segmentation(ur5e, AGENT_VIEW)
    iou = (mine & theirs).sum() / (mine | theirs).sum()
    assert mine.sum() > 1000 and iou >= min_iou, iou

    images = env.images()
    hidden = views.render(data, AGENT_VIEW, hide_robot=True).astype(int)
    dilated = cv2.dilate(mine.astype(np.uint8), np.ones((7, 7), np.uint8)).astype(bool)
    skeleton = np.abs(draw_centerline(np.zeros((224, 224, 3), np.uint8), *views.external_pinhole(data).project(env.centerline_world()))).sum(-1) > 0
    off_skeleton = dilated & ~cv2.dilate(skeleton.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    canonical, native = images["external"].astype(int), images["image"].astype(int)
    assert np.abs(canonical - hidden)[off_skeleton].max() == 0
    assert np.abs(native - hidden)[mine & off_skeleton].sum(-1).mean() > 30  # the robot was there to remove


@pytest.mark.slow
def test_two_arms_at_the_same_tcp_pose_give_the_same_canonical_views(ur5e_fast):
    """UR5e and Kinova Gen3 start at the Panda's TCP pose in the same scene and paired trial."""
    ur5e, other = ur5e_fast, _env("kinova_gen3")
    try:
        T_a, T_b = _T_world_tcp(ur5e), _T_world_tcp(other)
        assert np.linalg.norm(T_a[:3, 3] - T_b[:3, 3]) < 1e-3 and np.abs(T_a[:3, :3] - T_b[:3, :3]).max() < 1e-2
        a, b = ur5e.images(), other.images()
        # natively they differ (the arms' links), though both wrist cameras see the same shared jaw
        assert np.abs(a["image"].astype(int) - b["image"].astype(int)).mean() > 1.0
        wrist = np.abs(a["wrist"].astype(int) - b["wrist"].astype(int))
        assert wrist.mean() < 1.0 and np.mean(wrist.max(-1) > 40) < 0.01, wrist.mean()

        external = np.abs(a["external"].astype(int) - b["external"].astype(int)).max(-1) > 10
        views = ur5e._ensure_views()
        camera = views.external_pinhole(ur5e.sim.data._data)
        drawn = np.zeros((224, 224, 3), np.uint8)
        for env in (ur5e, other):
            drawn = draw_centerline(drawn, *camera.project(env.centerline_world()))
        along = cv2.dilate((drawn.sum(-1) > 0).astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
        assert external.any() and not (external & ~along).any()
    finally:
        other.close()


def test_render_is_the_observed_external_view_and_follows_the_state(ur5e, monkeypatch):
    """lerobot-eval renders after every step: the env hands back the observation's external view
    (canonical in this mode) without rendering again, the picture a fresh render of that state draws."""
    obs, _ = ur5e.reset()
    views, renders = ur5e._ensure_views(), []
    real = views.external_view
    monkeypatch.setattr(views, "external_view", lambda *a, **k: renders.append(1) or real(*a, **k))
    before = ur5e.render()
    assert np.array_equal(before, obs["pixels"]["external"][::-1, ::-1]) and not renders
    ur5e._shown = None  # no observation to reuse: rendered afresh, the same picture
    assert np.array_equal(ur5e.render(), before) and len(renders) == 1
    target = np.concatenate([ur5e.measured_configuration().numpy() + [0.3, 0, 0, 0, 0, 0], [1.0]])
    for _ in range(5):
        obs, *_ = ur5e.step(target)
    after = ur5e.render()
    assert np.array_equal(after, obs["pixels"]["external"][::-1, ::-1]) and not np.array_equal(after, before)
    ur5e._shown = None
    assert np.array_equal(ur5e.render(), after)


def _collision_meshes(model: mujoco.MjModel) -> list[np.ndarray]:
    """The vertices (mesh frame, m) of every mesh that is not visual-only."""
    visual = set(visual_only_meshes(model).tolist())
    return [model.mesh_vert[model.mesh_vertadr[i] : model.mesh_vertadr[i] + model.mesh_vertnum[i]]
            for i in range(model.nmesh) if i not in visual]


def test_fast_profile_renders_the_scene_within_grey_levels_of_libero_from_fewer_triangles(ur5e, ur5e_fast):
    """The default ``fast`` profile: the same state drawn from simplified meshes and smaller textures,
    without reflections or MSAA, stays within a few grey levels of LIBERO's own rendering. The profile
    prepares the simulated model itself, no copy, once: only what is drawn changes, so the collision
    meshes are LIBERO's and both models simulate the same state alike, bit for bit."""
    for env in (ur5e, ur5e_fast):  # the same paired trial's scene
        env.reset(options={"trial": 0})
    fast, libero = ur5e_fast.images(), ur5e.images()
    for key in fast:
        diff = np.abs(fast[key].astype(int) - libero[key].astype(int))
        assert diff.mean() < 5.0 and np.mean(diff.max(-1) > 60) < 0.03, (key, diff.mean())
    drawn, full = ur5e_fast.sim.model._model, ur5e.sim.model._model
    assert ur5e_fast._ensure_views().model is drawn
    visual = visual_only_meshes(full)  # the drawn ones (collision meshes sit in the hidden group 0)
    assert full.mesh_facenum[visual].sum() > 4 * drawn.mesh_facenum[visual].sum()
    budget = RENDER_PROFILES["fast"].max_mesh_triangles
    over = visual[full.mesh_facenum[visual] > budget]
    # a few meshes stop short of the budget (their borders and seams are kept), none grows
    assert np.median(drawn.mesh_facenum[over]) <= budget and (drawn.mesh_facenum <= full.mesh_facenum).all()
    assert drawn.vis.quality.offsamples == 0 and full.vis.quality.offsamples > 0
    assert all(np.array_equal(a, b) for a, b in zip(_collision_meshes(drawn), _collision_meshes(full), strict=True))
    faces = drawn.mesh_facenum.copy()  # some stopped above the budget: a second renderer of the model leaves them
    RENDER_PROFILES["fast"].prepare(drawn)
    assert np.array_equal(drawn.mesh_facenum, faces)
    # the arm let go (no torque) from the same state in both models falls through the same contacts
    state, runs = ur5e_fast.sim.data._data, []
    for model in (full, drawn):
        data = mujoco.MjData(model)
        for field in ("qpos", "qvel", "act", "qacc_warmstart", "mocap_pos", "mocap_quat"):
            getattr(data, field)[:] = getattr(state, field)
        mujoco.mj_step(model, data, nstep=200)
        runs.append(data)
    assert np.abs(runs[0].qpos - state.qpos).max() > 0.3 and runs[0].ncon > 50
    assert np.array_equal(runs[0].qpos, runs[1].qpos) and np.array_equal(runs[0].qvel, runs[1].qvel)


def _textures(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    return {model.texture(i).name: model.tex_data[model.tex_adr[i] : model.tex_adr[i] + model.tex_width[i] * model.tex_height[i]
                                                  * model.tex_nchannel[i]] for i in range(model.ntex)}


def test_fast_profile_builds_its_scene_from_shrunk_textures_that_draw_what_the_full_ones_shrunk_draw(ur5e, ur5e_fast):
    """The ``fast`` scene is compiled from LIBERO's assets with their textures already shrunk to the profile's
    size (``libero_assets_with_small_textures``): a ninth of the texture memory, the same physics, and
    textures identical, byte for byte, to the full ones shrunk after compiling (what the profile drew before)."""
    full, small = ur5e.sim.model._model, ur5e_fast.sim.model._model
    assert small.tex_data.nbytes < full.tex_data.nbytes / 8
    assert np.array_equal(small.body_mass, full.body_mass)
    shrunk = copy.copy(full)
    downsample_textures(shrunk, RENDER_PROFILES["fast"].max_texture_size)
    drawn, expected = _textures(ur5e_fast._ensure_views().model), _textures(shrunk)
    assert drawn.keys() == expected.keys() and all(np.array_equal(drawn[k], expected[k]) for k in drawn)


def test_shrunk_asset_tree_links_what_it_keeps_and_shrunk_textures_keep_their_colour_space(tmp_path, monkeypatch):
    """A tree of one large sRGB texture, one small texture and a scene reaching it through ``..``: the copy
    shrinks the large one (its sRGB chunk kept, so MuJoCo reads the same colour space), links the rest,
    and is built once; a cache folder that cannot be written is one clear error."""
    monkeypatch.setenv("SKELWAM_CACHE_DIR", str(tmp_path / "cache"))
    root = tmp_path / "assets"
    (root / "scenes").mkdir(parents=True)
    (root / "textures").mkdir()
    rng = np.random.default_rng(0)
    _, png = cv2.imencode(".png", rng.integers(0, 256, (600, 900, 3), dtype=np.uint8))
    srgb = struct.pack(">I", 1) + b"sRGB" + b"\x00" + struct.pack(">I", zlib.crc32(b"sRGB\x00"))
    header_end = 8 + 12 + 13  # the signature, then IHDR (13 bytes of data)
    (root / "textures" / "large.png").write_bytes(png.tobytes()[:header_end] + srgb + png.tobytes()[header_end:])
    cv2.imwrite(str(root / "textures" / "small.png"), rng.integers(0, 256, (40, 30, 3), dtype=np.uint8))
    (root / "scenes" / "scene.xml").write_text("<mujoco/>")
    copy_root = libero_assets_with_small_textures(root, 512)
    assert libero_assets_with_small_textures(root, 512) == copy_root and not (copy_root / "textures" / "large.png").is_symlink()
    assert (copy_root / "scenes" / "scene.xml").is_symlink() and (copy_root / "textures" / "small.png").is_symlink()

    def texture(path):
        spec = mujoco.MjSpec()
        spec.add_texture(name="t", file=str(path), type=mujoco.mjtTexture.mjTEXTURE_2D)
        return spec.compile()

    full, small = texture(root / "textures" / "large.png"), texture(copy_root / "scenes" / ".." / "textures" / "large.png")
    assert (small.tex_width[0], small.tex_height[0]) == (512, 341)
    assert small.tex_colorspace[0] == full.tex_colorspace[0] == mujoco.mjtColorSpace.mjCOLORSPACE_SRGB
    downsample_textures(full, 512)
    assert np.array_equal(_textures(full)["t"], _textures(small)["t"])
    # a cache folder that cannot be made: one error that names it and the variable to set
    monkeypatch.setenv("SKELWAM_CACHE_DIR", str(root / "textures" / "small.png"))
    with pytest.raises(CacheDirError, match="SKELWAM_CACHE_DIR"):
        libero_assets_with_small_textures(root, 256)


def _measured_centerline(env) -> np.ndarray:
    """The arm's own centerline samples (6, 3; world, metres) at its measured configuration."""
    T = env.T_world_base.numpy()
    return env.embodiment.centerline(env.measured_configuration()).numpy() @ T[:3, :3].T + T[:3, 3]


def test_canonical_views_draw_the_policy_state_not_the_measured_body():
    """The views depict z_bar (paper, Sec. III-C): after a skeleton action whose body is the Panda's,
    the UR5e's external view draws those body offsets (at the UR5e's centerline length, from its
    measured TCP), which are also the body coordinates it observes, and not its own measured body."""
    from lerobot_skelwam.embodiments import load_embodiment

    env = LiberoCross10Env("ur5e", select_tasks(TASK)[0], action_type="skeleton", hard_reset=False,
                           observation_height=96, observation_width=96)
    try:
        obs, _ = env.reset()
        assert np.allclose(env.centerline_world(), _measured_centerline(env), atol=1e-12)  # z_bar = z before any action
        z = obs["agent_pos"].copy()
        panda = load_embodiment("panda")
        z[:15] = panda.canonical_state(panda.home, 1.0)[:15].numpy()
        obs, *_ = env.step(z)
        measured, drawn = _measured_centerline(env), env.centerline_world()
        assert np.linalg.norm(drawn[-1] - measured[-1]) < 1e-9 and np.linalg.norm(drawn - measured, axis=1).max() > 0.05
        L = env.decoder.targets.target_length
        observed_body = env.task_frame.vectors_to_task(torch.from_numpy((drawn[:-1] - drawn[-1]) / L)).flatten().numpy()
        assert np.abs(observed_body - obs["agent_pos"][:15]).max() < 1e-9 and np.abs(obs["agent_pos"][:15] - z[:15]).max() < 1e-9
        views, data = env._ensure_views(), env.sim.data._data
        shown = obs["pixels"]["external"][::-1, ::-1]
        assert np.array_equal(shown, views.external_view(data, drawn))
        assert (np.abs(shown.astype(int) - views.external_view(data, measured).astype(int)).max(-1) > 40).sum() > 20
    finally:
        env.close()
