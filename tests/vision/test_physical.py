"""The physical OpenCV pipeline on synthetic video of a calibrated JAKA mini2 cell rendered by
MuJoCo: known cameras and joints, sensor noise, and a camera bump the pipeline is not told about."""

import cv2
import numpy as np
import pytest
import torch
import yaml

from lerobot_skelwam.embodiments import load_embodiment
from lerobot_skelwam.vision.calibration import CalibrationError, load_calibration
from lerobot_skelwam.vision.physical import PhysicalViews, square_resize
from lerobot_skelwam.vision.synthetic_cell import SyntheticCell

ROBOT = "jaka_mini2"
FRAMES, SHIFT_AT = 16, 5
NOISE = 3.0  # grey levels, Gaussian sensor noise


def _configuration(e, t: int) -> np.ndarray:
    return e.home.numpy() + 0.25 * np.sin(2 * np.pi * t / 24 + np.arange(e.dof))


@pytest.fixture(scope="module")
def cell():
    e, calibration = load_embodiment(ROBOT), load_calibration(ROBOT)
    cell = SyntheticCell(e, calibration, seed=0)
    yield cell
    cell.close()


@pytest.fixture(scope="module")
def video(cell):
    """Frames with ground truth; from frame SHIFT_AT the camera is turned 1 degree and moved 5 mm."""
    e = cell.embodiment
    cell.shift_external_camera()
    cell.set_configuration(e.home, 1.0)
    background = cell.external(NOISE, hide_robot=True)  # a clean frame, taken at calibration
    frames = []
    for t in range(FRAMES):
        if t == SHIFT_AT:
            cell.shift_external_camera(1.0, (0, 1, 0), (0.005, 0, 0))
        x, jaw = _configuration(e, t), 1.0 if t < FRAMES // 2 else -1.0
        cell.set_configuration(x, jaw)
        mask, true_background = cell.external_truth()
        uv, _ = cell.external_camera().project(e.centerline(torch.as_tensor(x)).numpy())
        frames.append(dict(x=x, jaw=jaw, frame=cell.external(NOISE), mask=mask, background=true_background, uv=uv))
    cell.shift_external_camera()
    return background, frames


def _iou(a, b):
    return (a & b).sum() / (a | b).sum()


def test_projected_geometry_matches_mujocos_segmentation(cell):
    e = cell.embodiment
    views = PhysicalViews(e, cell.calibration)
    cell.set_configuration(e.home, 1.0)
    truth, _ = cell.external_truth()
    projected = views.silhouette.mask(views.external, views.silhouette.pose(e.home, 1.0)) > 0
    assert truth.sum() > 5000 and _iou(projected, truth) >= 0.95


def test_skeleton_points_stay_registered_through_a_camera_shift(cell, video):
    background, frames = video
    views = PhysicalViews(cell.embodiment, cell.calibration, external_background=background)
    calibrated = cell.calibration.camera("external").camera
    errors, naive = [], []
    for f in frames:
        out = views.external_view(f["frame"], f["x"], f["jaw"])
        errors.append(np.linalg.norm(out.skeleton_uv - f["uv"], axis=1).max())
        uv0, _ = calibrated.project(cell.embodiment.centerline(torch.as_tensor(f["x"])).numpy())
        naive.append(np.linalg.norm(uv0 - f["uv"], axis=1).max())
    assert min(naive[SHIFT_AT:]) > 8.0, "the camera shift must move the skeleton"
    assert max(errors) <= 3.0, np.round(errors, 2)


def test_mask_and_filled_background_against_ground_truth(cell, video):
    background, frames = video
    views = PhysicalViews(cell.embodiment, cell.calibration, external_background=background)
    for t, f in enumerate(frames):
        out = views.external_view(f["frame"], f["x"], f["jaw"])
        assert _iou(out.mask, f["mask"]) >= 0.9, (t, _iou(out.mask, f["mask"]))
        error = np.abs(out.filled.astype(int) - f["background"].astype(int)).mean(-1)
        assert error[f["mask"]].mean() < 10.0, (t, error[f["mask"]].mean())  # where the robot was
        assert error.mean() < 5.0, (t, error.mean())  # noise (3 grey levels) and registration
        assert out.view.shape == (224, 224, 3) and out.view.dtype == np.uint8


def test_inpainting_without_a_background_frame_covers_every_robot_pixel(cell, video):
    _, frames = video
    views = PhysicalViews(cell.embodiment, cell.calibration)
    for t, f in enumerate(frames[: SHIFT_AT + 3]):
        out = views.external_view(f["frame"], f["x"], f["jaw"])
        covered = (out.mask & f["mask"]).sum() / f["mask"].sum()
        assert covered >= 0.99, (t, covered)
        error = np.abs(out.filled.astype(int) - f["background"].astype(int)).mean(-1)[f["mask"]].mean()
        native = np.abs(f["frame"].astype(int) - f["background"].astype(int)).mean(-1)[f["mask"]].mean()
        assert error < 0.5 * native, (t, error, native)


def test_colour_relock_corrects_a_wrist_encoder_offset(cell):
    """Joints 4 and 5 read 3 degrees off: the FK TCP misses by several pixels, the finger colour relocks it."""
    e = cell.embodiment
    cell.shift_external_camera()
    cell.set_configuration(e.home, 1.0)
    background = cell.external(NOISE, hide_robot=True)
    bias = np.zeros(e.dof)
    bias[3:5] = np.radians(3.0)
    tcp_error = {}
    for relock in (False, True):
        views = PhysicalViews(e, cell.calibration, external_background=background, relock=relock)
        errs = []
        for t in range(12):
            x = _configuration(e, t)
            cell.set_configuration(x, 1.0)
            truth, _ = cell.external_camera().project(e.centerline(torch.as_tensor(x)).numpy())
            out = views.external_view(cell.external(NOISE), x + (bias if t >= 2 else 0), 1.0)
            errs.append(np.linalg.norm(out.skeleton_uv[-1] - truth[-1]))
        tcp_error[relock] = np.array(errs[2:])
    assert tcp_error[False].max() > 4.0
    assert tcp_error[True].max() <= 3.0 and tcp_error[True].mean() < 0.5 * tcp_error[False].mean(), tcp_error


def test_wrist_view_fills_the_gripper_and_draws_the_jaw(cell):
    e = cell.embodiment
    views = PhysicalViews(e, cell.calibration)
    images = {}
    for jaw in (1.0, -1.0):
        cell.set_configuration(e.home, jaw)
        frame, gripper = cell.wrist(NOISE), cell.wrist_mask()
        assert gripper.sum() > 500
        canonical = views.wrist_view(frame, e.home, jaw)
        native = views.wrist_view(frame, e.home, jaw, canonical=False)
        assert canonical.shape == (224, 224, 3)
        # no gripper pixel keeps its (dark) colour: inpainted from the surrounding table
        small = square_resize(gripper.astype(np.uint8), 224) > 0
        small &= cv2.erode(small.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
        drawn = np.abs(canonical.astype(int) - native.astype(int)).sum(-1) > 60
        assert drawn[small].mean() > 0.9
        images[jaw] = canonical
    assert np.abs(images[1.0].astype(int) - images[-1.0].astype(int)).sum(-1).astype(bool).sum() > 200  # opening


def test_bad_calibration_and_frames_are_rejected(cell, tmp_path):
    with pytest.raises(CalibrationError, match="shipped calibrations"):
        load_calibration("ur5e")
    path = tmp_path / "cell.yaml"
    path.write_text(yaml.safe_dump({"robot": ROBOT, "task_frame": {"position": [0, 0, 0]},
                                    "cameras": {"external": {"mount": "base", "width": 64, "height": 48, "K": [[1, 0], [0, 1]], "T": np.eye(4).tolist()}}}))
    with pytest.raises(CalibrationError, match="external.K"):
        load_calibration(path)
    path.write_text(yaml.safe_dump({"robot": ROBOT, "cameras": {}}))
    with pytest.raises(CalibrationError, match="task_frame"):
        load_calibration(path)
    views = PhysicalViews(cell.embodiment, cell.calibration)
    with pytest.raises(ValueError, match="external frame"):
        views.external_view(np.zeros((10, 10, 3), np.uint8), cell.embodiment.home, 1.0)
    with pytest.raises(ValueError, match="calibration is for"):
        PhysicalViews(load_embodiment("ur5e"), cell.calibration)


def test_skeleton_deployment_draws_the_policy_state(cell):
    """On the robot path the external view depicts z_bar too: after a canonical action whose body is
    the Panda's (the arm standing still), the view is the pipeline's drawing of that body from the
    measured TCP, not of the JAKA's own."""
    from lerobot_skelwam.robots.skeleton_deployment import SKELETON_KEYS, SkeletonDeployment

    e, panda = cell.embodiment, load_embodiment("panda")
    cell.set_configuration(e.home, 1.0)
    frames = {"external": cell.external(NOISE), "wrist": cell.wrist(NOISE)}
    x = e.home.numpy()
    deployment = SkeletonDeployment(e, cell.calibration, control_dt=0.05)
    first = deployment.observe(x, 1.0, frames)
    z = np.array([first[k] for k in SKELETON_KEYS])
    z[:15] = panda.canonical_state(panda.home, 1.0)[:15].numpy()
    deployment.command(dict(zip(SKELETON_KEYS, z)), lambda: torch.as_tensor(x), lambda *_: None)
    second = deployment.observe(x, 1.0, frames)
    assert np.abs(np.array([second[k] for k in SKELETON_KEYS])[:15] - z[:15]).max() < 1e-9  # the body intent fed back
    drawn = deployment.interface.policy_centerline(x, 1.0).numpy()
    assert np.linalg.norm(drawn - e.centerline(torch.as_tensor(x)).numpy(), axis=1).max() > 0.05
    reference = PhysicalViews(e, cell.calibration)  # the same pipeline, fed the same frames
    assert np.array_equal(first["external"], reference.views(frames["external"], frames["wrist"], x, 1.0)["external"])
    expected = reference.views(frames["external"], frames["wrist"], x, 1.0, centerline=drawn)["external"]
    assert np.array_equal(second["external"], expected)
    assert (np.abs(second["external"].astype(int) - first["external"].astype(int)).max(-1) > 40).sum() > 50
