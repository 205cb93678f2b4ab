"""OpenSim motion → SKEL poses, by fitting SKEL's bones to the OpenSim model's bodies.

Correspondence (:data:`BONES`): pelvis, femur, tibia, talus, calcn, toes, torso →
thorax, head, humerus, ulna, radius and hand, each side. The OpenSim bodies' frames and
joint centres come from the model's own forward kinematics
(:class:`~skel2mjcf.convert.opensim_model.OpenSimModel`), mapped into SKEL's world by
:mod:`skel2mjcf.convert.frames`.

Body frames of two different models do not share axes, so each bone's orientation offset
``C_b`` is **calibrated** once, at the OpenSim model's neutral pose (every coordinate 0:
standing, arms hanging down): SKEL is first fitted to that pose from conventions-free
quantities only (long-bone directions between joint centres, and hinge axes of the knee,
ankle, subtalar, toe, elbow, forearm and wrist joints, measured on both models), giving
SKEL's neutral pose ``q_n``; then ``C_b = (W·R_b^osim)ᵀ·R_b^skel(q_n)``. Every frame's
target orientation is ``W·R_b^osim(t)·C_b``, so the angle conventions of the model (e.g.
gait2392's negative knee flexion, arm angles measured from hanging down) never matter.
Models without arms get SKEL arms hanging down (elbow axis lateral). Joint-centre
positions are scaled to the SKEL body by the ratio of leg lengths (hip-knee-ankle). Each
frame is fitted body first, arms after (:func:`fit_body_then_arms`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skel2mjcf.convert.fit import (
    PoseSolution,
    Targets,
    axis_jacobian,
    direction_jacobian,
    fit_poses,
)
from skel2mjcf.convert.frames import rotations_to_skel, to_skel
from skel2mjcf.convert.opensim_model import BodyPoses, OpenSimModel
from skel2mjcf.convert.rhythm import scapula_angles
from skel2mjcf.convert.solver import RowMemo, least_squares
from skel2mjcf.skel.forward import SkelReference, pelvis_angles
from skel2mjcf.skel.skeleton import (
    DOF_JOINT,
    DOF_NAMES,
    DOF_RANGES,
    JOINT_NAMES,
    LEG_DOFS,
    NUM_DOFS,
)

SIDES = ("r", "l")


def _sided(names: dict[str, tuple[str, ...]]) -> dict[str, tuple[str, ...]]:
    out = {}
    for key, value in names.items():
        if "{s}" in key:
            for side in SIDES:
                out[key.format(s=side)] = tuple(v.format(s=side) for v in value)
        else:
            out[key] = value
    return out


#: SKEL joint → candidate OpenSim body names (the first one the model has is used).
BONES = _sided({
    "pelvis": ("pelvis",), "femur_{s}": ("femur_{s}",), "tibia_{s}": ("tibia_{s}",),
    "talus_{s}": ("talus_{s}",), "calcn_{s}": ("calcn_{s}",), "toes_{s}": ("toes_{s}",),
    "thorax": ("torso", "thorax"), "head": ("head",),
    "humerus_{s}": ("humerus_{s}",), "ulna_{s}": ("ulna_{s}",),
    "radius_{s}": ("radius_{s}",), "hand_{s}": ("hand_{s}",),
})  # fmt: skip
#: Bones used for the calibration and the reported errors but not as orientation targets:
#: forearm rotation and wrist stay at the calibrated neutral pose (pro_sup, wrist DOFs),
#: because SKEL's pronation range does not contain the neutral of every OpenSim model.
UNFITTED_BONES = tuple(f"{b}_{s}" for s in ("r", "l") for b in ("radius", "hand"))
#: Long bones whose direction is fitted: (name, SKEL from, SKEL to).
LONG_BONES = tuple(
    (f"{name}_{s}", f"{a}_{s}", f"{b}_{s}")
    for s in SIDES
    for name, a, b in (
        ("thigh", "femur", "tibia"), ("shank", "tibia", "talus"), ("foot", "calcn", "toes"),
        ("upper_arm", "humerus", "ulna"), ("forearm", "ulna", "hand"),
    )
)  # fmt: skip
#: Hinge DOF → SKEL joint it turns (the OpenSim body of that joint gives the axis).
HINGES = {
    f"{dof}_{s}": f"{joint}_{s}"
    for s in SIDES
    for dof, joint in (
        ("knee_angle", "tibia"), ("ankle_angle", "talus"), ("subtalar_angle", "calcn"),
        ("mtp_angle", "toes"), ("elbow_flexion", "ulna"), ("pro_sup", "radius"),
        ("wrist_flexion", "hand"),
    )
}  # fmt: skip
SPINE_DOFS = tuple(range(17, 23))
HEAD_DOFS = (23, 24, 25)
ARM_DOFS = {s: tuple(DOF_NAMES.index(f"{n}") for n in _arm) for s, _arm in (
    ("r", ("shoulder_r_x", "shoulder_r_y", "shoulder_r_z", "elbow_flexion_r", "pro_sup_r",
           "wrist_flexion_r", "wrist_deviation_r")),
    ("l", ("shoulder_l_x", "shoulder_l_y", "shoulder_l_z", "elbow_flexion_l", "pro_sup_l",
           "wrist_flexion_l", "wrist_deviation_l")),
)}  # fmt: skip
#: The arm DOFs fitted per frame (shoulder and elbow).
FITTED_ARM_DOFS = {s: dofs[:4] for s, dofs in ARM_DOFS.items()}
J = {name: i for i, name in enumerate(JOINT_NAMES)}
_CALIBRATION_PRIOR = 0.05
_DOWN = np.array([0.0, -1.0, 0.0])
_LATERAL = np.array([1.0, 0.0, 0.0])
#: Calibration starts of (shoulder_x, shoulder_z), rad.
_SHOULDER_STARTS = np.deg2rad([(x, z) for x in (-80.0, 0.0, 80.0) for z in (-80.0, 0.0, 80.0)])
_ARM_WORDS = ("arm", "shoulder", "elbow", "pro_sup", "wrist")


def _part(name: str) -> str:
    """Which independent part of the calibration a DOF or bone belongs to."""
    if any(word in name for word in _ARM_WORDS):
        return "r" if "r" in name.split("_") else "l"
    return "leg"


@dataclass(frozen=True)
class Mapping:
    """Which SKEL bones have an OpenSim body (``bodies``: SKEL joint → body name)."""

    bodies: dict[str, str]

    @classmethod
    def of(cls, model: OpenSimModel) -> Mapping:
        bodies = {}
        for joint, candidates in BONES.items():
            found = [c for c in candidates if c in model.bodies]
            if found:
                bodies[joint] = found[0]
        if "pelvis" not in bodies or not {"femur_r", "femur_l", "tibia_r", "tibia_l"} <= set(
            bodies
        ):
            raise ValueError(f"{model.path}: the model needs pelvis, femur and tibia bodies")
        return cls(bodies)

    def has_arm(self, side: str) -> bool:
        return {f"humerus_{side}", f"ulna_{side}"} <= set(self.bodies)

    @property
    def long_bones(self) -> list[tuple[str, str, str]]:
        return [lb for lb in LONG_BONES if {lb[1], lb[2]} <= set(self.bodies)]

    def free_dofs(self) -> np.ndarray:
        free = list(range(3)) + list(LEG_DOFS["r"] + LEG_DOFS["l"])
        if "thorax" in self.bodies:
            free += list(SPINE_DOFS)
        if "head" in self.bodies:
            free += list(HEAD_DOFS)
        for side in SIDES:
            if self.has_arm(side):
                free += list(FITTED_ARM_DOFS[side])
        return np.array(sorted(free))


class CalibrationFit:
    """Residuals and analytic Jacobian of the calibration (see the module doc): SKEL's
    long-bone directions against ``directions`` (D, 3) for joint ``pairs`` (D, 2), the
    world axes of ``hinge_dofs`` (H,) against ``hinge_axes`` (H, 3) up to sign (unit
    vectors, SKEL world), and a weak pull of the ``free`` DOFs to 0. The other DOFs stay
    at ``base`` (1, 46) rad; no translation. ``problems``: how many starts are solved."""

    def __init__(
        self,
        reference: SkelReference,
        betas: np.ndarray,
        base: np.ndarray,
        free: np.ndarray,
        pairs: np.ndarray,
        directions: np.ndarray,
        hinge_dofs: list[int],
        hinge_axes: np.ndarray,
        problems: int,
    ) -> None:
        self.reference, self.betas = reference, np.asarray(betas)[None]
        self.base, self.free = base, np.asarray(free)
        self.pairs, self.directions = pairs, directions
        self.hinge_dofs, self.hinge_axes = np.asarray(hinge_dofs, dtype=int), hinge_axes
        self._kinematics = RowMemo(problems, len(self.free), self._compute)

    def _compute(self, x: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint centres (B, 24, 3) and every DOF's world axis (B, 46, 3) at ``x``."""
        q = np.repeat(self.base, len(x), axis=0)
        q[:, self.free] = x
        out = self.reference.forward(q, self.betas, skin=False, skeleton_mesh=False)
        return out.joints, self.reference.world_dof_axes(self.betas, q, out.joint_transforms)

    def residual(self, x: np.ndarray, rows: np.ndarray) -> np.ndarray:
        joints, omega = self._kinematics(x, rows)
        vec = joints[:, self.pairs[:, 1]] - joints[:, self.pairs[:, 0]]
        vec /= np.linalg.norm(vec, axis=-1, keepdims=True)
        parts = [(vec - self.directions).reshape(len(x), -1)]
        if len(self.hinge_dofs):
            axes = omega[:, self.hinge_dofs]
            axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
            sign = np.sign(np.sum(axes * self.hinge_axes, axis=-1, keepdims=True))
            parts.append((axes - sign * self.hinge_axes).reshape(len(x), -1))
        parts.append(_CALIBRATION_PRIOR * x)
        return np.concatenate(parts, axis=1)

    def jacobian(self, x: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """(B, M, F): the residual's derivative (the axes' signs held)."""
        joints, omega = self._kinematics(x, rows)
        n_free = len(self.free)
        blocks = [direction_jacobian(joints, omega[:, self.free], DOF_JOINT[self.free],
                                     self.pairs)]  # fmt: skip
        if len(self.hinge_dofs):
            blocks.append(axis_jacobian(omega, self.hinge_dofs, self.free))
        flat = [b.reshape(len(x), -1, n_free) for b in blocks]
        flat.append(np.broadcast_to(_CALIBRATION_PRIOR * np.eye(n_free), (len(x),) + (n_free,) * 2))
        return np.concatenate(flat, axis=1)


def _humeral_elevation(poses: BodyPoses, mapping: Mapping) -> dict[str, np.ndarray]:
    """Angle of each upper arm from the torso's down axis (N,) rad; 0 without arms."""
    n = poses.rotations.shape[0]
    out = {}
    for side in SIDES:
        if not mapping.has_arm(side) or "thorax" not in mapping.bodies:
            out[side] = np.zeros(n)
            continue
        shoulder = poses.centres[:, poses.index(mapping.bodies[f"humerus_{side}"])]
        elbow = poses.centres[:, poses.index(mapping.bodies[f"ulna_{side}"])]
        arm = elbow - shoulder
        arm /= np.linalg.norm(arm, axis=-1, keepdims=True)
        down = -poses.rotations[:, poses.index(mapping.bodies["thorax"]), :, 1]
        out[side] = np.arccos(np.clip(np.sum(arm * down, axis=-1), -1.0, 1.0))
    return out


def _rest_pose(reference: SkelReference, elevation: dict[str, np.ndarray]) -> np.ndarray:
    """SKEL's pose for the DOFs that are never fitted: scapula rhythm, rest 0 elsewhere."""
    return np.clip(scapula_angles(reference, elevation), DOF_RANGES[:, 0], DOF_RANGES[:, 1]) * (
        np.isin(np.arange(NUM_DOFS), np.r_[26:29, 36:39])
    )


def calibrate(
    reference: SkelReference, betas: np.ndarray, model: OpenSimModel, mapping: Mapping
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """SKEL's pose ``q_n`` (46,) matching the OpenSim neutral pose, and each bone's
    orientation offset ``C_b`` (SKEL joint → (3, 3)); see the module doc."""
    names = tuple(mapping.bodies.values())
    neutral = model.default_pose(names)
    centres = to_skel(neutral.centres[0])
    body_index = {joint: names.index(body) for joint, body in mapping.bodies.items()}
    pairs, directions, labels = [], [], []
    for name, a, b in LONG_BONES:
        if a in body_index and b in body_index:
            d = centres[body_index[b]] - centres[body_index[a]]
            directions.append(d / np.linalg.norm(d))
        elif a.startswith(("humerus", "ulna")):
            directions.append(_DOWN)  # no arms in the model: SKEL's hang down
        else:
            continue
        pairs.append((J[a], J[b]))
        labels += [_part(name)] * 3
    hinge_dofs, hinge_axes = [], []
    for dof, joint in HINGES.items():
        axis = model.rotation_axis(mapping.bodies[joint]) if joint in mapping.bodies else None
        if axis is None and dof.startswith("elbow") and joint not in mapping.bodies:
            axis = _LATERAL
        elif axis is not None:
            axis = to_skel(axis)
        if axis is not None:
            hinge_dofs.append(DOF_NAMES.index(dof))
            hinge_axes.append(axis)
            labels += [_part(dof)] * 3
    pairs_arr, targets = np.array(pairs), np.array(directions)
    hinge_axes_arr = np.array(hinge_axes).reshape(-1, 3)
    base = _rest_pose(reference, {s: np.zeros(1) for s in SIDES})
    free = np.array(list(LEG_DOFS["r"] + LEG_DOFS["l"]) + list(ARM_DOFS["r"]) + list(ARM_DOFS["l"]))
    labels += [_part(DOF_NAMES[k]) for k in free]
    lower, upper = DOF_RANGES[free, 0], DOF_RANGES[free, 1]
    # Several starts for the shoulders (the arm can reach "down" through different
    # branches); each part of the body keeps its best start (the parts do not interact).
    starts = np.zeros((len(_SHOULDER_STARTS), len(free)))
    for side in SIDES:
        x_col = list(free).index(DOF_NAMES.index(f"shoulder_{side}_x"))
        z_col = list(free).index(DOF_NAMES.index(f"shoulder_{side}_z"))
        starts[:, [x_col, z_col]] = _SHOULDER_STARTS
    starts = np.clip(starts, lower, upper)
    fit = CalibrationFit(reference, betas, base, free, pairs_arr, targets, hinge_dofs,
                         hinge_axes_arr, len(starts))  # fmt: skip
    solved = least_squares(
        fit.residual, starts, lower, upper, iterations=60, jacobian=fit.jacobian
    ).x
    squared = fit.residual(solved, np.arange(len(solved))) ** 2
    labels_arr = np.array(labels)
    best = solved[0].copy()
    for part in ("leg", "r", "l"):
        row = int(np.argmin(squared[:, labels_arr == part].sum(axis=1)))
        columns = np.array([_part(DOF_NAMES[k]) == part for k in free])
        best[columns] = solved[row, columns]
    q_n = base[0].copy()
    q_n[free] = best
    oriented = reference.forward(q_n[None], fit.betas, skin=False, skeleton_mesh=False).joints_ori
    offsets = {
        joint: rotations_to_skel(neutral.rotations[0, index]).T @ oriented[0, J[joint]]
        for joint, index in body_index.items()
    }
    return q_n, offsets


def leg_scale(reference: SkelReference, betas: np.ndarray, neutral: BodyPoses, mapping: Mapping):
    """SKEL leg length / OpenSim leg length (hip-knee + knee-ankle, both sides), >0."""
    rest = reference.rest_joints(np.asarray(betas)[None])[0]
    skel = osim = 0.0
    for side in SIDES:
        chain = [f"femur_{side}", f"tibia_{side}", f"talus_{side}"]
        if not all(c in mapping.bodies for c in chain):
            chain = chain[:2] + [chain[1]]
        pts = [neutral.centres[0, neutral.index(mapping.bodies[c])] for c in chain]
        osim += np.linalg.norm(pts[1] - pts[0]) + np.linalg.norm(pts[2] - pts[1])
        skel += np.linalg.norm(rest[J[chain[1]]] - rest[J[chain[0]]]) + np.linalg.norm(
            rest[J[chain[2]]] - rest[J[chain[1]]]
        )
    return skel / osim


@dataclass(frozen=True)
class OpenSimFit:
    """The fitted motion and what the report needs about it (SKEL world)."""

    solution: PoseSolution
    targets: Targets
    mapping: Mapping
    scale: float
    neutral_pose: np.ndarray
    osim_centres: np.ndarray  # (N, B, 3) scaled OpenSim joint centres, bodies as mapping
    long_bones: list[tuple[str, str, str]]


def fit_opensim_motion(
    reference: SkelReference,
    betas: np.ndarray,
    model: OpenSimModel,
    values: dict[str, np.ndarray],
) -> OpenSimFit:
    """Fit SKEL to OpenSim coordinate ``values`` (name → (N,), rad / m) of ``model``."""
    mapping = Mapping.of(model)
    q_n, offsets = calibrate(reference, betas, model, mapping)
    names = tuple(mapping.bodies.values())
    poses = model.body_poses(names, values)
    scale = leg_scale(reference, betas, model.default_pose(names), mapping)
    every = {j: k for k, j in enumerate(mapping.bodies)}
    joints = [j for j in mapping.bodies if j not in UNFITTED_BONES]
    bones = np.array([J[j] for j in joints])
    rotations = np.stack(
        [rotations_to_skel(poses.rotations[:, every[j]]) @ offsets[j] for j in joints], axis=1
    )
    centres = scale * to_skel(poses.centres)
    long_bones = mapping.long_bones
    pairs = np.array([(J[a], J[b]) for _, a, b in long_bones])
    vec = np.stack([centres[:, every[b]] - centres[:, every[a]] for _, a, b in long_bones], 1)
    directions = vec / np.linalg.norm(vec, axis=-1, keepdims=True)
    root = 0.5 * (centres[:, every["femur_r"]] + centres[:, every["femur_l"]])
    n = root.shape[0]
    base = np.repeat(q_n[None], n, axis=0)
    rhythm = _rest_pose(reference, _humeral_elevation(poses, mapping))
    base[:, np.r_[26:29, 36:39]] = rhythm[:, np.r_[26:29, 36:39]]
    free = mapping.free_dofs()
    targets = Targets(bones, rotations, pairs, directions, root, base, free)
    initial = np.concatenate([base, np.zeros((n, 3))], axis=1)
    betas_row = np.asarray(betas)[None]
    pelvis_axes = reference.dof_axes(betas_row)[:, :3]
    rk_pelvis = reference.bone_orientations(betas_row)[0, 0]
    # unwrapped along time: the coarse pass's start is interpolated between frames, and a
    # heading that jumps by 2π between two of them would start the frames between half a
    # turn away
    pelvis = pelvis_angles(pelvis_axes, rotations[:, joints.index("pelvis")] @ rk_pelvis.T)
    initial[:, :3] = np.unwrap(pelvis, axis=0)
    start = reference.forward(initial[:, :NUM_DOFS], betas_row, skin=False, skeleton_mesh=False)
    initial[:, NUM_DOFS:] = root - start.joints[:, [1, 6]].mean(axis=1)
    solution = fit_body_then_arms(reference, betas, targets, initial)
    target_centres = centres[:, [every[j] for j in joints]]
    return OpenSimFit(solution, targets, mapping, scale, q_n, target_centres, long_bones)


def shoulder_angles(
    reference: SkelReference,
    betas: np.ndarray,
    poses: np.ndarray,
    humeri: dict[str, np.ndarray],
) -> dict[str, np.ndarray]:
    """Per side of ``humeri`` (side → (N, 3, 3), the humerus orientations wanted, SKEL's
    ``joints_ori``): the angles (N, 3) rad of its three shoulder DOFs that turn the humerus
    there, the rest of ``poses`` (N, 46) held. Exact where the shoulder's ranges reach,
    else the in-range angles nearest the better of the two Euler solutions. With the
    shoulders at 0 their three world axes are ``G_scapula·M·a_k``, and each humerus turned
    from there is the three-axis rotation that :func:`pelvis_angles` inverts (the pelvis's
    composition, ``R(a_2)·R(a_1)·R(a_0)``); one forward pass serves both sides."""
    dofs = {side: list(FITTED_ARM_DOFS[side][:3]) for side in humeri}
    at_zero = poses.copy()
    for side in humeri:
        at_zero[:, dofs[side]] = 0.0
    betas_row = np.asarray(betas)[None]
    out = reference.forward(at_zero, betas_row, skin=False, skeleton_mesh=False)
    every_axis = reference.world_dof_axes(betas_row, at_zero, out.joint_transforms)
    angles = {}
    for side, humerus in humeri.items():
        axes = every_axis[:, dofs[side]]
        turn = humerus @ np.swapaxes(out.joints_ori[:, J[f"humerus_{side}"]], -1, -2)
        first = pelvis_angles(axes, turn)
        # the other solution of the same rotation: (q_0 + π, π - q_1, q_2 + π) in angle units
        scale = np.linalg.norm(axes, axis=-1)
        second = first + np.array([np.pi, 0.0, np.pi]) / scale
        second[:, 1] = np.pi / scale[:, 1] - first[:, 1]
        second = (second * scale + np.pi) % (2 * np.pi) / scale - np.pi / scale
        low, high = DOF_RANGES[dofs[side], 0], DOF_RANGES[dofs[side], 1]
        inside = [np.clip(a, low, high) for a in (first, second)]
        outside = [np.abs(a - clipped).sum(axis=1) for a, clipped in zip(
            (first, second), inside, strict=True)]  # fmt: skip
        angles[side] = np.where((outside[1] < outside[0])[:, None], inside[1], inside[0])
    return angles


def fit_body_then_arms(
    reference: SkelReference, betas: np.ndarray, targets: Targets, initial: np.ndarray
) -> PoseSolution:
    """:func:`fit_poses` of the body without the arms' targets, then of the arms alone on
    the fitted body, from the shoulder angles that point each humerus
    (:func:`shoulder_angles`).

    Fitted together, an arm the shoulder's ranges cannot follow (overhead: each of SKEL's
    three shoulder angles stays within ±90°) turns the trunk to point it, by up to 108° in
    a drop jump's arm swing; fitted after, it costs only the arm. From the neutral pose, a
    raised arm's solver stops in a wrong basin at some frames and not at the next: the
    hand jumped at up to 44 m/s between them."""
    arm_dofs = [k for side in SIDES for k in FITTED_ARM_DOFS[side]]
    on_arms = np.isin(targets.free, arm_dofs)
    arm_joints = [J[f"{b}_{s}"] for s in SIDES for b in ("humerus", "ulna")]
    arm_bones = np.isin(targets.bones, arm_joints)
    arm_pairs = np.isin(targets.pairs[:, 0], arm_joints)
    body_free = targets.free[~on_arms]
    body = fit_poses(reference, betas, targets.part(~arm_bones, ~arm_pairs, body_free,
                                                    targets.base), initial)  # fmt: skip
    if not on_arms.any():
        return body
    fitted = targets.base.copy()
    fitted[:, body_free] = body.poses[:, body_free]
    start = fitted.copy()
    column = {int(bone): k for k, bone in enumerate(targets.bones)}
    humeri = {side: targets.rotations[:, column[J[f"humerus_{side}"]]]
              for side in SIDES if J[f"humerus_{side}"] in column}  # fmt: skip
    for side, angles in shoulder_angles(reference, betas, start, humeri).items():
        start[:, list(FITTED_ARM_DOFS[side][:3])] = angles
    arms = targets.part(arm_bones, arm_pairs, targets.free[on_arms], fitted)
    solution = fit_poses(reference, betas, arms, np.concatenate([start, body.trans], axis=1),
                         coarse_pass=False)  # fmt: skip
    return PoseSolution(solution.poses, body.trans, body.iterations + solution.iterations)


def orientation_errors(joints_ori: np.ndarray, targets: Targets) -> np.ndarray:
    """Angle (N, S) deg between each target bone's orientation in ``joints_ori`` (N, 24, 3,
    3) and its target."""
    error = targets.rotations @ np.swapaxes(joints_ori[:, targets.bones], -1, -2)
    cos = np.clip((np.trace(error, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    return np.degrees(np.arccos(cos))


def segment_errors(reference: SkelReference, betas: np.ndarray, fit: OpenSimFit) -> dict:
    """Per bone: joint-centre distance to the scaled OpenSim centre (mm) and orientation
    error after calibration (deg), mean and max over frames."""
    sol, t = fit.solution, fit.targets
    out = reference.forward(sol.poses, np.asarray(betas)[None], sol.trans, skin=False,
                            skeleton_mesh=False)  # fmt: skip
    angle = orientation_errors(out.joints_ori, t)
    dist = 1000.0 * np.linalg.norm(out.joints[:, t.bones] - fit.osim_centres, axis=-1)
    return {
        JOINT_NAMES[b]: {
            "position_mm_mean": float(dist[:, k].mean()),
            "position_mm_max": float(dist[:, k].max()),
            "orientation_deg_mean": float(angle[:, k].mean()),
            "orientation_deg_max": float(angle[:, k].max()),
        }
        for k, b in enumerate(t.bones)
    }  # fmt: skip
