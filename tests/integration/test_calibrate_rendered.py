"""Rendered images → detected corners → calibration: the whole camera chain on the renderer's
output (not on points), scored against the true camera of the scene. The rig is ideal (no
print-scale error), so the only errors are the injected noise's."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from boresim.calib.camera import calibrate_camera
from boresim.calib.camera.io import load_observations
from boresim.evaluate.camera import evaluate
from boresim.evaluate.truth import open_truth
from boresim.render.checkerboard import CheckerboardSource
from boresim.render.pipeline import render_dataset
from boresim.scene import Tolerances, load_scene, with_image_scale

SCENES = Path(__file__).resolve().parents[2] / "scenes"


@pytest.fixture(scope="module")
def shao2018_small(tmp_path_factory: pytest.TempPathFactory, variant: str) -> Path:
    scene = with_image_scale(load_scene(SCENES / "shao2018_checkerboard.toml"), 0.25)  # 348x260
    scene = scene.model_copy(update={"tolerances": Tolerances.ideal()})
    out = tmp_path_factory.mktemp("shao2018-small")
    render_dataset(scene, out, sources=[CheckerboardSource()], variant=variant)
    return out


def test_rendered_shao2018_set_calibrates_to_the_truth(shao2018_small: Path) -> None:
    loaded = load_observations(shao2018_small, timeout_s=None)
    obs = loaded.observations
    assert obs.n_views == 15, [f.reason for f in loaded.frames if not f.ok]
    t = open_truth(shao2018_small)
    truth = t.camera_model()
    # Detected corners against the analytic projection: detector + render + sensor noise.
    rms = []
    for vid, q in zip(obs.view_ids, obs.image_points, strict=True):
        qt = t.arrays(vid)["corners_px"]
        if np.linalg.norm(q[::-1] - qt) < np.linalg.norm(q - qt):
            q = q[::-1]  # a symmetric board: the detector's orientation may be the other
        rms.append(float(np.sqrt(np.mean(np.sum((q - qt) ** 2, axis=1)))))
    assert max(rms) < 0.15, rms  # type: ignore[type-var]
    for method in ("zhang", "opencv"):
        res = calibrate_camera(obs, method)
        assert res, getattr(res, "reason", "")
        ev = evaluate(truth, res)  # type: ignore[arg-type]
        for name in ("fx", "fy", "cx", "cy"):
            e = ev.params[name]
            # Within 4 reported standard deviations (the std is honest: tests/calib) and
            # within 1 % (Shao 2018's own errors are 0.5–2.5 %).
            assert abs(e.abs_error) < 4 * e.std, (method, name, e)
            assert abs(e.rel_error) < 0.01, (method, name, e)
        # The residual is the corner noise: RMS ≈ √2·σ with σ ~ the detection error.
        assert ev.rms_px < 2 * float(np.sqrt(np.mean(np.square(rms)))) + 0.02
