"""Render profiles: how every simulated camera image of the project is drawn.

- ``fast`` (the default): no reflections, no multisample anti-aliasing, visual meshes simplified
  to about ``max_mesh_triangles`` faces each (as far as their borders and texture seams allow), 2-D and cube textures downsampled to at most
  ``max_texture_size`` pixels a side. Software GL (OSMesa) pays per triangle, so a render of a LIBERO
  scene costs about a tenth, at about 3 grey levels of mean change; the smaller textures make a new
  renderer (every LIBERO hard reset builds one) about 3x cheaper to set up. LIBERO-Cross10 compiles
  its scenes from texture files already shrunk this way (``libero_assets_with_small_textures``) and
  from visual meshes already simplified (``prepare_xml``), so the simulated model holds a ninth of
  the texture memory and a third of the mesh memory and renders the same images.
- ``libero``: exactly as LIBERO renders (its model's MSAA, reflections, full meshes), for policies
  trained on LIBERO's own data.

Training data and evaluation must use the same profile: converters record it in the dataset's
``meta/skelwam.json`` (``render_profile``), SkelWAM keeps it in its config, and LIBERO-Cross10
refuses to evaluate a policy trained on another one (``check_render_profile``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import mujoco
import numpy as np

from ..dataset_metadata import RENDER_PROFILE_KEY, read_dataset_metadata
from ..exceptions import SkelWAMError
from .mesh_simplification import simplify_visual_meshes, with_simplified_visual_meshes, without_unused_meshes

DEFAULT_RENDER_PROFILE = "fast"


class RenderProfileMismatchError(SkelWAMError, ValueError):
    """A policy is evaluated with another render profile than its training data was rendered with."""


@dataclass(frozen=True)
class RenderProfile:
    """Args:
        reflections: MuJoCo's reflection pass (``mjRND_REFLECTION``).
        multisamples: offscreen MSAA samples; None keeps the model's own (MuJoCo's default, 4).
        max_mesh_triangles: visual meshes with more faces are simplified to about this many; None keeps them.
        max_texture_size: textures larger than this (pixels, either side) are downsampled; None keeps them.
    """

    name: str
    reflections: bool
    multisamples: int | None
    max_mesh_triangles: int | None
    max_texture_size: int | None = None

    def prepare(self, model: mujoco.MjModel) -> None:
        """Make ``model`` draw as the profile draws, in place: its offscreen samples, its visual-only
        meshes simplified, its textures shrunk. None of this is read by the physics (no colliding
        mesh, no mass, no joint), so a simulated model is rendered itself rather than from a copy
        (a LIBERO scene's compiled model is about 120 MB). Preparing a model twice changes nothing."""
        if self.multisamples is not None:
            model.vis.quality.offsamples = self.multisamples
        if self.max_mesh_triangles is not None:
            simplify_visual_meshes(model, self.max_mesh_triangles)
        if self.max_texture_size is not None:
            downsample_textures(model, self.max_texture_size)

    def prepare_xml(self, xml: str) -> str:
        """The MJCF text ``xml`` of a model to compile for this profile: without the meshes nothing uses
        (any profile: no pixel and no state depends on them), and its visual-only meshes read from
        simplified copies (``with_simplified_visual_meshes``) where the profile simplifies meshes, so
        the compiled model never holds the full meshes; ``prepare`` then finds them simplified."""
        xml = without_unused_meshes(xml)
        if self.max_mesh_triangles is None:
            return xml
        return with_simplified_visual_meshes(xml, self.max_mesh_triangles)

    def configure(self, scene: mujoco.MjvScene) -> None:
        """Set the profile's render flags on ``scene`` (once, where the renderer is made)."""
        scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = int(self.reflections)


def downsample_textures(model: mujoco.MjModel, max_size: int) -> None:
    """Shrink, in place, every 2-D and cube texture of ``model`` larger than ``max_size`` on a side
    (area averaging), written at the start of its slot in ``tex_data``. A 2-D texture keeps its
    aspect; a cube texture (one square face, or six stacked) shrinks face by face."""
    kinds = (mujoco.mjtTexture.mjTEXTURE_2D, mujoco.mjtTexture.mjTEXTURE_CUBE)
    for i in np.flatnonzero(np.isin(model.tex_type, [int(k) for k in kinds])):
        w, h, c = int(model.tex_width[i]), int(model.tex_height[i]), int(model.tex_nchannel[i])
        cube = model.tex_type[i] == mujoco.mjtTexture.mjTEXTURE_CUBE
        side = w if cube else max(w, h)
        if side <= max_size or (cube and h % w):
            continue
        adr = model.tex_adr[i]
        image = model.tex_data[adr : adr + w * h * c].reshape(h, w, c)
        small = np.concatenate([shrink_image(face, max_size) for face in (np.split(image, h // w) if cube else [image])])
        model.tex_data[adr : adr + small.size] = small.reshape(-1)
        model.tex_width[i], model.tex_height[i] = small.shape[1], small.shape[0]


def shrink_image(image: np.ndarray, max_size: int) -> np.ndarray:
    """``image`` (H, W, C) area-averaged to at most ``max_size`` pixels on its longer side, its aspect kept
    (each side rounded); an image that fits is returned as it is."""
    h, w = image.shape[:2]
    if max(h, w) <= max_size:
        return image
    scale = max_size / max(h, w)
    size = (max(1, round(w * scale)), max(1, round(h * scale)))
    return cv2.resize(image, size, interpolation=cv2.INTER_AREA).reshape(size[1], size[0], *image.shape[2:])


RENDER_PROFILES = {
    "fast": RenderProfile("fast", reflections=False, multisamples=0, max_mesh_triangles=2000, max_texture_size=512),
    "libero": RenderProfile("libero", reflections=True, multisamples=None, max_mesh_triangles=None),
}


def render_profile(name: str) -> RenderProfile:
    """The profile called ``name``; an unknown name raises ValueError listing the known ones."""
    if name not in RENDER_PROFILES:
        raise ValueError(f"unknown render profile {name!r}; choose one of {sorted(RENDER_PROFILES)}")
    return RENDER_PROFILES[name]


def dataset_render_profile(dataset_root: str | Path) -> str | None:
    """The profile a local dataset's images were rendered with (None: not recorded, e.g. camera data)."""
    return read_dataset_metadata(dataset_root).get(RENDER_PROFILE_KEY)


def trained_render_profile(pretrained_path: str | Path) -> str | None:
    """The profile of a checkpoint's training images: its config's ``render_profile`` (SkelWAM), else
    that of its training dataset when that dataset is on this machine (``train_config.json``); None
    when neither says."""
    folder = Path(pretrained_path)
    config = checkpoint_config(pretrained_path)
    if config.get(RENDER_PROFILE_KEY):
        return config[RENDER_PROFILE_KEY]
    train_config = folder / "train_config.json"
    if train_config.is_file():
        root = json.loads(train_config.read_text()).get("dataset", {}).get("root")
        if root:
            return dataset_render_profile(root)
    return None


def checkpoint_config(pretrained_path: str | Path) -> dict:
    """A checkpoint's ``config.json`` (local folder, else the Hub); {} when there is none to read."""
    folder = Path(pretrained_path)
    config = folder / "config.json" if folder.is_dir() else _hub_config(str(pretrained_path))
    return json.loads(config.read_text()) if config is not None and config.is_file() else {}


def _hub_config(repo_id: str) -> Path | None:
    """A Hub checkpoint's config.json (the download lerobot-eval makes anyway); None when unreachable."""
    from huggingface_hub import hf_hub_download

    try:
        return Path(hf_hub_download(repo_id, "config.json"))
    except Exception:  # not a repo id, offline, or no such file: nothing to check against
        return None


def check_render_profile(pretrained_path: str | Path, env_profile: str) -> None:
    """Raise RenderProfileMismatchError when the checkpoint at ``pretrained_path`` was trained on
    images of another profile than ``env_profile``."""
    trained = trained_render_profile(pretrained_path)
    if trained is not None and trained != env_profile:
        raise RenderProfileMismatchError(
            f"the policy at {pretrained_path} was trained on images rendered with the {trained!r} profile; this env "
            f"renders with {env_profile!r}. Evaluate with --env.render_profile={trained} (or retrain).")
