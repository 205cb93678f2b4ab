"""The match report: how exactly MuJoCo poses a built model compared with the numpy reference.

For random poses uniformly inside the joint ranges (and random root translations with a
free root) the exact mapping sets ``qpos``, ``mj_kinematics`` poses the model, and this
module compares, in the MuJoCo world frame (``SKEL_TO_MUJOCO ·`` SKEL world):

- joint positions: body ``xpos`` of each SKEL body vs the reference's ``joints``;
- joint orientations: body ``xmat`` vs ``SKEL_TO_MUJOCO · G_i[:3, :3]`` (each body's rest
  frame is the SKEL world frame, so its rotation is SKEL's global joint rotation ``G_i``);
  the angle of the difference rotation, in radians and degrees;
- skin vertices: ``scene.skinvert`` after ``mjv_updateScene`` vs the reference skin with
  pose correctives off (MuJoCo skins have none), float32 in MuJoCo;
- bone vertices: the rigid bone meshes as MuJoCo places them (``geom_xpos/xmat`` and the
  compiled ``mesh_vert``) and the blended-bone skin, vs the reference's ``skel_verts``;
- the display skin: MuJoCo's skin with each pose's corrected bind vertices written into
  ``skin_vert`` (:mod:`skel2mjcf.mjcf.corrective_skin`) vs the reference skin with correctives
  on, i.e. SKEL's own skin;
- for information, the reference skin with correctives on vs MuJoCo's plain skin (exactly
  zero only when the model's ``posedirs`` are zero);
- the worst error of each coupled slide's quartic over its driver's range;
- the round trip ``skel_from_qpos(qpos_from_skel(q, trans))``.

A model of the ``fast`` physics preset has no coupled slides: its hinge anchors only
approximate SKEL's spine and scapula translations, so its positions (joints, skin, bones)
are checked against :data:`FAST_POSITION_TARGET_M` instead, and the report states the
preset's cost, :func:`pose_error`: per SKEL body, the worst and the mean distance (mm)
between the body origin MuJoCo places and SKEL's joint centre over the same poses.
Orientations stay exact in both presets.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import mujoco
import numpy as np

from skel2mjcf.mjcf.corrective_skin import CorrectiveSkin
from skel2mjcf.mjcf.kinematic_tree import SKEL_TO_MUJOCO
from skel2mjcf.mjcf.posed_meshes import PosedMeshes
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import DOF_RANGES, JOINT_NAMES, NUM_DOFS

#: Targets: joints (m), orientations (rad), skin and rigid bones (m, float32 storage),
#: coupling fits (m), round trip (rad / m).
TARGETS = {
    "joint_position_m": 1e-9,
    "joint_orientation_rad": 1e-8,
    "skin_vertex_m": 1e-6,
    "display_skin_m": 1e-5,
    "bone_vertex_m": 1e-6,
    "coupling_fit_m": 2e-5,
    "roundtrip_pose_rad": 1e-9,
    "roundtrip_trans_m": 1e-9,
}
TRANS_RANGE = 1.0  # m: random root translations are uniform in [-1, 1]^3
#: Position target (m) of the ``fast`` preset for joints, skin and bones. Its anchored hinges
#: put the stand-in's head (β = 0) up to 0.16 m and the hands 0.08 m from SKEL's at the
#: corners of the spine's ranges (±45° twist with full bending and extension; 0.18 m and
#: 0.09 m at β = +2), 0.035 m and 0.02 m on average over uniformly random poses.
FAST_POSITION_TARGET_M = 0.25
_POSITION_CHECKS = ("joint_position_m", "skin_vertex_m", "display_skin_m", "bone_vertex_m")


def targets_for(physics: str) -> dict[str, float]:
    """The match targets of a model of physics preset ``physics`` ('exact' or 'fast')."""
    targets = dict(TARGETS)
    if physics == "fast":
        targets.update(dict.fromkeys(_POSITION_CHECKS, FAST_POSITION_TARGET_M))
    return targets


@dataclass(frozen=True)
class PoseError:
    """Per SKEL body, the distance (mm) between the body origin as MuJoCo places it and
    SKEL's joint centre: worst (``max_mm``) and mean (``mean_mm``) over ``n_poses`` poses."""

    n_poses: int
    max_mm: dict[str, float]
    mean_mm: dict[str, float]

    @property
    def worst_mm(self) -> float:
        return max(self.max_mm.values())

    def format_lines(self, threshold_mm: float = 1e-3) -> list[str]:
        """One line per body whose worst error exceeds ``threshold_mm`` (the others match)."""
        lines = [f"pose error against SKEL, {self.n_poses} poses (mm):  worst    mean"]
        exact = [name for name, value in self.max_mm.items() if value <= threshold_mm]
        for name, value in self.max_mm.items():
            if value > threshold_mm:
                lines.append(f"  {name:<36} {value:7.1f} {self.mean_mm[name]:7.1f}")
        if exact:
            lines.append(f"  exact (< {threshold_mm:g} mm): {', '.join(exact)}")
        return lines


@dataclass
class MatchReport:
    """Worst-case differences between MuJoCo and the numpy reference over ``n_poses`` poses.

    Errors are maxima over poses and points: metres for positions, radians (and degrees)
    for orientations. ``skin_vertex_m`` / ``bone_vertex_m`` are None when the model has no
    skin / no bones; ``corrective_skin_m`` is the reference skin *with* pose correctives
    against MuJoCo's plain skin (information only; 0 when ``posedirs_zero``);
    ``display_skin_m`` MuJoCo's skin with the corrective bind vertices of
    :class:`~skel2mjcf.mjcf.corrective_skin.CorrectiveSkin` against the reference with correctives.
    """

    model_source: str
    gender: str
    betas: list[float]
    root: str
    n_poses: int
    seed: int
    joint_position_m: float
    joint_orientation_rad: float
    skin_vertex_m: float | None
    rigid_bone_vertex_m: float | None
    blended_bone_vertex_m: float | None
    corrective_skin_m: float | None
    display_skin_m: float | None
    posedirs_zero: bool
    coupling_fit_m: dict[str, float]
    roundtrip_pose_rad: float
    roundtrip_trans_m: float
    targets: dict[str, float] = field(default_factory=lambda: dict(TARGETS))
    physics: str = "exact"
    pose_error: PoseError | None = None  # the fast preset's, see pose_error()

    @property
    def joint_orientation_deg(self) -> float:
        return float(np.degrees(self.joint_orientation_rad))

    @property
    def bone_vertex_m(self) -> float | None:
        """Worst bone-vertex error over the rigid meshes and the blended skin."""
        values = [
            v for v in (self.rigid_bone_vertex_m, self.blended_bone_vertex_m) if v is not None
        ]
        return max(values) if values else None

    @property
    def max_coupling_fit_m(self) -> float:
        return max(self.coupling_fit_m.values()) if self.coupling_fit_m else 0.0

    def checks(self) -> dict[str, tuple[float | None, float, bool]]:
        """``name -> (value, target, passed)`` for every quantity that has a target."""
        values = {
            "joint_position_m": self.joint_position_m,
            "joint_orientation_rad": self.joint_orientation_rad,
            "skin_vertex_m": self.skin_vertex_m,
            "display_skin_m": self.display_skin_m,
            "bone_vertex_m": self.bone_vertex_m,
            "coupling_fit_m": self.max_coupling_fit_m,
            "roundtrip_pose_rad": self.roundtrip_pose_rad,
            "roundtrip_trans_m": self.roundtrip_trans_m,
        }
        return {
            name: (value, self.targets[name], value is None or value <= self.targets[name])
            for name, value in values.items()
        }

    @property
    def passed(self) -> bool:
        return all(ok for _, _, ok in self.checks().values())

    def to_dict(self) -> dict:
        """Plain-data version (JSON-serialisable), including the derived values."""
        out = asdict(self)
        out.update(
            joint_orientation_deg=self.joint_orientation_deg,
            bone_vertex_m=self.bone_vertex_m,
            max_coupling_fit_m=self.max_coupling_fit_m,
            passed=self.passed,
        )
        return out

    def format_table(self) -> str:
        """The report as a fixed-width text table."""

        def fmt(value: float | None) -> str:
            return "n/a" if value is None else f"{value:.3e}"

        checks = self.checks()
        rows = [
            ("joint position (m)", self.joint_position_m, "joint_position_m"),
            ("joint orientation (rad)", self.joint_orientation_rad, "joint_orientation_rad"),
            ("joint orientation (deg)", self.joint_orientation_deg, None),
            ("skin vertex (m)", self.skin_vertex_m, "skin_vertex_m"),
            ("corrective display skin (m)", self.display_skin_m, "display_skin_m"),
            ("rigid bone vertex (m)", self.rigid_bone_vertex_m, None),
            ("blended bone vertex (m)", self.blended_bone_vertex_m, None),
            ("bone vertex, all (m)", self.bone_vertex_m, "bone_vertex_m"),
            ("coupling fit, worst (m)", self.max_coupling_fit_m, "coupling_fit_m"),
            ("round trip pose (rad)", self.roundtrip_pose_rad, "roundtrip_pose_rad"),
            ("round trip trans (m)", self.roundtrip_trans_m, "roundtrip_trans_m"),
            ("skin vs correctives-on (m)", self.corrective_skin_m, None),
        ]
        lines = [
            f"match report: {self.model_source}, {self.gender}, root={self.root}, "
            f"physics={self.physics}, {self.n_poses} poses (seed {self.seed})",
            f"betas: {np.array2string(np.asarray(self.betas), precision=3)}",
            f"{'quantity':<28} {'max error':>11} {'target':>11}  ok",
        ]
        for label, value, key in rows:
            target, ok = ("", "")
            if key is not None:
                target, ok = fmt(checks[key][1]), "yes" if checks[key][2] else "NO"
            lines.append(f"{label:<28} {fmt(value):>11} {target:>11}  {ok}")
        if self.posedirs_zero:
            lines.append("(posedirs are zero in this model: correctives change nothing)")
        if self.coupling_fit_m:
            lines.append("coupling fits (worst error over the driver's range, m):")
        for name, value in self.coupling_fit_m.items():
            lines.append(f"  {name:<40} {value:.3e}")
        if self.pose_error is not None:
            lines.extend(self.pose_error.format_lines())
        lines.append(f"all targets met: {'yes' if self.passed else 'NO'}")
        return "\n".join(lines)


def random_poses(
    n_poses: int, seed: int = 0, with_trans: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """Poses (n, 46) uniform in the DOF ranges and trans (n, 3) uniform in ±TRANS_RANGE m."""
    rng = np.random.default_rng(seed)
    poses = rng.uniform(DOF_RANGES[:, 0], DOF_RANGES[:, 1], size=(n_poses, NUM_DOFS))
    trans = rng.uniform(-TRANS_RANGE, TRANS_RANGE, size=(n_poses, 3))
    return poses, trans if with_trans else np.zeros((n_poses, 3))


def _rotation_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle (rad) of ``aᵀ·b`` for rotation matrices (..., 3, 3), accurate near zero:
    ``‖a - b‖_F = 2√2·sin(θ/2)``."""
    dist = np.linalg.norm(a - b, axis=(-2, -1))
    return 2.0 * np.arcsin(np.clip(dist / (2.0 * np.sqrt(2.0)), 0.0, 1.0))


def _mujoco_world(points: np.ndarray) -> np.ndarray:
    return points @ SKEL_TO_MUJOCO.T


def pose_error(
    built,
    poses: np.ndarray | None = None,
    trans: np.ndarray | None = None,
    *,
    n_poses: int = 100,
    seed: int = 0,
    model: mujoco.MjModel | None = None,
) -> PoseError:
    """Per-body position error (mm) of ``built`` against the SKEL reference.

    The SKEL ``poses`` (N, 46) rad and ``trans`` (N, 3) m (default: the match report's
    ``n_poses`` random poses of ``seed``) set ``qpos`` through ``built.mapping``;
    ``mj_kinematics`` of ``model`` (default ``built.compile()``) places the bodies, compared
    with the reference's joint centres in the MuJoCo world frame. Near zero for the
    ``exact`` preset; what the ``fast`` preset's hinge anchors cost.
    """
    mapping = built.mapping
    if poses is None:
        poses, trans = random_poses(n_poses, seed, with_trans=mapping.root == "free")
    poses = np.asarray(poses, dtype=np.float64)
    if mapping.root == "fixed":
        trans = np.tile(mapping.fixed_trans, (len(poses), 1))
    elif trans is None:
        trans = np.zeros((len(poses), 3))
    ref = SkelReference(built.skel_model)
    joints = ref.forward(poses, built.betas, trans, pose_correctives=False,
                         skeleton_mesh=False).joints  # fmt: skip
    model = built.compile() if model is None else model
    data = mujoco.MjData(model)
    body_ids = np.array([model.body(name).id for name in JOINT_NAMES])
    distance = np.empty((len(poses), len(JOINT_NAMES)))
    for b, qpos in enumerate(mapping.qpos_from_skel(poses, trans)):
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        distance[b] = np.linalg.norm(data.xpos[body_ids] - _mujoco_world(joints[b]), axis=1)
    millimetres = 1e3 * distance
    return PoseError(
        len(poses),
        {name: float(v) for name, v in zip(JOINT_NAMES, millimetres.max(axis=0), strict=True)},
        {name: float(v) for name, v in zip(JOINT_NAMES, millimetres.mean(axis=0), strict=True)},
    )


def match_report(
    built, n_poses: int = 100, seed: int = 0, model: mujoco.MjModel | None = None
) -> MatchReport:
    """Compare a :class:`~skel2mjcf.mjcf.BuiltModel` with the reference over random poses.

    ``model`` is the compiled model to check, by default ``built.compile()``; pass one
    loaded from the written MJCF file to check the file itself. A report of the built spec
    itself (no ``model``) is also kept as ``built.report``, which ``built.write()`` stores.
    """
    checks_the_spec = model is None
    if n_poses < 1:
        raise ValueError(f"n_poses must be at least 1, got {n_poses}")
    mapping = built.mapping
    free = mapping.root == "free"
    poses, trans = random_poses(n_poses, seed, with_trans=free)
    if not free:
        trans = np.tile(mapping.fixed_trans, (n_poses, 1))
    ref = SkelReference(built.skel_model)
    has_bones = built.bone_split is not None
    out = ref.forward(poses, built.betas, trans, pose_correctives=False, skeleton_mesh=has_bones)
    corrective = ref.forward(poses, built.betas, trans, skeleton_mesh=False).skin_verts

    model = built.compile() if model is None else model
    data = mujoco.MjData(model)
    body_ids = np.array([model.body(name).id for name in JOINT_NAMES])
    physics = built.options.get("physics", "exact")
    fast_error = None
    if physics == "fast":
        fast_error = pose_error(built, poses, trans, model=model)
    meshes = PosedMeshes(built, model)
    display = CorrectiveSkin(built, model) if meshes.has_skin else None
    qpos = mapping.qpos_from_skel(poses, trans)
    bind = display.bind_vertices(qpos) if display is not None else None
    lbs_bind = np.array(model.skin_vert)
    errors = {k: 0.0 for k in ("pos", "ori", "skin", "rigid", "blended", "corr", "display")}

    def worst(key: str, got: np.ndarray, expected: np.ndarray) -> None:
        if len(got):
            errors[key] = max(errors[key], np.abs(got - _mujoco_world(expected)).max())

    for b in range(n_poses):
        data.qpos[:] = qpos[b]
        mujoco.mj_kinematics(model, data)
        worst("pos", data.xpos[body_ids], out.joints[b])
        ref_rot = SKEL_TO_MUJOCO @ out.joint_transforms[b, :, :3, :3]
        angle = _rotation_angle(data.xmat[body_ids].reshape(-1, 3, 3), ref_rot)
        errors["ori"] = max(errors["ori"], angle.max())
        skin, bones = meshes.read(data)
        if skin is not None:
            worst("skin", skin, out.skin_verts[b])
            worst("corr", skin, corrective[b])
            display.set_bind_vertices(bind[b])
            worst("display", meshes.read(data)[0], corrective[b])
            model.skin_vert[:] = lbs_bind
        if bones is not None:
            worst("rigid", bones[meshes.rigid_ids], out.skel_verts[b, meshes.rigid_ids])
            worst("blended", bones[meshes.blended_ids], out.skel_verts[b, meshes.blended_ids])

    back_poses, back_trans = mapping.skel_from_qpos(qpos)
    has_skin = meshes.has_skin
    report = MatchReport(
        model_source=built.skel_model.source,
        gender=built.gender,
        betas=[float(v) for v in built.betas],
        root=mapping.root,
        n_poses=n_poses,
        seed=seed,
        joint_position_m=float(errors["pos"]),
        joint_orientation_rad=float(errors["ori"]),
        skin_vertex_m=float(errors["skin"]) if has_skin else None,
        rigid_bone_vertex_m=float(errors["rigid"]) if len(meshes.rigid_ids) else None,
        blended_bone_vertex_m=float(errors["blended"]) if len(meshes.blended_ids) else None,
        corrective_skin_m=float(errors["corr"]) if has_skin else None,
        display_skin_m=float(errors["display"]) if has_skin else None,
        posedirs_zero=not np.any(built.skel_model.posedirs),
        coupling_fit_m={fit.slide.name: fit.max_error for fit in built.couplings},
        roundtrip_pose_rad=float(np.abs(back_poses - poses).max()),
        roundtrip_trans_m=float(np.abs(back_trans - trans).max()),
        targets=targets_for(physics),
        physics=physics,
        pose_error=fast_error,
    )
    if checks_the_spec:
        built.report = report  # what built.write() stores in model.json
    return report
