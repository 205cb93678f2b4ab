"""A small OpenSim model with muscles, written by the tests: SKEL's own skeleton plus muscles.

The skeleton is the tests' whole-body OpenSim copy of a SKEL body
(:func:`osim_fixture.write_skel_legs_osim`: joint centres and axes SKEL's, the knee flexing
negatively) with the right patella coupled to the knee (:mod:`coupled_osim`). On that
body a muscle's OpenSim path and its MuJoCo tendon should agree. Muscles (right side; path
points in body frames, OpenSim axes: x forward, y up, z right; lengths relative to the
body's thigh length ``L``):

- ``hipflex_r`` (Millard2012): pelvis in front of the hip → front of the femur;
- ``quad_r`` (Millard2012): pelvis → femur → tibial tuberosity, over a cylinder at the knee
  (axis lateral) with quadrant ``+x``: wraps round the front of the knee when it flexes;
- ``ham_r`` (Thelen2003): ischium → back of the tibia, with a conditional via point on the
  femur active for knee angles in [-2.6, 0.5] rad (kept) and one active only in
  [-3, -2.8] rad (inactive at the neutral pose: dropped);
- ``calf_r`` (DeGrooteFregly2016): back of the femur above the knee → heel (knee and ankle);
- ``patten_r`` (Millard2012): femur → patella (the patella-like coupling);
- ``spine_r`` (Millard2012): pelvis → thorax, a trunk muscle (only in the ``all`` set).
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
from coupled_osim import add_coupled_patella
from osim_fixture import write_skel_legs_osim

from skel2mjcf.convert.frames import OPENSIM_TO_SKEL
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import JOINT_NAMES

KNEE_WRAP = "knee_cyl_r"
KNEE_WRAP_RADIUS = 0.035  # m
LEG_MUSCLES = ("hipflex_r", "quad_r", "ham_r", "calf_r", "patten_r")
TRUNK_MUSCLES = ("spine_r",)
KNEE = "/jointset/tibia_r_joint/knee_angle_r"
#: Where :mod:`coupled_osim` hangs the patella from the femur (OpenSim axes), m.
PATELLA_ORIGIN = np.array([0.05, -0.38, 0.0])


def _vec(v) -> str:
    return " ".join(f"{x:.9g}" for x in v)


def _point(
    name: str, body: str, location, origin: np.ndarray, active: tuple[float, float] | None = None
) -> tuple[str, np.ndarray | None]:
    """A path point's XML and its neutral ground position (``origin``: its body's origin
    there; None for a conditional point inactive at the neutral pose)."""
    ground = origin + location
    if active is None:
        return (f'<PathPoint name="{name}"><socket_parent_frame>/bodyset/{body}'
                f"</socket_parent_frame><location>{_vec(location)}</location></PathPoint>",
                ground)  # fmt: skip
    return (f'<ConditionalPathPoint name="{name}"><socket_parent_frame>/bodyset/{body}'
            f"</socket_parent_frame><location>{_vec(location)}</location>"
            f"<socket_coordinate>{KNEE}</socket_coordinate><range>{_vec(active)}</range>"
            "</ConditionalPathPoint>", ground if active[0] <= 0 <= active[1] else None)  # fmt: skip


def _muscle(
    kind: str, name: str, points: list[tuple[str, np.ndarray]], wraps: tuple[str, ...] = ()
) -> str:
    """A muscle through ``points`` ((XML, neutral ground position) each, the last of an
    inactive conditional point None), its fibre and tendon each half its straight
    neutral length (fibres at optimal length standing)."""
    where = [g for _, g in points if g is not None]
    half = 0.5 * float(sum(np.linalg.norm(b - a) for a, b in itertools.pairwise(where)))
    wrap_xml = "".join(
        f'<PathWrap name="{name}_{w}"><wrap_object>{w}</wrap_object><method>hybrid</method>'
        "<range>-1 -1</range></PathWrap>"
        for w in wraps
    )
    return (
        f'<{kind} name="{name}"><GeometryPath name="path"><PathPointSet><objects>'
        f"{''.join(xml for xml, _ in points)}</objects></PathPointSet>"
        f"<PathWrapSet><objects>{wrap_xml}</objects></PathWrapSet></GeometryPath>"
        "<max_isometric_force>1000</max_isometric_force>"
        f"<optimal_fiber_length>{half:.9g}</optimal_fiber_length>"
        f"<tendon_slack_length>{half:.9g}</tendon_slack_length>"
        "<pennation_angle_at_optimal>0.15</pennation_angle_at_optimal>"
        f"</{kind}>"
    )


def write_muscle_osim(reference: SkelReference, betas: np.ndarray, folder: Path) -> Path:
    """Write the model (see module doc) of the SKEL body ``betas`` into ``folder``;
    returns the ``.osim`` path."""
    legs = write_skel_legs_osim(reference, betas, folder / "skeleton.osim", whole_body=True)
    patella = add_coupled_patella(legs, folder / "skeleton_patella.osim")
    rest = reference.rest_joints(np.asarray(betas)[None])[0] @ OPENSIM_TO_SKEL  # OpenSim axes
    joint = {name: rest[k] for k, name in enumerate(JOINT_NAMES)}
    hip = joint["femur_r"] - joint["pelvis"]
    knee = joint["tibia_r"] - joint["femur_r"]  # in the femur's frame
    thigh = float(np.linalg.norm(knee))
    at = {**joint, "patella_r": joint["femur_r"] + PATELLA_ORIGIN}
    up = np.array([0.0, 1.0, 0.0])
    forward = np.array([1.0, 0.0, 0.0])
    muscles = [
        _muscle("Millard2012EquilibriumMuscle", "hipflex_r", [
            _point("hipflex_r_p1", "pelvis", hip + 0.05 * forward + 0.08 * up, at["pelvis"]),
            _point("hipflex_r_p2", "femur_r", 0.03 * forward - 0.2 * thigh * up, at["femur_r"]),
        ]),
        _muscle("Millard2012EquilibriumMuscle", "quad_r", [
            _point("quad_r_p1", "pelvis", hip + 0.04 * forward + 0.05 * up, at["pelvis"]),
            _point("quad_r_p2", "femur_r", 0.04 * forward - 0.6 * thigh * up, at["femur_r"]),
            _point("quad_r_p3", "tibia_r", 0.045 * forward - 0.08 * up, at["tibia_r"]),
        ], (KNEE_WRAP,)),
        _muscle("Thelen2003Muscle", "ham_r", [
            _point("ham_r_p1", "pelvis", hip - 0.06 * forward - 0.05 * up, at["pelvis"]),
            _point("ham_r_p2", "femur_r", -0.05 * forward - 0.7 * thigh * up, at["femur_r"],
                   (-2.6, 0.5)),
            _point("ham_r_p3", "femur_r", -0.09 * forward - 0.8 * thigh * up, at["femur_r"],
                   (-3.0, -2.8)),
            _point("ham_r_p4", "tibia_r", -0.04 * forward - 0.06 * up, at["tibia_r"]),
        ]),
        _muscle("DeGrooteFregly2016Muscle", "calf_r", [
            _point("calf_r_p1", "femur_r", knee - 0.03 * forward + 0.04 * up, at["femur_r"]),
            _point("calf_r_p2", "calcn_r", -0.05 * forward - 0.02 * up, at["calcn_r"]),
        ]),
        _muscle("Millard2012EquilibriumMuscle", "patten_r", [
            _point("patten_r_p1", "femur_r", 0.03 * forward - 0.5 * thigh * up, at["femur_r"]),
            _point("patten_r_p2", "patella_r", 0.01 * forward, at["patella_r"]),
        ]),
        _muscle("Millard2012EquilibriumMuscle", "spine_r", [
            _point("spine_r_p1", "pelvis", -0.05 * forward + 0.02 * up, at["pelvis"]),
            _point("spine_r_p2", "thorax", -0.06 * forward + 0.05 * up, at["thorax"]),
        ]),
    ]  # fmt: skip
    cylinder = (
        f'<WrapObjectSet><objects><WrapCylinder name="{KNEE_WRAP}">'
        "<xyz_body_rotation>0 0 0</xyz_body_rotation>"
        f"<translation>{_vec(knee)}</translation><quadrant>+x</quadrant>"
        f"<radius>{KNEE_WRAP_RADIUS}</radius><length>0.12</length>"
        "</WrapCylinder></objects></WrapObjectSet>"
    )
    text = patella.read_text()
    femur = '<Body name="femur_r">'
    text = text.replace(femur, femur + cylinder, 1)
    forces = f'<ForceSet name="forceset"><objects>{"".join(muscles)}</objects></ForceSet>'
    text = text.replace("</Model>", f"{forces}</Model>", 1)
    path = folder / "muscles.osim"
    path.write_text(text)
    return path
