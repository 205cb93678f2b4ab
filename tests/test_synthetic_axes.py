"""Every DOF of the synthetic stand-in moves its body part the documented anatomical way.

Each case poses the stand-in with the reference forward function at two nearby angles inside
the DOF's range (10 % of the range apart, around 0 or the range end nearest to it) and
checks that a marker carried by a bone moves mostly along the expected world direction
(Y up, facing +Z, the body's left +X). Left-side cases are the right-side ones mirrored
(X negated), except the scapula, whose offset formula negates both angles on the left
(see skel2mjcf/synthetic/frames.py).
"""

from __future__ import annotations

import numpy as np
import pytest

from skel2mjcf.skel.forward import SkelReference, scapula_offset, spine_offset
from skel2mjcf.skel.skeleton import DOF_NAMES, DOF_RANGES

_R_TO_L = {1: 6, 2: 7, 3: 8, 4: 9, 5: 10, 14: 19, 15: 20, 16: 21, 17: 22, 18: 23}
_X, _Y, _Z = np.eye(3)

# DOF name: (joint carrying the marker, marker = J[joint] + offset (right side), direction)
_CASES: dict[str, tuple[int, tuple[float, float, float], np.ndarray]] = {
    "pelvis_tilt": (13, (0, 0, 0), -_Z),  # posterior tilt: the trunk leans back
    "pelvis_list": (13, (0, 0, 0), -_X),  # the trunk leans to the right
    "pelvis_rotation": (12, (0, 0.1, 0.15), _X),  # the chest turns to face the left
    "hip_flexion_r": (3, (0, 0, 0), _Z),  # the foot swings forward
    "hip_adduction_r": (3, (0, 0, 0), _X),  # toward the midline
    "hip_rotation_r": (5, (0, 0, 0.05), _X),  # internal: the toes turn in
    "knee_angle_r": (3, (0, 0, 0), -_Z),  # flexion: the shank swings back
    "ankle_angle_r": (5, (0, 0, 0.03), _Y),  # dorsiflexion: toes up
    "subtalar_angle_r": (4, (0, -0.04, 0.05), _X),  # inversion: the sole turns medially
    "mtp_angle_r": (5, (0, 0, 0.05), _Y),  # toes up
    "lumbar_bending": (13, (0, 0, 0), -_X),  # toward the right
    "lumbar_extension": (13, (0, 0, 0), -_Z),  # backward
    "lumbar_twist": (12, (0, 0.1, 0.15), _X),  # face the left
    "thorax_bending": (13, (0, 0.1, 0), -_X),
    "thorax_extension": (13, (0, 0.1, 0), -_Z),
    "thorax_twist": (13, (0, 0.1, 0.15), _X),
    "head_bending": (13, (0, 0.25, 0), -_X),
    "head_extension": (13, (0, 0.25, 0), -_Z),  # the head tilts back
    "head_twist": (13, (0, 0.2, 0.15), _X),
    "scapula_abduction_r": (15, (0, 0, 0), _Z),  # protraction
    "scapula_elevation_r": (15, (0, 0, 0), -_Y),  # down and out along the ellipse
    "scapula_upward_rot_r": (14, (0, -0.1, 0), -_Z),  # about the lateral axis
    "shoulder_r_x": (16, (0, 0, 0), -_Y),  # adduction: the arm comes down
    "shoulder_r_y": (15, (0, 0, 0.05), -_Y),  # internal rotation
    "shoulder_r_z": (16, (0, 0, 0), _Z),  # horizontal flexion: the arm goes forward
    "elbow_flexion_r": (18, (0, 0, 0), _Z),  # the hand comes forward
    "pro_sup_r": (17, (0, 0, 0.04), -_Y),  # pronation: the thumb side turns down
    "wrist_flexion_r": (18, (-0.15, 0, 0), -_Y),  # fingers toward the palm
    "wrist_deviation_r": (18, (-0.15, 0, 0), -_Z),  # ulnar: toward the little finger
}
_LEFT_SCAPULA = {"scapula_abduction_l": -_Z, "scapula_elevation_l": _Y}


def _is_right(name: str) -> bool:
    return name.endswith("_r") or "_r_" in name


def _left(name: str) -> str:
    return name[:-2] + "_l" if name.endswith("_r") else name.replace("_r_", "_l_")


def _all_cases() -> list[tuple[str, int, np.ndarray, np.ndarray]]:
    cases = []
    for name, (joint, offset, direction) in _CASES.items():
        cases.append((name, joint, np.array(offset, dtype=float), direction))
        if _is_right(name):
            mirror = np.array([-1.0, 1.0, 1.0])
            left_dir = _LEFT_SCAPULA.get(_left(name), direction * mirror)
            cases.append((_left(name), _R_TO_L[joint], np.array(offset) * mirror, left_dir))
    return cases


def _marker(ref: SkelReference, dof: int, angle: float, joint: int, offset: np.ndarray):
    poses = np.zeros((1, 46))
    poses[0, dof] = angle
    out = ref.forward(poses, np.zeros(10), skeleton_mesh=False, skin=False)
    rest = out.rest_joints[0, joint]
    transform = out.joint_transforms[0, joint]
    return transform[:3, :3] @ (rest + offset - rest) + transform[:3, 3]


@pytest.fixture(scope="module")
def reference(synthetic_model) -> SkelReference:
    return SkelReference(synthetic_model)


@pytest.mark.parametrize(
    ("name", "joint", "offset", "direction"), _all_cases(), ids=[c[0] for c in _all_cases()]
)
def test_dof_moves_the_anatomical_way(reference, name, joint, offset, direction):
    dof = DOF_NAMES.index(name)
    lo, hi = DOF_RANGES[dof]
    span = hi - lo
    centre = np.clip(0.0, lo + 0.1 * span, hi - 0.1 * span)
    a, b = centre - 0.05 * span, centre + 0.05 * span
    move = _marker(reference, dof, b, joint, offset) - _marker(reference, dof, a, joint, offset)
    assert np.linalg.norm(move) > 1e-3, f"{name} barely moves the marker: {move}"
    cosine = move @ direction / np.linalg.norm(move)
    assert cosine > 0.5, f"{name}: marker moved {move}, expected along {direction}"


def test_left_axes_mirror_right_axes(reference):
    """Same sign, same anatomical motion: left axis = -S · right axis (S mirrors X)."""
    axes = reference.dof_axes(np.zeros(10))[0]
    for k, name in enumerate(DOF_NAMES):
        if not _is_right(name) or name.startswith("scapula_abduction") or "elevation" in name:
            continue
        left = axes[DOF_NAMES.index(_left(name))]
        mirrored = -axes[k] * np.array([-1.0, 1.0, 1.0])
        cosine = left @ mirrored / np.linalg.norm(left) / np.linalg.norm(mirrored)
        assert cosine > 0.95, f"{name}: left axis {left} does not mirror right {axes[k]}"


@pytest.mark.parametrize(("joint", "bend", "ext"), [(11, 17, 18), (12, 20, 21), (13, 23, 24)])
def test_spine_offsets_follow_the_rotation(reference, joint, bend, ext):
    """The constant-curvature offset moves the joint the way its own rotation turns it."""
    model = reference.model
    axes = reference.dof_axes(np.zeros(10))[0]
    rest = reference.rest_joints(np.zeros(10))[0]
    up = rest[joint] - rest[model.parents[joint]]
    length = abs(up[1])
    for dof, which in ((bend, 0), (ext, 1)):
        angles = [0.2, 0.0] if which == 0 else [0.0, 0.2]
        shift = spine_offset(angles[0], angles[1], length)
        turned = np.cross(axes[dof], up) * 0.2  # first-order motion of the rotated offset
        assert shift @ turned > 0.5 * np.linalg.norm(shift) * np.linalg.norm(turned), (
            f"{DOF_NAMES[dof]}: offset {shift} against rotation {turned}"
        )


@pytest.mark.parametrize(("side", "joint", "ab", "el"), [("r", 14, 26, 27), ("l", 19, 36, 37)])
def test_scapula_offsets_follow_the_rotation(reference, side, joint, ab, el):
    """The ellipsoid offset moves the shoulder the way the scapula's rotation turns it."""
    axes = reference.dof_axes(np.zeros(10))[0]
    rest = reference.rest_joints(np.zeros(10))[0]
    w, h = reference.scapula_dims(np.zeros(10))[0]
    arm = rest[joint + 1] - rest[joint]  # scapula -> shoulder joint
    el0 = -0.25
    for dof, (da, de) in ((ab, (0.05, 0.0)), (el, (0.0, 0.05))):
        shift = scapula_offset(side, da, el0 + de, w, h) - scapula_offset(side, 0.0, el0, w, h)
        turned = np.cross(axes[dof], arm) * 0.05
        assert shift @ turned > 0.3 * np.linalg.norm(shift) * np.linalg.norm(turned), (
            f"{DOF_NAMES[dof]}: offset {shift} against rotation {turned}"
        )
