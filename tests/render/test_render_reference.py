"""Speed work changes nothing else: frames rendered now against a stored reference.

The reference (tests/render/data/render_reference.npz, written by reference_frames.py) holds
the noise-free photons and the truth of a quarter-size checkerboard and stripe frame. The
truth must be identical; the photons must differ from the reference by no more than a
render with another sampler seed differs from this one (the render noise).
"""

from __future__ import annotations

import numpy as np
import pytest
from reference_frames import FRAMES, REFERENCE, render_frame


@pytest.mark.slow
@pytest.mark.parametrize("name", [f[0] for f in FRAMES])
def test_frame_matches_the_stored_reference(variant: str, name: str) -> None:
    seed = next(f[3] for f in FRAMES if f[0] == name)
    with np.load(REFERENCE) as z:
        ref = {k.split("/", 1)[1]: z[k] for k in z.files if k.startswith(f"{name}/")}
    frame = render_frame(name, variant, seed)
    truth_keys = {k.split("/", 1)[1] for k in ref if k.startswith("truth/")}
    assert truth_keys == set(frame.truth)
    for k in truth_keys:
        np.testing.assert_array_equal(frame.truth[k], ref[f"truth/{k}"], err_msg=k)
    now = np.asarray(frame.photons, dtype=np.float64)
    old = ref["photons"].astype(np.float64)
    other = np.asarray(render_frame(name, variant, seed + 1).photons, dtype=np.float64)
    noise = float(np.sqrt(np.mean((other - now) ** 2)))
    assert noise > 0  # the seeds do decorrelate the sampler
    assert float(np.sqrt(np.mean((now - old) ** 2))) <= 1.5 * noise
    assert abs(now.sum() / old.sum() - 1.0) <= 5e-3
