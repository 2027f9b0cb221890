"""The stripe through the CAD mesh is the stripe through the analytic mesh, and the truth's.

Station 3 of the Shao 2018 cylinder (z = 50 mm, smooth bore) and station 1 (a stepped section)
at quarter size, rendered from the CadQuery PLY and from the built-in exact heightfield.
Before the mirror half-space was clipped (not dropped) the CAD mesh lost its long axial
triangles that cross a mirror plane, and 60 % of the truth centreline was dark.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from boresim.check import check_dataset
from boresim.scene import load_scene, with_image_scale

REPO = Path(__file__).resolve().parents[2]


def _centroids(img: np.ndarray, v: np.ndarray, r: int = 4) -> np.ndarray:
    """Background-subtracted centroid across the line in each column with a truth v."""
    out = np.full(img.shape[1], np.nan)
    for c in np.nonzero(np.isfinite(v))[0]:
        v0 = round(float(v[c]))
        lo, hi = max(0, v0 - r), min(img.shape[0], v0 + r + 1)
        w = np.clip(img[lo:hi, c] - np.median(img[:, c]), 0, None)
        if w.sum() > 0:
            out[c] = (w * np.arange(lo, hi)).sum() / w.sum()
    return out


@pytest.mark.slow
@pytest.mark.parametrize("station", [3, 1])
def test_cad_and_analytic_meshes_light_the_same_stripe(
    tmp_path: Path, variant: str, station: int
) -> None:
    import cv2

    from boresim.geometry import build
    from boresim.render.pipeline import render_dataset
    from boresim.render.stripe import StripeSource

    scene = with_image_scale(load_scene(REPO / "scenes" / "shao2018_cylinder.toml"), 0.25)
    geometry = build(scene)
    out = {}
    for name, src in (
        ("cad", StripeSource(geometry=geometry, band_spp=256)),
        ("analytic", StripeSource(band_spp=256)),
    ):

        class One:
            kind = src.kind

            def specs(self, s, src=src):  # type: ignore[no-untyped-def]
                return [src.specs(s)[station]]

            def render(self, *a, src=src):  # type: ignore[no-untyped-def]
                return src.render(*a)

        ds = tmp_path / name
        render_dataset(scene, ds, sources=[One()], variant=variant)
        report = check_dataset(ds)
        assert report.ok, (name, report.failures)  # the truth agrees with this render
        img = cv2.imread(str(ds / "images" / "000000.png"), cv2.IMREAD_UNCHANGED).astype(float)
        with np.load(ds / "truth" / "000000.npz") as z:
            v = z["stripe_px"][0, :, 1]
        out[name] = (img, v)
    (img_c, v_c), (img_a, v_a) = out["cad"], out["analytic"]
    np.testing.assert_array_equal(np.isfinite(v_c), np.isfinite(v_a))
    ok = np.isfinite(v_c)
    lit_c = img_c.max(axis=0) > 0.05 * img_c.max()
    lit_a = img_a.max(axis=0) > 0.05 * img_a.max()
    # the same lit columns, and every truth column lit in both
    assert (lit_c != lit_a).sum() <= 2
    assert lit_c[ok].all() and lit_a[ok].all()
    d = _centroids(img_c, v_c) - _centroids(img_a, v_a)
    smooth = ok.copy()
    for k in range(1, 4):  # away from step edges and shadow borders
        smooth[k:] &= ok[:-k] & (np.abs(v_c[k:] - v_c[:-k]) < 0.5 * k + 0.5)
        smooth[:-k] &= ok[k:] & (np.abs(v_c[k:] - v_c[:-k]) < 0.5 * k + 0.5)
    d = d[smooth & np.isfinite(d)]
    assert len(d) > 100
    assert abs(d.mean()) <= 0.02
    assert np.sqrt(np.mean(d**2)) <= 0.05  # both images carry sensor noise
