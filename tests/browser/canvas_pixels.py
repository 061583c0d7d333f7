"""Reading a screenshot of the 3D canvas: the scene tests judge what was drawn by its pixels."""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np
from PIL import Image


def canvas_rgb(png: bytes, name: str = "") -> np.ndarray:
    """The screenshot as RGB floats with the coloured orientation gizmo (lower-left) blanked;
    kept as ``<name>.png`` under $SCENE_SHOTS when that folder is set, for a human to look at."""
    if name and os.environ.get("SCENE_SHOTS"):
        Path(os.environ["SCENE_SHOTS"], f"{name}.png").write_bytes(png)
    rgb = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)
    rgb[-90:, :90] = 255.0
    return rgb


def coloured(rgb: np.ndarray) -> int:
    """How many pixels are strongly coloured (max − min channel > 50): the background and grid are
    grey, the bodies, links, centres of mass and arrows coloured."""
    return int(((rgb.max(axis=2) - rgb.min(axis=2)) > 50).sum())
