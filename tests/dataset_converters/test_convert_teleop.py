"""The teleoperation converter on a JAKA mini2 recording synthesised here: a SyntheticCell (the
registry model in a MuJoCo scene with the calibrated cameras) rendered along known joint
trajectories and written as lerobot-record would, at half the nominal camera resolution."""

import cv2
import numpy as np
import pytest
import torch
import yaml

from lerobot_skelwam.dataset_converters.canonical_dataset import ConversionError
from lerobot_skelwam.dataset_converters.convert_teleop import convert, main
from lerobot_skelwam.embodiments import load_embodiment
from lerobot_skelwam.vision import SyntheticCell, draw_centerline, load_calibration
from lerobot_skelwam.vision.calibration import calibration_path
from lerobot_skelwam.vision.physical import square_resize

ROBOT, FPS, FRAMES, SIZE = "jaka_mini2", 10, 12, 96
HALF = 0.5  # camera resolution scale of the synthetic cell (320x240)


def _half_calibration(tmp_path):
    data = yaml.safe_load(calibration_path(ROBOT).read_text())
    for cam in data["cameras"].values():
        cam["width"], cam["height"] = int(cam["width"] * HALF), int(cam["height"] * HALF)
        K = np.array(cam["K"])
        K[:2] *= HALF
        K[0, 2], K[1, 2] = (cam["width"] - 1) / 2, (cam["height"] - 1) / 2
        cam["K"] = K.tolist()
    path = tmp_path / "cell.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _trajectory(e, episode: int, t: int) -> tuple[np.ndarray, float]:
    x = e.home.numpy() + 0.2 * np.sin(2 * np.pi * t / FRAMES + np.arange(e.dof) + episode)
    return x, (1.0 if t < FRAMES // 2 else -1.0)


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    tmp = tmp_path_factory.mktemp("teleop")
    e, calibration_file = load_embodiment(ROBOT), _half_calibration(tmp)
    cell = SyntheticCell(e, load_calibration(calibration_file), seed=1)
    ext, wrist = (cell.calibration.camera(c).camera for c in ("external", "wrist"))
    video = lambda cam: {"dtype": "video", "shape": (cam.height, cam.width, 3), "names": ["height", "width", "channels"]}  # noqa: E731
    features = {
        "observation.state": {"dtype": "float32", "shape": (e.dof + 1,), "names": [*e.joint_names, "jaw"]},
        "action": {"dtype": "float32", "shape": (e.dof + 1,), "names": [*e.joint_names, "jaw"]},
        "observation.images.external": video(ext),
        "observation.images.wrist": video(wrist),
    }
    ds = LeRobotDataset.create("local/jaka_teleop", fps=FPS, features=features, root=tmp / "recording", use_videos=True)
    truth = []
    for episode in range(2):
        for t in range(FRAMES):
            x, jaw = _trajectory(e, episode, t)
            cell.set_configuration(x, jaw)
            mask, background = cell.external_truth()
            uv, depth = cell.external_camera().project(e.centerline(torch.as_tensor(x)).numpy())
            truth.append((mask, draw_centerline(background, uv, depth)))  # the ideal canonical view
            state = np.concatenate([x, [jaw]]).astype(np.float32)
            ds.add_frame({"observation.state": state, "action": state, "observation.images.external": cell.external(3.0),
                          "observation.images.wrist": cell.wrist(3.0), "task": "put the toy in the box"})
        ds.save_episode()
    ds.finalize()
    cell.set_configuration(e.home, 1.0)
    clean = cell.external(3.0, hide_robot=True)
    cell.close()
    background = tmp / "clean.png"
    cv2.imwrite(str(background), cv2.cvtColor(clean, cv2.COLOR_RGB2BGR))
    return dict(root=tmp / "recording", calibration=calibration_file, background=background, truth=truth, tmp=tmp)


def test_teleop_recording_converts_to_canonical_states_and_robot_free_views(recording, capfd):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    out = recording["tmp"] / "canonical"
    capfd.readouterr()
    convert("local/jaka_teleop", recording["root"], ROBOT, out, calibration=recording["calibration"],
            background=recording["background"], image_size=SIZE, val_fraction=0.5, progress=False)
    console = capfd.readouterr()
    # the video encoders' own lines stay off the console (SVT-AV1's banner, FFmpeg's muxer notes)
    assert not [ln for ln in (console.out + console.err).splitlines() if ln.startswith(("Svt[", "[mp4 @"))]
    ds = LeRobotDataset("local/jaka_teleop_canonical", root=out)
    recorded = LeRobotDataset("local/jaka_teleop", root=recording["root"])
    assert ds.num_episodes == 2 and len(ds) == 2 * FRAMES and ds.meta.info["splits"] == {"train": "0:1", "validation": "1:2"}
    e = load_embodiment(ROBOT)
    cell = load_calibration(recording["calibration"])
    errors, native_errors = [], []
    for i in range(len(ds)):
        episode, t = divmod(i, FRAMES)
        x, jaw = _trajectory(e, episode, t)
        z = e.canonical_state(torch.as_tensor(x), jaw, cell.task_frame).float()
        item = ds[i]
        assert torch.allclose(item["observation.state"], z, atol=1e-5)
        mask, ideal = recording["truth"][i]
        view = (item["observation.images.external"].permute(1, 2, 0).numpy() * 255).astype(int)
        robot = square_resize(mask.astype(np.uint8) * 255, SIZE) > 127
        ideal = square_resize(ideal, SIZE).astype(int)
        errors.append(np.abs(view - ideal).mean(-1)[robot].mean())
        frame = (recorded[i]["observation.images.external"].permute(1, 2, 0).numpy() * 255).astype(np.uint8)
        native_errors.append(np.abs(square_resize(frame, SIZE).astype(int) - ideal).mean(-1)[robot].mean())
    # where the robot stood, the view is the ideal canonical one (table and skeleton) up to filling and
    # video coding; the recorded frames (the robot itself) are far off it
    assert np.mean(errors) < 20.0 and np.mean(native_errors) > 3 * np.mean(errors), (np.round(errors, 1), np.round(native_errors, 1))
    assert "Source robot:** JAKA mini2" in (out / "README.md").read_text()


def test_bad_recordings_are_rejected_before_anything_is_written(recording, tmp_path, capsys):
    out = tmp_path / "out"
    with pytest.raises(ConversionError, match="calibrated external camera"):  # the shipped 640x480 calibration
        convert("local/jaka_teleop", recording["root"], ROBOT, out, progress=False)
    with pytest.raises(ConversionError, match="no LeRobot recording at .*missing .*reads no Hub dataset"):
        convert("local/none", tmp_path / "missing", ROBOT, out, calibration=recording["calibration"], progress=False)
    with pytest.raises(SystemExit) as exit_code:  # an unknown robot: one line naming the known ones, no traceback
        main(["--repo-id", "local/jaka_teleop", "--root", str(recording["root"]), "--robot", "r2d2", "--output-dir", str(out)])
    assert exit_code.value.code == 2 and "unknown embodiment 'r2d2'" in capsys.readouterr().err
    with pytest.raises(ConversionError, match="shipped calibrations"):
        convert("local/jaka_teleop", recording["root"], "ur5e", out, progress=False)
    assert not out.exists() and not out.with_name("out.partial").exists()
