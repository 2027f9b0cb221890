"""The frames of the stored render reference (tests/render/data/render_reference.npz).

``python tests/support/reference_frames.py`` rewrites the reference from the current code;
do that only when a change is *meant* to change images or truth, and say so in the commit.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[2]
REFERENCE = Path(__file__).resolve().parents[1] / "render" / "data" / "render_reference.npz"
SCALE = 0.25
#: (name, preset, frame index, render seed)
FRAMES = (("checkerboard", "shao2018_checkerboard", 0, 11), ("stripe", "shao2018_cylinder", 3, 12))


def render_frame(name: str, variant: str, seed: int) -> Any:
    """Noise-free photons and truth of one reference frame (built-in meshes, no CAD)."""
    from boresim.render.checkerboard import CheckerboardSource
    from boresim.render.stripe import StripeSource
    from boresim.scene import load_scene, with_image_scale

    _, preset, index, _ = next(f for f in FRAMES if f[0] == name)
    scene = with_image_scale(load_scene(REPO / "scenes" / f"{preset}.toml"), SCALE)
    src = CheckerboardSource() if name == "checkerboard" else StripeSource()
    spec = src.specs(scene)[index]
    spec.params["render_seed"] = seed
    return src.render(scene, spec, variant)


def main() -> None:
    from boresim.render.variant import choose_variant

    variant = choose_variant()
    arrays: dict[str, np.ndarray] = {}
    for name, _, _, seed in FRAMES:
        fr = render_frame(name, variant, seed)
        arrays[f"{name}/photons"] = np.asarray(fr.photons, dtype=np.float32)
        for k, v in fr.truth.items():
            arrays[f"{name}/truth/{k}"] = np.asarray(v)
    REFERENCE.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(REFERENCE, **arrays)
    print(f"{REFERENCE}: {len(arrays)} arrays ({variant})")


if __name__ == "__main__":
    main()
