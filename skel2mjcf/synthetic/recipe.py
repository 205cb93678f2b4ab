"""The body recipe of the synthetic stand-in: joint centres and skin primitives from β.

The synthetic stand-in is the project's own openly licensed body model (never SKEL). Its
recipe places the 24 SKEL joint centres from anthropometric proportions scaled to stature
and dresses them with smooth primitives (tapered capsules and ellipsoids) whose smooth
union is the skin. Every quantity is a deterministic function of the gender and the 10
shape parameters β, so the model's shape space is the recipe's own response to β.

Frames and units: the SKEL world frame (Y up, the body faces +Z, its left is +X), metres.
The pelvis joint sits at the origin (like SMPL-style templates), the feet near y ≈ -1.
The body is in SKEL's T pose: arms straight out along ±X, palms down.

Proportions (segment lengths between joint centres, as fractions of stature ``H``):
de Leva, P. (1996), "Adjustments to Zatsiorsky-Seluyanov's segment inertia parameters",
J. Biomech. 29(9):1223-1230, Table 1, male column (mean stature 1741 mm); hand length
(wrist to middle fingertip), foot length and ankle height from Winter, D. A. (2009),
"Biomechanics and Motor Control of Human Movement", 4th ed., Wiley, Fig. 4.1 (after
Drillis & Contini 1966). Girths are chosen so the β = 0 bodies weigh about 73 kg (male)
and 65 kg (female) at 1000 kg/m³.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Segment lengths as fractions of stature (de Leva 1996 Table 1, male; Winter 2009 Fig 4.1).
SEGMENT_FRACTIONS: dict[str, float] = {
    "upper_arm": 281.7 / 1741.0,  # shoulder joint centre - elbow joint centre (de Leva)
    "forearm": 268.9 / 1741.0,  # elbow joint centre - wrist joint centre (de Leva)
    "thigh": 422.2 / 1741.0,  # hip joint centre - knee joint centre (de Leva)
    "shank": 434.0 / 1741.0,  # knee joint centre - lateral malleolus (de Leva)
    "hand": 0.108,  # wrist - middle fingertip (Winter)
    "foot": 0.152,  # heel - toe tip (Winter)
    "ankle_height": 0.039,  # floor - ankle (Winter)
}
SEGMENT_SOURCES = (
    "de Leva 1996, J. Biomech. 29(9):1223-1230, Table 1 (male segment lengths / 1741 mm); "
    "Winter 2009, Biomechanics and Motor Control of Human Movement, 4th ed., Fig. 4.1"
)

#: Stature (m) of the β = 0 body per gender.
STATURE = {"male": 1.75, "female": 1.63}

#: What each of the 10 shape parameters changes (per unit of β).
SHAPE_PARAMETERS = (
    "stature (uniform scale, +2.3 % per unit: about +-8 cm at +-2)",
    "girth (all radii, +5 % per unit: about +-20 % mass at +-2)",
    "leg length (+3 % per unit)",
    "shoulder width (+4 % per unit)",
    "hip width (+3 % per unit)",
    "torso length (+3 % per unit)",
    "arm length (+3 % per unit)",
    "elbow position (upper arm +3 % per unit, forearm shorter by as much: arm length kept)",
    "foot size (+3 % per unit: the foot scales about the ankle, which rises with it)",
    "knee height (thigh -3 % per unit, shank longer by as much: leg length kept)",
)

# Per gender: radius factor, shoulder-joint and hip-joint half-widths and pelvis half-width
# (fractions of stature), and the chest's extra radius factor.
_GENDER = {
    "male": {"girth": 1.07, "shoulder": 0.1035, "hip": 0.050, "pelvis_rx": 0.098, "chest": 1.0},
    "female": {"girth": 1.13, "shoulder": 0.0975, "hip": 0.054, "pelvis_rx": 0.106, "chest": 0.93},
}


#: The hand's width direction (toward the thumb) in the T pose, palm down: rolled 18° so the
#: little-finger edge (back, -Z) is lower than the thumb edge.
ACROSS = np.array([0.0, np.sin(np.deg2rad(18.0)), np.cos(np.deg2rad(18.0))])
#: Offsets (m, for 1.75 m) along :data:`ACROSS` of the three rods that make the palm.
PALM_ROWS = (-0.021, 0.0, 0.021)
#: Finger bones: (offset along :data:`ACROSS` at the knuckle in m for 1.75 m,
#: knuckle-to-tip length / hand length).
FINGERS = {
    "little": (-0.0285, 0.38),
    "ring": (-0.0095, 0.46),
    "middle": (0.0095, 0.50),
    "index": (0.0285, 0.45),
}


@dataclass(frozen=True)
class Primitives:
    """Skin primitives of one body, as arrays (world frame, metres).

    Capsules: axis ``cap_a -> cap_b``, radius ``cap_r0 -> cap_r1`` along the axis, and the
    cross-section flattened by ``cap_flat`` (>= 1) along the unit direction ``cap_e``.
    Ellipsoids: centre ``ell_c``, semi-axes ``ell_r`` along the world axes.
    ``*_joint`` is the SKEL joint that carries each primitive (for skinning weights).
    """

    cap_a: np.ndarray
    cap_b: np.ndarray
    cap_r0: np.ndarray
    cap_r1: np.ndarray
    cap_e: np.ndarray
    cap_flat: np.ndarray
    cap_joint: np.ndarray
    ell_c: np.ndarray
    ell_r: np.ndarray
    ell_joint: np.ndarray


@dataclass(frozen=True)
class Body:
    """One body of the recipe: joint centres (24, 3), skin primitives, named landmarks."""

    joints: np.ndarray
    primitives: Primitives
    landmarks: dict[str, np.ndarray]


def body(gender: str, betas: np.ndarray | None = None) -> Body:
    """The recipe's body for ``gender`` ('male' / 'female') and shape parameters ``betas``.

    ``betas`` (10,) in the units of :data:`SHAPE_PARAMETERS`; ``None`` means β = 0.
    """
    if gender not in STATURE:
        raise ValueError(f"gender must be 'male' or 'female', got {gender!r}")
    b = np.zeros(10) if betas is None else np.asarray(betas, dtype=np.float64)
    if b.shape != (10,):
        raise ValueError(f"betas must have shape (10,), got {b.shape}")
    g = _GENDER[gender]
    height = STATURE[gender] * (1.0 + 0.0229 * b[0])
    fr = SEGMENT_FRACTIONS
    girth = g["girth"] * (1.0 + 0.05 * b[1])
    leg_len = 1.0 + 0.03 * b[2]
    shoulder_w = 1.0 + 0.04 * b[3]
    hip_w = 1.0 + 0.03 * b[4]
    torso_len = 1.0 + 0.03 * b[5]
    arm_len = 1.0 + 0.03 * b[6]
    elbow_shift = 0.03 * b[7]
    foot_scale = 1.0 + 0.03 * b[8]
    knee_shift = -0.03 * b[9]
    u = height / 1.75  # length unit: proportions below are for a 1.75 m body
    uf = u * foot_scale  # the same for the foot, which scales uniformly about the ankle

    # --- legs (heights relative to the hip joint centres, which lie 6 cm below the pelvis)
    hip_y = -0.06 * u
    # The hip joints sit at a fixed fraction of the pelvis breadth, which girth widens.
    hip_x = g["hip"] * height * hip_w * (1.0 + 0.8 * (girth / g["girth"] - 1.0))
    thigh = fr["thigh"] * height * leg_len * (1.0 + knee_shift)
    shank = fr["shank"] * height * leg_len - (thigh - fr["thigh"] * height * leg_len)
    knee_dx, ankle_dx = 0.040 * u, 0.046 * u  # slight abduction: a gap between the legs
    joints = np.zeros((24, 3))
    # Pelvis joint at the origin: joint 0 stays (0, 0, 0).
    foot_len = fr["foot"] * height
    ankle_h = fr["ankle_height"] * height * foot_scale
    for sign, (femur, tibia, talus, calcn, toes) in (
        (-1.0, (1, 2, 3, 4, 5)),
        (1.0, (6, 7, 8, 9, 10)),
    ):
        joints[femur] = (sign * hip_x, hip_y, 0.0)
        joints[tibia] = (sign * (hip_x + knee_dx), hip_y - thigh, 0.012 * u)
        ankle = (sign * (hip_x + ankle_dx), hip_y - thigh - shank, -0.005 * u)
        joints[talus] = ankle
        joints[calcn] = np.add(ankle, (sign * 0.006 * uf, -0.040 * uf, -0.045 * uf))
        joints[toes] = np.add(ankle, (sign * 0.010 * uf, -ankle_h + 0.018 * uf, 0.135 * uf))
    floor_y = joints[3, 1] - ankle_h

    # --- spine and head (heights above the pelvis joint scale with torso length)
    def trunk(y: float, z: float) -> np.ndarray:
        return np.array([0.0, y * u * torso_len, z * u])

    # Spine joints sit at a fixed fraction of the trunk depth in front of the back.
    def spine(y: float, z: float) -> np.ndarray:
        axis_z = -0.012
        return trunk(y, axis_z + (z - axis_z) * girth / g["girth"])

    joints[11] = spine(0.095, -0.055)  # lumbar_body: lumbosacral junction
    joints[12] = spine(0.235, -0.065)  # thorax: thoracolumbar junction (T12/L1)
    joints[13] = spine(0.470, -0.055)  # head: cervicothoracic junction (C7/T1)
    shoulder_y = trunk(0.455, 0.0)[1]
    gh_x = g["shoulder"] * height * shoulder_w
    upper_arm = fr["upper_arm"] * height * arm_len * (1.0 + elbow_shift)
    forearm = fr["forearm"] * height * arm_len - (upper_arm - fr["upper_arm"] * height * arm_len)
    hand = fr["hand"] * height * arm_len
    for sign, (scap, hum, ulna, radius, hnd) in (
        (-1.0, (14, 15, 16, 17, 18)),
        (1.0, (19, 20, 21, 22, 23)),
    ):
        joints[scap] = spine(0.0, -0.060) + (
            sign * 0.048 * u * shoulder_w,
            shoulder_y + 0.005 * u,
            0.0,
        )
        joints[hum] = (sign * gh_x, shoulder_y, -0.025 * u)
        joints[ulna] = (sign * (gh_x + upper_arm), shoulder_y - 0.004 * u, -0.030 * u)
        joints[radius] = np.add(joints[ulna], (sign * 0.012 * u, -0.006 * u, 0.014 * u))
        joints[hnd] = (sign * (gh_x + upper_arm + forearm), shoulder_y - 0.010 * u, -0.028 * u)

    caps: list[tuple] = []  # (a, b, r0, r1, e, flat, joint)
    ells: list[tuple] = []  # (c, r, joint)
    up, fwd = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])

    # --- torso: two tapered elliptic capsules (pelvis -> waist -> chest), shaped ellipsoids
    gz = girth * g["chest"]
    px = g["pelvis_rx"] * height * hip_w
    depth = 1.45  # trunk width / depth
    waist = trunk(0.150, -0.010)
    chest = trunk(0.360, -0.012)
    caps.append(
        (
            (0.0, hip_y + 0.055 * u, -0.012 * u),
            waist,
            px * girth * 0.97,
            0.142 * u * girth,
            fwd,
            depth,
            0,
        )
    )
    caps.append((waist, chest, 0.142 * u * girth, 0.158 * u * gz, fwd, depth, 12))
    ells.append(
        ((0.0, hip_y + 0.030 * u, -0.012 * u), (px * girth, 0.100 * u, 0.110 * u * girth), 0)
    )
    for sx in (-1.0, 1.0):  # buttocks
        ells.append(
            (
                (sx * 0.062 * u * hip_w, hip_y - 0.010 * u, -0.045 * u),
                (0.085 * u * girth, 0.090 * u, 0.075 * u * girth),
                0,
            )
        )
        ells.append(
            (
                (sx * gh_x * 0.92, shoulder_y - 0.004 * u, -0.028 * u),
                (0.060 * u * girth, 0.058 * u * girth, 0.058 * u * girth),
                15 if sx < 0 else 20,
            )
        )  # deltoid
    ells.append(
        (
            trunk(0.105, 0.030),
            (0.120 * u * girth, 0.095 * u, 0.075 * u * girth),
            11,
        )
    )
    sh = np.array([gh_x - 0.040 * u, shoulder_y + 0.010 * u, -0.030 * u])
    caps.append(
        (
            (-sh[0], sh[1], sh[2]),
            (sh[0], sh[1], sh[2]),
            0.064 * u * girth,
            0.064 * u * girth,
            fwd,
            1.25,
            12,
        )
    )
    # --- neck and head
    neck_top = trunk(0.565, -0.030)
    caps.append(
        (
            joints[13] + (0, -0.010 * u, 0.010 * u),
            neck_top,
            0.066 * u * girth,
            0.057 * u * girth,
            fwd,
            1.0,
            13,
        )
    )
    head_c = np.array([0.0, neck_top[1] + 0.078 * u, -0.005 * u])
    head_r = np.array([0.078, 0.112, 0.098]) * u
    ells.append((head_c, head_r, 13))
    jaw_c = head_c + (0.0, -0.070 * u, 0.030 * u)
    ells.append((jaw_c, np.array([0.058, 0.050, 0.065]) * u, 13))
    ells.append(
        (head_c + (0.0, -0.030 * u, head_r[2] - 0.003 * u), np.array([0.014, 0.022, 0.020]) * u, 13)
    )  # nose

    # --- arms (T pose, along ±X), hands palm down: palm, four fingers and a thumb
    right_tips: dict[str, np.ndarray] = {}
    for sign, (hum, ulna, hnd) in ((-1.0, (15, 16, 18)), (1.0, (20, 21, 23))):
        caps.append(
            (
                joints[hum] + (-sign * 0.010 * u, 0.0, 0.0),
                joints[ulna],
                0.054 * u * girth,
                0.042 * u * girth,
                up,
                1.15,
                hum,
            )
        )
        caps.append(
            (
                joints[ulna],
                joints[hnd],
                0.042 * u * girth,
                0.029 * u * girth,
                up,
                1.15,
                ulna,
            )
        )
        lateral = np.array([sign, 0.0, 0.0])
        normal = np.cross(ACROSS, lateral) * -sign  # palm normal (up, tilted with the roll)
        wrist_r = 0.034 * u * girth / g["girth"]  # the wrist follows the forearm
        knuckle = joints[hnd] + lateral * 0.50 * hand + (0.0, -0.004 * u, 0.0)
        tip = joints[hnd] + lateral * (hand - 0.028 * u) + (0.0, -0.012 * u, 0.0)
        caps.append(
            (joints[hnd] + lateral * 0.012 * u, knuckle, wrist_r, 0.040 * u, normal, 2.0, hnd)
        )  # palm: 8 cm wide, 4 cm thick
        caps.append((knuckle, tip, 0.038 * u, 0.028 * u, normal, 1.8, hnd))  # fingers
        if sign < 0:  # finger tips on the mitten's rounded end (a half circle of 2.8 cm)
            for name, across in (("middle", 0.0), ("little", -0.020)):
                reach = np.sqrt(0.028**2 - across**2) * u
                right_tips[name] = tip + lateral * reach + ACROSS * across * u
        thumb_a = joints[hnd] + lateral * 0.025 * u + (0.0, -0.008 * u, 0.020 * u)
        thumb_b = thumb_a + lateral * 0.055 * u + (0.0, -0.008 * u, 0.030 * u)
        caps.append((thumb_a, thumb_b, 0.016 * u, 0.012 * u, up, 1.0, hnd))

    # --- legs
    for sign, (femur, tibia, talus, calcn, toes) in (
        (-1.0, (1, 2, 3, 4, 5)),
        (1.0, (6, 7, 8, 9, 10)),
    ):
        # The thigh grows outward: its top moves laterally as it thickens, so that the
        # gap between the thighs stays open for every shape.
        r_top = 0.088 * u * girth
        grow = r_top - 0.088 * u * g["girth"]
        caps.append(
            (
                joints[femur] + (sign * grow, 0.010 * u, -0.005 * u),
                joints[tibia],
                r_top,
                0.056 * u * girth,
                fwd,
                1.0,
                femur,
            )
        )
        caps.append(
            (
                joints[tibia],
                joints[talus] + (0.0, 0.02 * u, 0.0),
                0.056 * u * girth,
                0.033 * u * girth,
                fwd,
                1.0,
                tibia,
            )
        )
        calf = joints[tibia] + 0.30 * (joints[talus] - joints[tibia]) + (0.0, 0.0, -0.020 * u)
        ells.append((calf, np.array([0.045 * u, 0.090 * u, 0.045 * u]) * girth, tibia))
        ankle = joints[talus]
        heel = np.array([ankle[0], floor_y + 0.034 * uf, ankle[2] - 0.040 * uf])
        toe_tip = np.array(
            [
                ankle[0] + sign * 0.012 * uf,
                floor_y + 0.020 * uf,
                ankle[2] + (foot_len - 0.094 * u) * foot_scale,
            ]
        )
        mtp = joints[toes] + (0.0, 0.004 * uf, 0.0)
        caps.append((heel, mtp, 0.034 * uf, 0.030 * uf, up, 1.25, calcn))
        caps.append((mtp, toe_tip, 0.040 * uf, 0.021 * uf, up, 1.7, toes))
        caps.append(
            (
                ankle + (0.0, 0.010 * uf, 0.0),
                heel + (0.0, 0.010 * uf, 0.020 * uf),
                0.036 * uf,
                0.034 * uf,
                fwd,
                1.2,
                talus,
            )
        )

    prims = Primitives(
        cap_a=np.array([c[0] for c in caps], dtype=np.float64),
        cap_b=np.array([c[1] for c in caps], dtype=np.float64),
        cap_r0=np.array([c[2] for c in caps]),
        cap_r1=np.array([c[3] for c in caps]),
        cap_e=np.array([c[4] for c in caps], dtype=np.float64),
        cap_flat=np.array([c[5] for c in caps]),
        cap_joint=np.array([c[6] for c in caps]),
        ell_c=np.array([c[0] for c in ells], dtype=np.float64),
        ell_r=np.array([c[1] for c in ells], dtype=np.float64),
        ell_joint=np.array([c[2] for c in ells]),
    )
    landmarks = {
        "head_centre": head_c,
        "head_radii": head_r,
        "floor_y": np.array(floor_y),
        "hand_length": np.array(hand),
        **{f"{name}_tip_r": tip for name, tip in right_tips.items()},
    }
    return Body(joints=joints, primitives=prims, landmarks=landmarks)
