"""Online balance feedback by foot placement: the reference moves where the body stepped.

The per-step controller can only push the centre of pressure within the stance foot, which
cannot undo a centre-of-mass (CoM) error that has grown: a walker corrects such an error
with its next step. Each control step :class:`FootPlacement` compares the simulated CoM
with the followed one, horizontally (MuJoCo world x, y): position error ``d`` (m) and
velocity error ``v`` (m/s). Then, as in SIMBICON (Yin, Loken & van de Panne, SIGGRAPH
2007) and data-driven biped control (Lee, Kim & Lee, SIGGRAPH 2010), it changes the state
the controller tracks:

- **Swing foot.** The foot the reference has in the air (calcaneus and toes above
  ``PLANTED_HEIGHT``) is aimed ``Δ = c_d·d + c_v·v`` (at most ``max_shift``) away from
  where the reference puts it, blended in over the swing (``w = 3s² - 2s³`` of the swing's
  fraction ``s`` elapsed). With ``c_d = 1`` and ``c_v = √(h/g)`` this is the capture-point
  offset of Pratt et al. ("Capture point: a step toward humanoid push recovery",
  Humanoids 2006), ``h`` the CoM height. The leg's joints that put the calcaneus there
  come from a few damped least-squares steps (:class:`~.balance.LegSolver`) from the
  reference pose; their speed is the change of that shift per step. In mid-swing the foot
  is also raised to at least ``clearance`` above the floor (by ``sin(π·s)``): a reference
  swing foot that passes a few mm above the floor scuffs it as soon as the simulated
  stance leg sags, and trips the body.
- **Stance leg.** A planted foot's leg aims the calcaneus at the simulated foot's
  horizontal place and heading (what the floor's friction holds), with the reference's
  height, pitch and roll, so that the stance leg does not fight a foot that has turned or
  slid: it moves the pelvis toward the reference instead (SIMBICON's stance hip, which
  tracks the trunk in the world frame).
- **Re-anchoring.** When a foot touches down, the reference's horizontal root path is
  moved by an offset so that its new stance foot lies where the simulated foot actually
  landed. The offset follows that target with time constant ``anchor_time``, and the
  target itself decays toward zero with ``decay_time``: the global error stays bounded,
  and the steps that follow carry the body back onto the clip.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from skel2mjcf.mjcf.kinematic_tree import FREE_JOINT_NAME
from skel2mjcf.motion.contact import true_runs
from skel2mjcf.tracking.balance import FOOT, SIDES, LegSolver, centre_of_mass
from skel2mjcf.tracking.reference import PLANTED_HEIGHT, ReferenceMotion


@dataclass(frozen=True)
class PlacementGains:
    """Foot-placement feedback ``Δ = position·d + velocity·v`` (dimensionless, s).

    Defaults: ``position = 1`` and ``velocity = √(h/g) ≈ 0.3 s`` for a CoM height ``h``
    ≈ 0.9 m, the capture point (Pratt et al. 2006), SIMBICON's ``c_d``/``c_v``. ``max_shift``
    (m) bounds ``Δ``; ``iterations`` are the inverse-kinematics steps per control step;
    ``anchor_time`` and ``decay_time`` (s) are the re-anchoring's time constants
    (``anchor``: on); ``stance`` aims a planted foot's leg where the simulated foot is;
    ``clearance`` (m) is the least height of the swing foot at mid-swing."""

    position: float = 1.0
    velocity: float = 0.3
    max_shift: float = 0.15
    iterations: int = 3
    anchor_time: float = 0.1
    decay_time: float = 2.0
    stance: bool = True
    anchor: bool = True
    clearance: float = 0.03

    def __post_init__(self) -> None:
        for name in ("max_shift", "anchor_time", "decay_time"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if self.clearance < 0:
            raise ValueError(f"clearance must be >= 0, got {self.clearance}")
        if self.iterations < 1:
            raise ValueError(f"iterations must be >= 1, got {self.iterations}")


def swing_rise(lowest: float, clearance: float, phase: float) -> float:
    """How far (m) to raise a swing foot whose lowest colliding point is ``lowest`` m above
    the floor, at the swing's fraction ``phase`` elapsed, so that it passes at least
    ``clearance`` m over the floor at mid-swing: ``max(clearance - lowest, 0)·sin(π·phase)``."""
    return max(clearance - lowest, 0.0) * float(np.sin(np.pi * phase))


def swing_phases(reference: ReferenceMotion, model: mujoco.MjModel) -> np.ndarray:
    """For each foot (2, T): the fraction of its swing elapsed at each step (0 at lift-off,
    1 at touchdown), NaN while the reference has it planted (calcaneus or toes within
    ``PLANTED_HEIGHT`` of the floor)."""
    out = np.full((len(SIDES), reference.n_steps), np.nan)
    for k, side in enumerate(SIDES):
        bodies = [model.body(f"{b}_{side}").id for b in FOOT]
        planted = reference.clearance[:, bodies].min(axis=1) < PLANTED_HEIGHT
        for start, stop in true_runs(~planted):
            out[k, start:stop] = (np.arange(start, stop) - start + 1) / (stop - start + 1)
    return out


def heading(mat: np.ndarray) -> float:
    """Yaw (rad) about the world z axis of a body orientation (9,) or (3, 3)."""
    mat = np.reshape(mat, (3, 3))
    return float(np.arctan2(mat[1, 0], mat[0, 0]))


def placement_shift(d: np.ndarray, v: np.ndarray, gains: PlacementGains) -> np.ndarray:
    """``Δ = position·d + velocity·v`` (2,) m, scaled down to at most ``max_shift``."""
    shift = gains.position * np.asarray(d) + gains.velocity * np.asarray(v)
    size = float(np.linalg.norm(shift))
    return shift * (gains.max_shift / size) if size > gains.max_shift else shift


class FootPlacement:
    """The balance-corrected state to track at each step (see the module docstring)."""

    def __init__(
        self, model: mujoco.MjModel, mapping, reference: ReferenceMotion,
        gains: PlacementGains | None = None,
    ) -> None:  # fmt: skip
        self.model, self.reference = model, reference
        self.gains = gains or PlacementGains()
        self.legs = [LegSolver(model, mapping, side) for side in SIDES]
        self.phase = swing_phases(reference, model)
        self.feet = [[model.body(f"{b}_{side}").id for b in FOOT] for side in SIDES]
        self.com = centre_of_mass(model, reference.qpos)
        self.com_velocity = np.gradient(self.com, reference.dt, axis=0)
        self.root = int(model.jnt_qposadr[model.joint(FREE_JOINT_NAME).id])
        self.root_dof = int(model.jnt_dofadr[model.joint(FREE_JOINT_NAME).id])
        self.offset = np.zeros(2)  # horizontal shift of the reference now (m)
        self.anchor = np.zeros(2)  # what the offset follows (m)
        self.velocity = np.zeros(2)  # the offset's rate (m/s)
        self.shifts = np.zeros((len(SIDES), len(self.legs[0].adr)))  # last IK change per leg
        self._goal = mujoco.MjData(model)

    def error(self, data: mujoco.MjData, step: int) -> tuple[np.ndarray, np.ndarray]:
        """Horizontal CoM position and velocity error (2,) each, simulation minus the
        re-anchored reference; ``data`` needs kinematics and velocities (``mj_step1``)."""
        mujoco.mj_subtreeVel(self.model, data)
        d = data.subtree_com[0, :2] - (self.com[step, :2] + self.offset)
        v = data.subtree_linvel[0, :2] - (self.com_velocity[step, :2] + self.velocity)
        return d, v

    def _touchdown(self, data: mujoco.MjData, step: int, side: int) -> None:
        """Anchor the reference so that foot ``side``'s calcaneus is where the simulated
        one is."""
        body = self.legs[side].body
        self.anchor = data.xpos[body, :2] - self.reference.frame_pos[step, body, :2]

    def __call__(self, data: mujoco.MjData, step: int) -> tuple[np.ndarray, np.ndarray]:
        """The state (qpos (nq,), qvel (nv,)) to track at ``step`` for the simulation in
        ``data`` (after ``mj_step1``); advances the re-anchoring by one step."""
        gains, ref, dt = self.gains, self.reference, self.reference.dt
        if step > 0:
            for side in range(len(SIDES) if gains.anchor else 0):
                if np.isnan(self.phase[side, step]) and not np.isnan(self.phase[side, step - 1]):
                    self._touchdown(data, step, side)
        self.anchor *= np.exp(-dt / gains.decay_time)
        previous = self.offset.copy()
        self.offset += (self.anchor - self.offset) * (1.0 - np.exp(-dt / gains.anchor_time))
        self.velocity = (self.offset - previous) / dt
        d, v = self.error(data, step)
        shift = placement_shift(d, v, gains)
        qpos, qvel = ref.qpos[step].copy(), ref.qvel[step].copy()
        goal = self._goal
        goal.qpos[:] = ref.qpos[step]
        mujoco.mj_kinematics(self.model, goal)
        for side, leg in enumerate(self.legs):
            phase = self.phase[side, step]
            position = goal.xpos[leg.body].copy()
            quat = goal.xquat[leg.body].copy()
            if np.isnan(phase):
                if not gains.stance:
                    self.shifts[side] = 0.0
                    continue
                # planted: the floor holds the foot's horizontal place and heading, so the
                # leg aims there (with the reference's height, pitch and roll)
                position[:2] = data.xpos[leg.body, :2] - self.offset
                turn = heading(data.xmat[leg.body]) - heading(goal.xmat[leg.body])
                mujoco.mju_mulQuat(quat, np.array([np.cos(turn / 2), 0, 0, np.sin(turn / 2)]),
                                   goal.xquat[leg.body])  # fmt: skip
            else:
                position[:2] += phase * phase * (3.0 - 2.0 * phase) * shift
                lowest = ref.clearance[step, self.feet[side]].min()
                position[2] += swing_rise(lowest, gains.clearance, phase)
            solved = leg.solve(ref.qpos[step], position, quat, gains.iterations)
            change = solved[leg.adr] - ref.qpos[step, leg.adr]
            qpos[leg.adr] += change
            qvel[leg.vel] += (change - self.shifts[side]) / dt
            self.shifts[side] = change
        qpos[self.root : self.root + 2] += self.offset
        qvel[self.root_dof : self.root_dof + 2] += self.velocity
        return qpos, qvel
