import os
import subprocess
import sys

import mujoco
import numpy as np
import pytest
import torch

from lerobot_skelwam import embodiment_names, load_embodiment
from lerobot_skelwam.embodiments import target_embodiment_names
from lerobot_skelwam.embodiments.config import load_config
from lerobot_skelwam.exceptions import AssetNotFoundError, ConfigurationError, EmbodimentConfigError, UnknownEmbodimentError

GROUPS = {
    "panda": "source",
    "jaka_mini2": "industrial", "ur5e": "industrial", "ur10e": "industrial",
    "kinova_gen3": "redundant", "xarm7": "redundant", "flexiv_rizon4": "redundant", "kuka_iiwa14": "redundant",
    "arx_l5": "lightweight", "viperx_300s": "lightweight",
    "feagine_a03": "continuum",
}


def test_registry_has_the_source_and_ten_targets_in_their_groups():
    assert embodiment_names()[0] == "panda"
    assert set(embodiment_names()) == set(GROUPS)
    assert len(target_embodiment_names()) == 10
    assert {n: load_embodiment(n).group for n in embodiment_names()} == GROUPS
    assert embodiment_names("redundant") == ["flexiv_rizon4", "kinova_gen3", "kuka_iiwa14", "xarm7"]


def test_unknown_name_lists_the_known_ones():
    with pytest.raises(UnknownEmbodimentError, match="unknown embodiment 'ur3'.*panda.*ur5e"):
        load_embodiment("ur3")


def test_description_is_complete(embodiment):
    e = embodiment
    assert e.position_limits.shape == (e.dof, 2) and (e.position_limits[:, 0] < e.position_limits[:, 1]).all()
    assert e.velocity_limits.shape == (e.dof,) and (e.velocity_limits > 0).all()
    assert e.within_limits(e.home)
    assert 0.03 < e.gripper_stroke < 0.1
    assert len(e.gripper_joint_names) == 2
    model = e.mujoco_model()
    for j in e.gripper_joint_names:
        model.joint(j)  # raises if missing
    assert e.canonical_state(e.home, 1.0).shape == (25,)


def test_jaw_opens_both_fingers_as_the_model_couples_them(embodiment):
    """set_mujoco_jaw keeps every joint equality between the fingers (ARX L5 and ViperX: joint8 =
    -joint7) and moves the two fingers apart from closed to open."""
    e = embodiment
    model = e.mujoco_model()
    data = mujoco.MjData(model)
    ids = [model.joint(j).id for j in e.gripper_joint_names]
    gaps = {}
    for jaw in (-1.0, 1.0):
        e.set_mujoco_jaw(model, data, jaw)
        mujoco.mj_forward(model, data)
        for i in range(model.neq):
            j1, j2 = int(model.eq_obj1id[i]), int(model.eq_obj2id[i])
            if model.eq_type[i] == mujoco.mjtEq.mjEQ_JOINT and j1 in ids and j2 in ids:
                q = lambda j: data.qpos[model.jnt_qposadr[j]] - model.qpos0[model.jnt_qposadr[j]]  # noqa: E731
                assert q(j1) == pytest.approx(np.polyval(model.eq_data[i][:5][::-1], q(j2)), abs=1e-9), (jaw, model.joint(j1).name)
        left, right = (data.subtree_com[model.jnt_bodyid[j]] for j in ids[:2])
        gaps[jaw] = float(np.linalg.norm(left - right))
    assert gaps[1.0] > gaps[-1.0] + 0.005, gaps


def test_wrong_length_configuration_names_robot_and_dof():
    e = load_embodiment("ur5e")
    with pytest.raises(ConfigurationError, match=r"ur5e: expected a configuration with 6 values.*got shape \(7,\)"):
        e.forward(torch.zeros(7))
    with pytest.raises(ConfigurationError, match="NaN"):
        e.forward(torch.full((6,), float("nan")))


def test_limit_helpers_clip_and_bound_steps():
    e = load_embodiment("kuka_iiwa14")
    lim = e.position_limits
    x = torch.stack([lim[:, 1] + 0.5, lim[:, 0] - 0.5])
    clipped = e.clip_to_limits(x)
    assert torch.equal(clipped[0], lim[:, 1]) and torch.equal(clipped[1], lim[:, 0])
    assert e.within_limits(clipped).all() and not e.within_limits(x).any()
    stepped = e.clip_step(e.home + 1.0, e.home, dt=0.01)
    assert torch.allclose(stepped - e.home, e.velocity_limits * 0.01)


def test_malformed_description_is_rejected(tmp_path):
    good = load_embodiment("ur5e").config.path.read_text()
    bad = tmp_path / "bad.yaml"
    bad.write_text(good.replace("home: [-1.5708, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]", "home: [0.0, 0.0]"))
    with pytest.raises(EmbodimentConfigError, match="home has 2 entries for 6 arm joints"):
        load_config(bad)
    bad.write_text(good.replace("group: industrial", "group: humanoid"))
    with pytest.raises(EmbodimentConfigError, match="group 'humanoid'"):
        load_config(bad)
    bad.write_text(good.replace("gripper: {type: shared}", "gripper: {type: shared, close_overshoot: 0.06}"))
    with pytest.raises(EmbodimentConfigError, match="close_overshoot must be >= 0, and only a native gripper"):
        load_config(bad)
    bad.write_text(good.replace("gripper: {type: shared}", "gripper: {type: shared, pad_thickness: 0.004}"))
    with pytest.raises(EmbodimentConfigError, match="pad_thickness must be >= 0, and only a native gripper"):
        load_config(bad)


def test_missing_robot_models_give_one_clear_error(tmp_path):
    env = dict(os.environ, MENAGERIE_ROOT=str(tmp_path), MENAGERIE_BASE_URL="http://127.0.0.1:9/none")
    code = "from lerobot_skelwam import load_embodiment; load_embodiment('ur5e')"
    result = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert result.returncode != 0
    assert "AssetNotFoundError" in result.stderr and "MENAGERIE_ROOT" in result.stderr
    assert AssetNotFoundError.__mro__[1].__name__ == "SkelWAMError"
