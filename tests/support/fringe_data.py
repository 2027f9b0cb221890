"""A fringe dataset written with ``DatasetWriter`` in the layout ``boresim.render.fringe``
produces (frame ids ``fringe-PPPP-SS-KIND-AXIS-KK`` and ``checkerboard-PPPP``, the
``pattern`` entry, truth ``proj_uv``/``mask``/``position_cam_mm``), from the analytic
synthesis: the projector reader and commands are tested without the renderer."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from checkerboard_images import draw_checkerboard, make_writer

from boresim.calib import fringe as F
from boresim.calib.camera.observations import board_points
from boresim.geom import Plane
from boresim.synth import fringe as SF
from boresim.synth import projector as SP
from boresim.transforms import apply, euler_xyz_deg, rotvec

CAM, PROJ, T_CP = SP.trapezoid_rig(4)
BOARD = (8, 6)
SQUARE = 15.0
SETS = [
    ("trapezoidal", 32.0, 3, 10),
    ("gray", 32.0, 3, 10),
]


def _scene() -> dict[str, object]:
    rot = np.degrees(rotvec(T_CP[:3, :3]))
    assert np.allclose(euler_xyz_deg((-20.0, -14.0, 0.0)), T_CP[:3, :3])
    return {
        "name": "test-fringe",
        "projector": {
            "resolution": [1024, 768],
            "fx_px": PROJ.fx,
            "fy_px": PROJ.fy,
            "cx_px": PROJ.cx,
            "cy_px": PROJ.cy,
            "dist": [0.0] * 5,
            "T_cam_proj": {
                "rotation_deg": [-20.0, -14.0, 0.0],
                "translation_mm": T_CP[:3, 3].tolist(),
            },
        },
        "rotvec_deg": rot.tolist(),
    }


def write_fringe_dataset(root: Path, n_poses: int, rng: np.random.Generator) -> Path:
    scene = _scene()
    rig = {"projector": {"resolution": scene["projector"]["resolution"]}}  # type: ignore[index]
    w = make_writer(root, CAM, {"bit_depth": 12}, scene, rig)
    X = board_points(BOARD, SQUARE)
    for i in range(n_poses):
        T = SP.trapezoid_board_pose(i)
        q = CAM.project(apply(T, X))
        img = draw_checkerboard(CAM, T, BOARD, SQUARE, ss=4)
        dn = np.clip(np.round(40 + 3000 * img + 4 * rng.standard_normal(img.shape)), 0, 4095)
        w.write_frame(
            f"checkerboard-{i:04d}",
            dn.astype(np.uint16),
            {"corners_px": q, "object_points_mm": X, "visible": np.ones(len(X), bool)},
            {
                "kind": "checkerboard",
                "pattern": {"inner_corners": list(BOARD), "square_mm": SQUARE},
            },
            {"T_cam_target": T},
        )
        specs = [
            F.PatternSpec(k, a, p, n_steps=n, n_bits=b)  # type: ignore[arg-type]
            for k, p, n, b in SETS
            for a in ("x", "y")
        ]
        syn = SF.synthesize_fringe(
            CAM,
            PROJ,
            T_CP,
            Plane.from_pose(T),
            specs,
            rng,
            signal_dn=800.0,
            offset_dn=20.0,
            noise_dn=0.7,
            gain_dn_per_e=0.1,
            quantize=True,
            full_scale_dn=4095.0,
        )
        truth = {"proj_uv": syn.proj_uv, "mask": syn.mask, "position_cam_mm": syn.position_cam_mm}
        # the renderer writes the pose's truth with every frame; the reader needs it once
        # (first fringe frame of the pose), which keeps this test fast
        for n_st, st in enumerate(syn.stacks):
            j = [s[0] for s in SETS].index(st.spec.kind)
            for k, img in enumerate(st.images):
                fid = f"fringe-{i:04d}-{j:02d}-{st.spec.kind}-{st.spec.axis}-{k:02d}"
                first = n_st == 0 and k == 0
                ref = fid if first else f"fringe-{i:04d}-00-{syn.stacks[0].spec.kind}-x-00"
                w.write_frame(
                    fid,
                    img.astype(np.uint16),
                    truth if first else {},
                    {
                        "kind": "fringe",
                        "pattern": {
                            "kind": st.spec.kind,
                            "axis": st.spec.axis,
                            "shift_index": k,
                            "count": st.spec.count,
                            "period_px": None if st.spec.kind == "gray" else 32.0,
                            "n_bits": 10 if st.spec.kind == "gray" else None,
                        },
                    },
                    {"T_cam_target": T, "T_cam_proj": T_CP, "truth_frame": ref},
                )
    return root
