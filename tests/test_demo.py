"""The main job runs end to end and writes its montage."""

import subprocess
import sys

import numpy as np
from PIL import Image


def test_demo_writes_the_montage_and_prints_every_state(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "lerobot_skelwam.demo", "--output-dir", str(tmp_path), "--size", "96"],
        capture_output=True, text=True, timeout=600,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    montage = tmp_path / "skeleton_montage.png"
    image = np.asarray(Image.open(montage))
    assert image.shape[0] > 300 and image.std() > 10  # a real picture, not a blank canvas
    rows = [line for line in out.stdout.splitlines() if line.split()[:1] and line.split()[0] in ("panda", "ur5e", "feagine_a03")]
    assert len(rows) == 3
    assert f"output folder: {tmp_path.resolve()}" in out.stdout
