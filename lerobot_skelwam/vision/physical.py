"""Canonical views of a physical cell from calibrated cameras, the robot's FK and OpenCV
(paper, Sec. IV-E "Physical interface").

External view, per frame:
1. registration: a homography from the calibrated image to this frame, from the static scene
   (``StaticRegistration``: ORB matching with RANSAC, forward-backward Lucas-Kanade tracking);
2. the robot's projected geometry (``RobotSilhouette``) through the registered camera, dilated;
   with a clean background frame the mask is refined to the pixels inside it that differ from the
   (registered) background;
3. background filling: the registered clean background inside the mask, else OpenCV inpainting
   (at the output resolution: it costs per masked pixel);
4. the centerline drawn (the one drawing style), its TCP point relocked by colour
   (``TcpColourRelock``).
Wrist view: the gripper's projected geometry in the wrist camera is inpainted and the parallel
jaw drawn. Output images are centre-cropped to a square (the square camera of the same vertical
field of view) and resized to ``output_size``; RGB uint8 throughout.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import torch

from ..embodiments import Embodiment
from .calibration import CellCalibration
from .drawing import draw_centerline, draw_parallel_jaw, parallel_jaw_points
from .registration import StaticRegistration
from .silhouette import RobotSilhouette


def _disc(radius: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))


def square_resize(image: np.ndarray, size: int) -> np.ndarray:
    """Centre-crop (H, W, ...) to H x H (or W x W) and resize to size x size."""
    h, w = image.shape[:2]
    s = min(h, w)
    y, x = (h - s) // 2, (w - s) // 2
    crop = image[y : y + s, x : x + s]
    return crop if s == size else cv2.resize(crop, (size, size), interpolation=cv2.INTER_AREA)


def dilate(mask: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """``cv2.dilate`` of a sparse uint8 mask, computed on its bounding box grown by the kernel only."""
    x, y, w, h = cv2.boundingRect(mask)
    out = np.zeros_like(mask)
    if w == 0:
        return out
    ry, rx = kernel.shape[0] // 2, kernel.shape[1] // 2
    roi = (slice(max(y - ry, 0), min(y + h + ry, mask.shape[0])), slice(max(x - rx, 0), min(x + w + rx, mask.shape[1])))
    out[roi] = cv2.dilate(mask[roi], kernel)
    return out


def inpaint(image: np.ndarray, mask: np.ndarray, scale: float = 1.0) -> np.ndarray:
    """``image`` with the pixels under ``mask`` (uint8, > 0) filled by OpenCV's Telea inpainting, run
    on the mask's bounding box resized by ``scale`` (<= 1) and scaled back: inpainting costs per
    masked pixel, and the canonical views keep only the output resolution's detail."""
    x, y, w, h = cv2.boundingRect(mask)
    out = image.copy()
    if w == 0:
        return out
    pad = 8
    roi = (slice(max(y - pad, 0), min(y + h + pad, image.shape[0])), slice(max(x - pad, 0), min(x + w + pad, image.shape[1])))
    patch, hole = np.ascontiguousarray(image[roi]), mask[roi]
    if scale < 1.0:
        size = (max(1, round(patch.shape[1] * scale)), max(1, round(patch.shape[0] * scale)))
        small_hole = cv2.dilate(cv2.resize(hole, size, interpolation=cv2.INTER_NEAREST), _disc(1))
        small = cv2.inpaint(cv2.resize(patch, size, interpolation=cv2.INTER_AREA), small_hole, 3, cv2.INPAINT_TELEA)
        filled = cv2.resize(small, (patch.shape[1], patch.shape[0]), interpolation=cv2.INTER_LINEAR)
    else:
        filled = cv2.inpaint(patch, hole, 3, cv2.INPAINT_TELEA)
    out[roi] = np.where(hole[..., None] > 0, filled, patch)
    return out


def _warp_points(uv: np.ndarray, H: np.ndarray) -> np.ndarray:
    return cv2.perspectiveTransform(uv.reshape(-1, 1, 2).astype(np.float64), H).reshape(-1, 2)


def _parabolic_peak(values: np.ndarray) -> float:
    """Sub-pixel offset (-0.5 .. 0.5) of the maximum of three samples around a peak (0 at an edge)."""
    if len(values) != 3:
        return 0.0
    curvature = values[0] - 2 * values[1] + values[2]
    return float(np.clip(0.5 * (values[0] - values[2]) / curvature, -0.5, 0.5)) if curvature < 0 else 0.0


class TcpColourRelock:
    """Colour-assisted TCP relocking. A Lab colour model (mean, covariance) of the gripper is learnt
    from the pixels of its predicted silhouette that the robot mask confirms. On later frames the
    predicted gripper silhouette is slid over the map of gripper-coloured robot pixels (correlation
    coefficient within ``search_px``); a clear peak away from zero (the residual
    misregistration at the tool, at least ``min_shift_px``) moves the TCP point by that shift."""

    def __init__(self, search_px: int = 12, max_distance: float = 3.0, min_shift_px: float = 1.0, min_gain: float = 0.005,
                 min_pixels: int = 30):
        self.search_px, self.max_distance, self.min_shift_px = search_px, max_distance, min_shift_px
        self.min_gain, self.min_pixels = min_gain, min_pixels
        self.mean = self.inv_cov = None

    def learn(self, frame: np.ndarray, gripper: np.ndarray) -> bool:
        """Fit the colour model to the RGB ``frame`` pixels under mask ``gripper``."""
        v, u = np.nonzero(gripper)
        if len(u) < self.min_pixels:
            return False
        window = (slice(v.min(), v.max() + 1), slice(u.min(), u.max() + 1))
        lab = cv2.cvtColor(np.ascontiguousarray(frame[window]), cv2.COLOR_RGB2LAB)
        samples = lab[gripper[window] > 0].reshape(-1, 3).astype(np.float64)
        if len(samples) < self.min_pixels:
            return False
        self.mean = samples.mean(0)
        self.inv_cov = np.linalg.inv(np.cov(samples.T) + np.eye(3) * 4.0)
        return True

    def offset(self, frame: np.ndarray, predicted: np.ndarray, robot: np.ndarray) -> np.ndarray:
        """Pixel shift (2,) that best aligns the predicted gripper silhouette with the gripper's colour
        (zero when there is no model, the search window leaves the image or the peak is not clear)."""
        s = self.search_px
        if self.mean is None or np.count_nonzero(predicted) < self.min_pixels:
            return np.zeros(2)
        v, u = np.nonzero(predicted)
        (u0, u1), (v0, v1) = (u.min(), u.max() + 1), (v.min(), v.max() + 1)
        h, w = predicted.shape
        if u0 < s or v0 < s or u1 + s > w or v1 + s > h:
            return np.zeros(2)
        lab = cv2.cvtColor(np.ascontiguousarray(frame[v0 - s : v1 + s, u0 - s : u1 + s]), cv2.COLOR_RGB2LAB)
        d = lab.astype(np.float32) - self.mean.astype(np.float32)
        close = np.einsum("...i,ij,...j->...", d, self.inv_cov.astype(np.float32), d) < self.max_distance**2
        likely = (close & (robot[v0 - s : v1 + s, u0 - s : u1 + s] > 0)).astype(np.float32)
        score = cv2.matchTemplate(likely, (predicted[v0:v1, u0:u1] > 0).astype(np.float32), cv2.TM_CCOEFF_NORMED)
        dv, du = np.unravel_index(int(np.argmax(score)), score.shape)
        if score[dv, du] < score[s, s] + self.min_gain:
            return np.zeros(2)
        shift = np.array([du - s + _parabolic_peak(score[dv, du - 1 : du + 2]), dv - s + _parabolic_peak(score[dv - 1 : dv + 2, du])])
        return shift if np.linalg.norm(shift) >= self.min_shift_px else np.zeros(2)


@dataclass
class PhysicalFrame:
    view: np.ndarray  # (S, S, 3) uint8: canonical view (or the native frame, cropped and resized)
    filled: np.ndarray  # (H, W, 3) uint8: the frame with the robot filled in, camera resolution
    mask: np.ndarray  # (H, W) bool robot mask at the camera's resolution
    skeleton_uv: np.ndarray  # (6, 2) drawn centerline samples, camera pixels
    H: np.ndarray  # (3, 3) registration: calibrated pixel -> this frame's pixel


class PhysicalViews:
    """Canonicalises one cell's camera streams (see the module docstring).

    Args:
        external_background: a clean frame of the external camera without the robot (RGB, at
            calibration), for filling and mask refinement; None inpaints and uses the projected mask.
        margin_px: dilation of the projected geometry (calibration and model error), camera pixels.
        diff_threshold: grey levels by which a pixel must differ from the background to be robot.
    """

    def __init__(self, embodiment: Embodiment, calibration: CellCalibration, external_background: np.ndarray | None = None,
                 output_size: int = 224, margin_px: int = 8, diff_threshold: int = 30, relock: bool = True):
        if calibration.robot != embodiment.name:
            raise ValueError(f"calibration is for {calibration.robot!r}, the embodiment is {embodiment.name!r}")
        self.embodiment, self.calibration, self.output_size = embodiment, calibration, output_size
        self.external = calibration.camera("external").posed()
        if external_background is not None and external_background.shape[:2] != (self.external.height, self.external.width):
            raise ValueError(f"external background is {external_background.shape[:2]}, the camera {(self.external.height, self.external.width)}")
        self.background = external_background
        self._smooth_background = None if external_background is None else cv2.GaussianBlur(external_background, (5, 5), 0)
        self.silhouette = RobotSilhouette(embodiment)
        self.margin, self.core, self.diff_threshold = _disc(margin_px), _disc(max(1, margin_px // 4)), diff_threshold
        self.relock = TcpColourRelock() if relock else None
        self.registration: StaticRegistration | None = None
        self.H = np.eye(3)

    def _inpaint_scale(self, frame: np.ndarray) -> float:
        """Inpainting works at the output resolution: the square crop of ``frame`` becomes ``output_size``."""
        return min(1.0, self.output_size / min(frame.shape[:2]))

    def reset(self) -> None:
        """Forget the registration and colour model (a new episode or a moved camera)."""
        self.registration, self.H = None, np.eye(3)
        if self.relock is not None:
            self.relock = TcpColourRelock()

    def _register(self, gray: np.ndarray, dynamic: np.ndarray) -> np.ndarray:
        if self.registration is None:
            if self.background is not None:
                self.registration = StaticRegistration(cv2.cvtColor(self.background, cv2.COLOR_RGB2GRAY))
            else:  # the first frame is the reference: the robot's region is not static
                self.registration = StaticRegistration(gray, cv2.bitwise_not(dynamic))
        self.H = self.registration.update(gray, dynamic)
        return self.H

    def _robot_mask(self, frame: np.ndarray, projected: np.ndarray, H: np.ndarray) -> tuple[np.ndarray, tuple, np.ndarray | None]:
        """Robot mask (H, W) uint8, the region of interest (slices) around it and the registered clean
        background inside that region (None without a background frame)."""
        near = dilate(projected, self.margin)
        x, y, w, h = cv2.boundingRect(near)
        pad = 4
        x0, y0 = max(x - pad, 0), max(y - pad, 0)
        x1, y1 = min(x + w + pad, frame.shape[1]), min(y + h + pad, frame.shape[0])
        roi = (slice(y0, y1), slice(x0, x1))
        if self.background is None or w == 0:
            return near, roi, None
        shift = np.array([[1.0, 0, -x0], [0, 1, -y0], [0, 0, 1]])
        background = cv2.warpPerspective(self.background, shift @ H, (x1 - x0, y1 - y0))
        smooth_bg = cv2.warpPerspective(self._smooth_background, shift @ H, (x1 - x0, y1 - y0))
        diff = cv2.absdiff(cv2.GaussianBlur(np.ascontiguousarray(frame[roi]), (5, 5), 0), smooth_bg).max(-1)
        robot = np.where(diff > self.diff_threshold, near[roi], 0).astype(np.uint8)
        robot = cv2.morphologyEx(robot, cv2.MORPH_OPEN, _disc(1))
        # the geometry's interior stays robot where it happens to match the background's colour
        robot |= cv2.erode(projected[roi], self.core)
        mask = np.zeros_like(near)
        mask[roi] = cv2.morphologyEx(robot, cv2.MORPH_CLOSE, _disc(3))
        return mask, roi, background

    def external_view(self, frame: np.ndarray, x, jaw: float, canonical: bool = True,
                      centerline: np.ndarray | None = None) -> PhysicalFrame:
        """Canonical external view of RGB ``frame`` (H, W, 3) at arm coordinates ``x`` and jaw state ``jaw``;
        the arm is masked out at ``x`` and ``centerline`` (6, 3; base frame, metres; default the one at ``x``)
        drawn."""
        camera = self.external
        if frame.shape != (camera.height, camera.width, 3):
            raise ValueError(f"external frame is {frame.shape}, the calibrated camera {(camera.height, camera.width, 3)}")
        x = torch.as_tensor(x, dtype=torch.float64)
        hulls = self.silhouette.pose(x, jaw)
        gray = cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY)
        H = self._register(gray, dilate(self.silhouette.mask(camera, hulls, self.H), _disc(15)))
        projected = self.silhouette.mask(camera, hulls, H)
        uv, depth = camera.project(self.embodiment.centerline(x).numpy() if centerline is None else np.asarray(centerline))
        uv = _warp_points(uv, H)
        robot, roi, background = self._robot_mask(frame, projected, H)
        if self.relock is not None:
            gripper = self.silhouette.mask(camera, hulls, H, part="gripper")
            if self.relock.mean is None:
                self.relock.learn(frame, cv2.erode(gripper, _disc(2)) & robot)
            uv[-1] += self.relock.offset(frame, gripper, robot)
        if not canonical:
            return PhysicalFrame(square_resize(frame, self.output_size), frame, robot > 0, uv, H)
        fill = cv2.dilate(robot[roi], _disc(2))
        filled = frame.copy()
        if background is not None:
            filled[roi] = np.where(fill[..., None] > 0, background, frame[roi])
        else:
            filled[roi] = inpaint(frame[roi], fill, self._inpaint_scale(frame))
        view = draw_centerline(filled, uv, depth)
        return PhysicalFrame(square_resize(view, self.output_size), filled, robot > 0, uv, H)

    def wrist_view(self, frame: np.ndarray, x, jaw: float, canonical: bool = True) -> np.ndarray:
        """Canonical wrist view of RGB ``frame`` from the tcp-mounted wrist camera."""
        calibration = self.calibration.camera("wrist")
        if calibration.mount != "tcp":
            raise ValueError("the wrist camera must be tcp-mounted")
        if frame.shape != (calibration.camera.height, calibration.camera.width, 3):
            raise ValueError(f"wrist frame is {frame.shape}, the calibrated camera {(calibration.camera.height, calibration.camera.width, 3)}")
        if not canonical:
            return square_resize(frame, self.output_size)
        x = torch.as_tensor(x, dtype=torch.float64)
        p, R = self.embodiment.tcp_pose(x)
        T_base_tcp = np.eye(4)
        T_base_tcp[:3, :3], T_base_tcp[:3, 3] = R.numpy(), p.numpy()
        camera = calibration.posed(T_base_tcp)
        gripper = self.silhouette.mask(camera, self.silhouette.pose(x, jaw), part="gripper")
        filled = inpaint(frame, dilate(gripper, self.margin), self._inpaint_scale(frame))
        jaw_points = parallel_jaw_points(jaw) @ T_base_tcp[:3, :3].T + T_base_tcp[:3, 3]
        return square_resize(draw_parallel_jaw(filled, *camera.project(jaw_points)), self.output_size)

    def views(self, external_frame: np.ndarray, wrist_frame: np.ndarray | None, x, jaw: float,
              canonical: bool = True, centerline: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """``{"external": ..., "wrist": ...}`` at ``output_size`` (the wrist only when a frame is given);
        ``centerline`` as in ``external_view``."""
        out = {"external": self.external_view(external_frame, x, jaw, canonical, centerline).view}
        if wrist_frame is not None:
            out["wrist"] = self.wrist_view(wrist_frame, x, jaw, canonical)
        return out
