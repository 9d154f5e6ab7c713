"""Canonical views of a MuJoCo scene, the simulation path (paper, Sec. III-C).

The robot is every geom (and site) in the kinematic tree of one root body: arm, mount and gripper.
- mask: segmentation render, pixels whose geom belongs to the robot;
- background: the scene rendered with the robot's geoms moved to a hidden geom group, so its
  shadows go too;
- external view: background plus the six-point centerline, projected with the scene camera;
- wrist view: rendered from the canonical TCP-relative camera with the robot hidden, plus the
  perspective parallel-jaw skeleton.
With ``canonical=False`` the same call renders the native cameras (the w/o-V ablation).
Images are (H, W, 3) uint8 RGB, row 0 at the top (OpenCV layout). Every render follows one
render profile (``render_profile.py``: ``fast`` by default, ``libero`` as LIBERO renders).
"""

from __future__ import annotations

import mujoco
import numpy as np

from .camera import PinholeCamera
from .drawing import draw_centerline, draw_parallel_jaw, parallel_jaw_points
from .render_profile import DEFAULT_RENDER_PROFILE, render_profile

HIDDEN_GROUP = 5  # geom/site group no render option shows


class SceneViews:
    """Renders canonical and native views of one compiled scene ``model``.

    Args:
        robot_root_body: a body of the robot; its whole kinematic tree is the robot.
        external_camera: the scene camera of the external view.
        wrist_camera: the scene's native wrist camera (``canonical=False``); None renders the native
            wrist view from the canonical wrist pose.
        option: visibility options of the native renders (robosuite hides geom group 0, collision).
        profile: the render profile's name (``fast``, ``libero``).

    The profile prepares ``model`` in place (``RenderProfile.prepare``: what is drawn, never what is
    simulated), a model whose lights cast no shadow gets a one-texel shadow map, and renders read
    poses from its ``data``.
    """

    def __init__(self, model: mujoco.MjModel, robot_root_body: str, external_camera: str, wrist_camera: str | None = None,
                 height: int = 224, width: int = 224, option: mujoco.MjvOption | None = None,
                 profile: str = DEFAULT_RENDER_PROFILE):
        self.profile = render_profile(profile)
        self.profile.prepare(model)
        self.model, self.height, self.width = model, height, width
        self.external_camera, self.wrist_camera = external_camera, wrist_camera
        root = model.body_rootid[model.body(robot_root_body).id]
        self.robot_geoms = np.flatnonzero(model.body_rootid[model.geom_bodyid] == root)
        self.robot_sites = np.flatnonzero(model.body_rootid[model.site_bodyid] == root)
        self.option = mujoco.MjvOption()
        if option is not None:
            self.option.geomgroup[:] = option.geomgroup
            self.option.sitegroup[:] = option.sitegroup
            self.option.flags[:] = option.flags
        self.option.geomgroup[HIDDEN_GROUP] = self.option.sitegroup[HIDDEN_GROUP] = 0
        # no light casts a shadow: a one-texel shadow map, not MuJoCo's default 4096^2 (64 MB); 0 would drop the
        # shadow buffers, after which robosuite's own renderer in the same process draws other images
        if not model.light_castshadow.any():
            model.vis.quality.shadowsize = 1
        self.renderer = mujoco.Renderer(model, height, width)
        self.profile.configure(self.renderer.scene)

    def close(self) -> None:
        self.renderer.close()

    # ---- rendering ---------------------------------------------------------------------------
    def _update(self, data: mujoco.MjData, camera: str | PinholeCamera, hide_robot: bool) -> None:
        model = self.model
        if hide_robot:
            geom_groups, site_groups = model.geom_group[self.robot_geoms].copy(), model.site_group[self.robot_sites].copy()
            model.geom_group[self.robot_geoms], model.site_group[self.robot_sites] = HIDDEN_GROUP, HIDDEN_GROUP
        try:
            self.renderer.update_scene(data, camera if isinstance(camera, str) else -1, self.option)
        finally:
            if hide_robot:
                model.geom_group[self.robot_geoms], model.site_group[self.robot_sites] = geom_groups, site_groups
        if isinstance(camera, PinholeCamera):
            self._set_gl_camera(camera)

    def _set_gl_camera(self, camera: PinholeCamera) -> None:
        """Point the scene's (mono) camera and headlight along ``camera``'s pose, with its vertical field of view."""
        T = camera.T_world_cam
        near = self.model.vis.map.znear * self.model.stat.extent
        half = near * camera.height / (2.0 * camera.K[1, 1])
        for gl in self.renderer.scene.camera:
            gl.pos, gl.forward, gl.up = T[:3, 3], T[:3, 2], -T[:3, 1]
            gl.frustum_near, gl.frustum_far = near, self.model.vis.map.zfar * self.model.stat.extent
            gl.frustum_top, gl.frustum_bottom, gl.frustum_center, gl.frustum_width = half, -half, 0.0, 0.0
            gl.orthographic = 0
        scene = self.renderer.scene
        for light in scene.lights[: scene.nlight]:  # the headlight follows the camera
            if light.headlight:
                light.pos, light.dir = T[:3, 3], T[:3, 2]

    def render(self, data: mujoco.MjData, camera: str | PinholeCamera, hide_robot: bool = False) -> np.ndarray:
        """RGB render from a scene camera (name) or a free pinhole pose (its fovy; square pixels)."""
        self._update(data, camera, hide_robot)
        return self.renderer.render()

    def robot_mask(self, data: mujoco.MjData, camera: str | PinholeCamera) -> np.ndarray:
        """(H, W) bool: pixels where a robot geom is the nearest surface."""
        self._update(data, camera, hide_robot=False)
        self.renderer.enable_segmentation_rendering()
        try:
            seg = self.renderer.render()
        finally:
            self.renderer.disable_segmentation_rendering()
        return (seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM) & np.isin(seg[..., 0], self.robot_geoms)

    def external_pinhole(self, data: mujoco.MjData) -> PinholeCamera:
        return PinholeCamera.from_mujoco(self.model, data, self.external_camera, self.width, self.height)

    def wrist_pinhole(self, T_world_tcp: np.ndarray) -> PinholeCamera:
        return PinholeCamera.canonical_wrist(T_world_tcp, self.width, self.height)

    # ---- views -------------------------------------------------------------------------------
    def external_view(self, data: mujoco.MjData, centerline_world: np.ndarray, canonical: bool = True) -> np.ndarray:
        """External view; canonical: robot hidden, ``centerline_world`` (6, 3) metres drawn."""
        if not canonical:
            return self.render(data, self.external_camera)
        background = self.render(data, self.external_camera, hide_robot=True)
        return draw_centerline(background, *self.external_pinhole(data).project(centerline_world))

    def wrist_view(self, data: mujoco.MjData, T_world_tcp: np.ndarray, jaw: float, canonical: bool = True) -> np.ndarray:
        """Wrist view of a TCP at ``T_world_tcp`` (4, 4); canonical: robot hidden, jaw skeleton drawn."""
        camera = self.wrist_pinhole(T_world_tcp)
        if not canonical:
            return self.render(data, self.wrist_camera or camera)
        background = self.render(data, camera, hide_robot=True)
        p_world = parallel_jaw_points(jaw) @ T_world_tcp[:3, :3].T + T_world_tcp[:3, 3]
        return draw_parallel_jaw(background, *camera.project(p_world))

    def views(self, data: mujoco.MjData, centerline_world: np.ndarray, T_world_tcp: np.ndarray, jaw: float,
              canonical: bool = True) -> dict[str, np.ndarray]:
        """``{"external": ..., "wrist": ...}`` (see the module docstring)."""
        return {
            "external": self.external_view(data, centerline_world, canonical),
            "wrist": self.wrist_view(data, T_world_tcp, jaw, canonical),
        }

