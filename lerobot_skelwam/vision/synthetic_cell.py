"""A simulated physical cell: the embodiment's MuJoCo model on a textured table among static
clutter, seen by its calibrated external and wrist cameras. It renders what a real cell's cameras
would record (with sensor noise and an optional camera drift) together with the ground truth the
physical pipeline must recover: robot masks, robot-free backgrounds and true camera poses.
Used by the tests, the benchmark and the teleoperation-converter tests."""

from __future__ import annotations

import mujoco
import numpy as np

from ..embodiments import Embodiment
from ..embodiments.model import SITE_TCP
from .calibration import CellCalibration
from .camera import R_MUJOCO_OPENCV, PinholeCamera
from .sim_views import SceneViews

EXTERNAL = "cell_external"
_CLUTTER = [  # (position in the base frame, half size, rgba): boxes that stay put on the table
    ((0.45, -0.30, 0.03), (0.04, 0.05, 0.03), (0.80, 0.25, 0.20, 1)),
    ((0.50, 0.25, 0.05), (0.03, 0.03, 0.05), (0.20, 0.55, 0.80, 1)),
    ((-0.05, -0.40, 0.02), (0.06, 0.04, 0.02), (0.90, 0.75, 0.20, 1)),
    ((0.15, 0.45, 0.04), (0.05, 0.05, 0.04), (0.35, 0.70, 0.35, 1)),
    ((0.65, -0.05, 0.025), (0.03, 0.08, 0.025), (0.60, 0.30, 0.65, 1)),
]


def _mujoco_quat(T_cv: np.ndarray) -> list[float]:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, (T_cv[:3, :3] @ R_MUJOCO_OPENCV).reshape(9))
    return q.tolist()


class SyntheticCell:
    """``embodiment`` in a table-top scene with ``calibration``'s external camera (fixed in the
    base frame) and wrist camera (on the TCP). Images are RGB uint8 at the calibrated sizes."""

    def __init__(self, embodiment: Embodiment, calibration: CellCalibration, seed: int = 0):
        self.embodiment, self.calibration = embodiment, calibration
        self.rng = np.random.default_rng(seed)
        ext = calibration.camera("external").camera
        spec = embodiment.mjcf_spec()
        spec.add_texture(name="cell_wood", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                         rgb1=[0.55, 0.42, 0.30], rgb2=[0.45, 0.35, 0.25], mark=mujoco.mjtMark.mjMARK_RANDOM, random=0.08,
                         markrgb=[0.15, 0.12, 0.1], width=512, height=512)
        spec.add_material(name="cell_table", textures=["", "cell_wood"], texrepeat=[6, 6])
        world = spec.worldbody
        world.add_light(pos=[0.3, -0.3, 2.0], dir=[0, 0, -1], diffuse=[0.7, 0.7, 0.7], castshadow=False)
        world.add_light(pos=[1.5, -1.0, 1.5], dir=[-1, 0.6, -1], diffuse=[0.3, 0.3, 0.3], castshadow=False)
        world.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.01], pos=[0, 0, -0.001], material="cell_table")
        world.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.01, 3, 1.5], pos=[-0.9, 0, 0.75], material="cell_table")
        for i, (pos, half, rgba) in enumerate(_CLUTTER):
            body = world.add_body(name=f"cell_clutter_{i}", pos=list(pos))
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=list(half), rgba=list(rgba))
        fovy = float(np.degrees(2 * np.arctan(0.5 * ext.height / ext.K[1, 1])))
        world.add_camera(name=EXTERNAL, pos=ext.T_world_cam[:3, 3].tolist(), quat=_mujoco_quat(ext.T_world_cam), fovy=fovy)
        sizes = [(c.camera.width, c.camera.height) for c in calibration.cameras.values()]
        spec.visual.global_.offwidth = max(w for w, _ in sizes)
        spec.visual.global_.offheight = max(h for _, h in sizes)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self._cam_pos = self.model.camera(EXTERNAL).pos.copy()
        self._cam_quat = self.model.camera(EXTERNAL).quat.copy()
        self.views = {
            "external": SceneViews(self.model, embodiment.base_body, EXTERNAL, height=ext.height, width=ext.width),
        }
        if "wrist" in calibration.cameras:
            wrist = calibration.camera("wrist").camera
            self.views["wrist"] = SceneViews(self.model, embodiment.base_body, EXTERNAL, height=wrist.height, width=wrist.width)

    def close(self) -> None:
        for v in self.views.values():
            v.close()

    def shift_external_camera(self, rotation_deg: float = 0.0, axis=(0.0, 1.0, 0.0), translation=(0.0, 0.0, 0.0)) -> None:
        """Move the external camera away from its calibration (a bump): rotate about ``axis`` (camera
        frame, OpenCV axes) and translate (metres, base frame). Zero arguments restore it."""
        q_delta = np.zeros(4)
        mujoco.mju_axisAngle2Quat(q_delta, np.asarray(axis, float) * [1, -1, -1] / np.linalg.norm(axis), np.radians(rotation_deg))
        q = np.zeros(4)
        mujoco.mju_mulQuat(q, self._cam_quat, q_delta)
        self.model.camera(EXTERNAL).quat[:] = q
        self.model.camera(EXTERNAL).pos[:] = self._cam_pos + np.asarray(translation, float)

    def set_configuration(self, x, jaw: float) -> None:
        """Arm coordinates ``x`` (dof,) and jaw state ``jaw`` (-1 closed .. +1 open)."""
        self.embodiment.set_mujoco_configuration(self.model, self.data, x)
        self.embodiment.set_mujoco_jaw(self.model, self.data, jaw)
        mujoco.mj_forward(self.model, self.data)

    def _noisy(self, image: np.ndarray, noise: float) -> np.ndarray:
        if noise <= 0:
            return image
        return np.clip(image + self.rng.normal(0, noise, image.shape), 0, 255).astype(np.uint8)

    def external_camera(self) -> PinholeCamera:
        """The true (possibly shifted) external camera."""
        v = self.views["external"]
        return PinholeCamera.from_mujoco(self.model, self.data, EXTERNAL, v.width, v.height)

    def wrist_camera(self) -> PinholeCamera:
        """The wrist camera at the TCP as MuJoCo places it now."""
        T_world_tcp = np.eye(4)
        T_world_tcp[:3, :3] = self.data.site(SITE_TCP).xmat.reshape(3, 3)
        T_world_tcp[:3, 3] = self.data.site(SITE_TCP).xpos
        return self.calibration.camera("wrist").posed(T_world_tcp)

    def external(self, noise: float = 3.0, hide_robot: bool = False) -> np.ndarray:
        return self._noisy(self.views["external"].render(self.data, EXTERNAL, hide_robot), noise)

    def external_truth(self) -> tuple[np.ndarray, np.ndarray]:
        """The robot mask (H, W) bool and the robot-free background of the external camera now."""
        v = self.views["external"]
        return v.robot_mask(self.data, EXTERNAL), v.render(self.data, EXTERNAL, hide_robot=True)

    def wrist(self, noise: float = 3.0) -> np.ndarray:
        """The wrist camera's frame now."""
        return self._noisy(self.views["wrist"].render(self.data, self.wrist_camera()), noise)

    def wrist_mask(self) -> np.ndarray:
        """The wrist camera's robot mask (H, W) bool now (a segmentation render, as long as a frame)."""
        return self.views["wrist"].robot_mask(self.data, self.wrist_camera())
