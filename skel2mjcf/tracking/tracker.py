"""Physics-based tracking of a SKEL motion clip with a generated MuJoCo model.

:func:`track` puts the model on a floor, starts it in the clip's first state and runs
``mj_step`` at the model timestep for the length of the clip, with the motors driven by
:class:`~skel2mjcf.tracking.controller.TrackingController` (optionally helped by a residual
root wrench), or, with no external force, by the policy a planner (:mod:`.planner`; the
time-varying LQR of :mod:`.lqr_planner`) computed around the controller's
residual-assisted run. It stops early when the body falls or the simulation diverges
(:mod:`.falls`). Everything the metrics need is recorded.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from skel2mjcf.mjcf.kinematic_tree import SKEL_TO_MUJOCO
from skel2mjcf.mjcf.scene import FLOOR_NAME
from skel2mjcf.motion.clip import MotionClip, Prop
from skel2mjcf.skel.skeleton import FOOT_JOINTS, JOINT_NAMES
from skel2mjcf.tracking.consistency import PASSES, followed_pass, root_correction, root_filter
from skel2mjcf.tracking.controller import CONTACT_GAP, Gains, TrackingController
from skel2mjcf.tracking.falls import diverged, fallen
from skel2mjcf.tracking.layout import ModelLayout
from skel2mjcf.tracking.planner import Planner, TrackingProblem
from skel2mjcf.tracking.reference import ReferenceMotion, followed_path, offset_reference
from skel2mjcf.tracking.supports import PROP_PREFIX, is_support, support_geoms

#: Every how many steps the reference's own residual is evaluated.
REFERENCE_STRIDE = 5
#: Longest wall time (s) between two progress lines of a stage that reports its steps.
PROGRESS_INTERVAL = 3.0
#: Floor contact ``solref`` (time constant s, damping ratio): stiffer than MuJoCo's default
#: 0.02 s, whose contacts let a light toe box sink ~1 cm under the body weight at push-off.
FLOOR_SOLREF = (0.005, 1.0)
#: SKEL bodies of each foot (their floor contacts count for foot skating).
FOOT_BODIES = {side: tuple(JOINT_NAMES.index(name) for name in names)
               for side, names in FOOT_JOINTS.items()}  # fmt: skip


@dataclass(frozen=True)
class TrackingResult:
    """What one tracking run recorded, one row per simulated step (T ≤ reference steps).

    ``body_pos`` (T, 24, 3) simulated SKEL body positions (m, MuJoCo world) against
    ``reference.body_pos[:T]``; ``qpos`` (T, nq); ``residual`` (T, 6) the root wrench the
    contacts could not supply (world force N, local torque N·m: applied only when
    ``residual_mode``); ``qvel`` (T, nv) and ``ctrl`` (T, nu) the velocities and the motor
    (or servo) controls of each step; ``torque`` (T, nu) N·m asked of the motors,
    ``saturated`` (T, nu) where that exceeded the motor's ``torque_limits`` (nu, 2: most
    negative and most positive torque, N·m); ``foot_slip`` (T, 2) mean
    horizontal speed (m/s) of the right/left foot's floor contacts (NaN without contact);
    ``ground_force`` (T, 2, 3) N the floor's force on the right/left foot (world frame);
    ``fall_step`` the step of the fall (or of the divergence, ``diverged``) or None;
    ``planner`` the planner that drove the motors (None: the greedy controller);
    ``wall_time`` s; ``assisted`` the residual-assisted run the planner planned from, else
    None; ``choice`` what the planner chose (the LQR: which regulator was kept and how long
    each tried held), else None.
    """

    reference: ReferenceMotion
    body_pos: np.ndarray
    qpos: np.ndarray
    residual: np.ndarray
    torque: np.ndarray
    saturated: np.ndarray
    foot_slip: np.ndarray
    contact_force: np.ndarray
    residual_mode: bool
    fall_step: int | None
    mass: float
    gravity: float
    actuator_names: tuple[str, ...]
    torque_limits: np.ndarray
    wall_time: float
    gains: Gains
    clip_fps: float
    source: str
    diverged: bool = False
    reference_residual: np.ndarray | None = None
    ground_force: np.ndarray | None = None
    planner: Planner | None = None
    raw_reference_residual: np.ndarray | None = None
    qvel: np.ndarray | None = None
    ctrl: np.ndarray | None = None
    assisted: TrackingResult | None = None
    choice: dict | None = None

    @property
    def n_steps(self) -> int:
        return int(self.body_pos.shape[0])

    @property
    def dt(self) -> float:
        return self.reference.dt


def scene_spec(built, toe_contact: bool = True, props: tuple[Prop, ...] = ()) -> mujoco.MjSpec:
    """The built model's spec on a floor plane (z = 0, default friction), with ``props``
    (:class:`~skel2mjcf.motion.clip.Prop`, SKEL world) as static boxes named
    ``prop_<k>_<kind>`` that the body stands or sits on.

    The floor reports contacts from :data:`CONTACT_GAP` away (its ``gap``: such contacts
    exert no force until the geoms touch, MuJoCo ≥ 3.9 semantics), so that the controller
    can plan with a foot that is about to land or rests exactly on the floor; its contacts
    are stiffer than MuJoCo's default (:data:`FLOOR_SOLREF`), and the props' are as the
    floor's. Without
    ``toe_contact`` the toe boxes do not collide with the floor (for clips that bend no toes
    at push-off, whose rigid toe boxes would reach below the floor there; the foot box under
    the calcaneus, which reaches forward to the ball of the foot, then carries the foot
    instead)."""
    spec = built.spec.copy()
    floor = next((g for g in spec.geoms if g.name == FLOOR_NAME), None)
    if floor is None:
        floor = spec.worldbody.add_geom(name=FLOOR_NAME, type=mujoco.mjtGeom.mjGEOM_PLANE,
                                        size=[0.0, 0.0, 0.05])  # fmt: skip
    floor.gap = CONTACT_GAP
    floor.priority = 1  # its contact parameters win over the body geoms'
    floor.solref = FLOOR_SOLREF
    for k, prop in enumerate(props):
        rotation = SKEL_TO_MUJOCO @ prop.rotation @ SKEL_TO_MUJOCO.T
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, rotation.ravel())
        spec.worldbody.add_geom(  # light wood
            name=f"{PROP_PREFIX}{k}_{prop.kind}", type=mujoco.mjtGeom.mjGEOM_BOX,
            size=prop.half_sizes @ np.abs(SKEL_TO_MUJOCO.T), pos=SKEL_TO_MUJOCO @ prop.center,
            quat=quat, priority=1, solref=FLOOR_SOLREF, rgba=[0.72, 0.58, 0.42, 1.0],
            gap=CONTACT_GAP,
        )  # fmt: skip
    if not toe_contact:
        for side in ("r", "l"):
            for geom in spec.body(f"toes_{side}").geoms:
                geom.contype = 0
                geom.conaffinity = 0
    return spec


def scene_model(
    built, toe_contact: bool = True, props: tuple[Prop, ...] = ()
) -> tuple[mujoco.MjModel, int]:
    """The compiled :func:`scene_spec` and its floor geom id."""
    model = scene_spec(built, toe_contact, props).compile()
    return model, int(model.geom(FLOOR_NAME).id)


@functools.lru_cache(maxsize=8)
def _foot_of_body(model: mujoco.MjModel) -> np.ndarray:
    """The foot (0: right, 1: left, -1: none; :data:`FOOT_BODIES`) of each body (nbody,)."""
    side_of = np.full(model.nbody, -1)
    for side, joints in enumerate(FOOT_BODIES.values()):
        side_of[[model.body(JOINT_NAMES[j]).id for j in joints]] = side
    return side_of


def _floor_foot_contacts(
    model: mujoco.MjModel, data: mujoco.MjData, floor: int | np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Of the current contacts between the floor (or any of the support geoms ``floor``:
    the floor and the props) and a foot body (:data:`FOOT_BODIES`): their indices in
    ``data.contact``, the other geom of each and its foot (0: right, 1: left)."""
    geoms = data.contact.geom
    other = np.where(is_support(geoms[:, 0], floor), geoms[:, 1], geoms[:, 0])
    sides = _foot_of_body(model)[model.geom_bodyid[other]]
    index = np.flatnonzero(is_support(geoms, floor).any(axis=1) & (sides >= 0))
    return index, other[index], sides[index]


def foot_slip_speeds(
    model: mujoco.MjModel, data: mujoco.MjData, floor: int | np.ndarray
) -> np.ndarray:
    """Mean horizontal speed (m/s) of the touching floor contact points of each foot (2,),
    NaN for a foot without contact. Needs kinematics, velocities and contacts of the
    current state (``mj_step1`` or ``mj_forward``): a point's velocity is its body's
    ``cvel`` moved from the body's subtree centre of mass to the point."""
    index, other, sides = _floor_foot_contacts(model, data, floor)
    touching = data.contact.dist[index] <= 0
    index, sides = index[touching], sides[touching]
    bodies = model.geom_bodyid[other[touching]]
    turn, move = data.cvel[bodies, :3], data.cvel[bodies, 3:]  # at the subtree's COM
    arm = data.contact.pos[index] - data.subtree_com[model.body_rootid[bodies]]
    speed = np.hypot(move[:, 0] + turn[:, 1] * arm[:, 2] - turn[:, 2] * arm[:, 1],
                     move[:, 1] + turn[:, 2] * arm[:, 0] - turn[:, 0] * arm[:, 2])  # fmt: skip
    count = np.bincount(sides, minlength=2)
    return np.divide(np.bincount(sides, weights=speed, minlength=2), count,
                     out=np.full(2, np.nan), where=count > 0)  # fmt: skip


def foot_ground_forces(
    model: mujoco.MjModel, data: mujoco.MjData, floor: int | np.ndarray
) -> np.ndarray:
    """Ground reaction force (2, 3) N, world frame, on the right and left foot (its talus,
    calcaneus and toes): the sum of the contact forces of the floor (or of the support
    geoms ``floor``: the floor and the props) on them in the step that
    ``mj_step2`` (or ``mj_forward``) last solved."""
    out = np.zeros((2, 3))
    local = np.zeros(6)
    index, _, sides = _floor_foot_contacts(model, data, floor)
    active = data.contact.efc_address[index] >= 0
    for k, side in zip(index[active], sides[active], strict=True):
        mujoco.mj_contactForce(model, data, k, local)
        force = data.contact.frame[k].reshape(3, 3).T @ local[:3]  # on geom2, from geom1
        out[side] += force if is_support(data.contact.geom[k, 0], floor) else -force
    return out


def reference_residual(
    model: mujoco.MjModel, controller: TrackingController, stride: int = 1
) -> np.ndarray:
    """The root wrench (T', 6) the floor cannot supply when the body is exactly in the
    followed reference state (every ``stride``-th step): the clip's own dynamic
    inconsistency on this model, whatever a controller does."""
    data = mujoco.MjData(model)
    reference = controller.reference
    steps = range(0, reference.n_steps, stride)
    out = np.zeros((len(steps), 6))
    for row, i in enumerate(steps):
        data.qpos[:] = reference.qpos[i]
        data.qvel[:] = reference.qvel[i]
        mujoco.mj_step1(model, data)
        out[row] = controller.residual_wrench(data, i)
    return out


def _time_left(begin: float, done: float, total: float) -> str:
    """``", ~N s left"``: the wall time a stage begun at ``begin`` (``time.perf_counter``
    s) still needs for ``total`` units of work at the rate of its ``done`` so far (nothing
    before the first unit or after the last)."""
    if not 0 < done < total:
        return ""
    return f", ~{(time.perf_counter() - begin) / done * (total - done):.0f} s left"


def _seconds_progress(
    progress: Callable[[str], None] | None, source: str, dt: float, start: float
) -> Callable[[str, int, int], None] | None:
    """A ``(what, done, total)`` step-count callback that prints ``what`` through
    ``progress`` once per simulated second (steps of ``dt`` s), or sooner when
    :data:`PROGRESS_INTERVAL` s of wall time went by since the last line (of any stage;
    at first, since this call), with the wall time since ``start`` and the time the stage
    ``what`` still needs (a stage begins at the line before its first)."""
    if progress is None:
        return None
    shown: dict[str, tuple[float, float]] = {}  # what: (simulated s shown, stage begun)
    last = [time.perf_counter()]  # the last line's wall time (at first: this call's)

    def report(what: str, done: int, total: int) -> None:
        now = time.perf_counter()
        seconds, begun = shown.setdefault(what, (0.0, last[0]))
        if done * dt >= seconds + 1.0 or now - last[0] >= PROGRESS_INTERVAL or done == total:
            shown[what], last[0] = (float(int(done * dt)), begun), now
            progress(f"{source}: {what} {done * dt:.1f}/{total * dt:.1f} s, "
                     f"{now - start:.0f} s wall{_time_left(begun, done, total)}")  # fmt: skip

    return report


def track(
    clip: MotionClip,
    built,
    *,
    residual: bool = True,
    gains: Gains | None = None,
    duration: float | None = None,
    toe_contact: bool = True,
    root_smoothing: float = 0.0,
    balance: bool | None = None,
    planner: Planner | None = None,
    consistent: bool = False,
    progress: Callable[[str], None] | None = None,
    step_hook: Callable[[int, mujoco.MjData], None] | None = None,
) -> TrackingResult:
    """Track ``clip`` with ``built`` (a :class:`skel2mjcf.mjcf.BuiltModel`, free root, motor
    actuators) on a floor; ``residual`` applies the (capped) residual root wrench;
    ``duration`` (s) tracks only the clip's beginning; ``toe_contact`` lets the toe boxes
    touch the floor (see :func:`scene_model`); ``root_smoothing`` (s) low-passes the
    followed root translation and ``balance`` (default: on without residual) shifts it
    sideways over the planted feet (see
    :func:`~skel2mjcf.tracking.reference.reference_motion`). ``planner``
    (:class:`~.planner.Planner`, e.g. :class:`~.lqr_planner.LqrPlanner`; no residual)
    replaces the greedy controller by the policy it plans around this function's own
    residual-assisted run of the clip (``residual=True, consistent=True``; the run stops
    where that one fell). ``consistent`` first filters and changes the followed root path so
    that the reference's own residual falls (:mod:`.consistency`). ``progress`` gets one
    line per simulated second. ``step_hook(step, data)`` is called at every step of the
    run, after its controls (and residual) are set, before the physics step; a planner's
    ``watch`` hook (:mod:`.planner`) sees the assisted run so.

    A run stops at a fall, or when the simulation diverges (non-finite or runaway state,
    :func:`~.falls.diverged`): ``diverged`` is then set and its metrics are not to be
    used."""
    if planner is not None and residual:
        raise ValueError("the planner tracks without residual: pass residual=False")
    start = time.perf_counter()
    if duration is not None:
        if duration <= 0:
            raise ValueError(f"duration must be positive, got {duration}")
        clip = clip.slice(0, int(np.floor(duration * clip.fps + 1e-9)) + 1)
    model, floor = scene_model(built, toe_contact, clip.props or ())
    floor = support_geoms(model, floor)  # the floor and the props carry the body
    layout = ModelLayout.from_model(model, built.mapping)
    assisted = watched = None
    if planner is not None:
        watch = getattr(planner, "watch", None)
        watched = watch(model) if watch is not None else None
        assisted = track(clip, built, residual=True, gains=gains, toe_contact=toe_contact,
                         root_smoothing=root_smoothing, balance=balance, consistent=True,
                         progress=None if progress is None
                         else lambda line: progress(f"residual-assisted run: {line}"),
                         step_hook=watched)  # fmt: skip
    balance = not residual if balance is None else balance

    path = None

    def follow(offset: np.ndarray | None) -> tuple[ReferenceMotion, TrackingController, np.ndarray]:
        """The reference with the root ``offset``, its controller and its own residual (the
        stages no offset changes computed once, for every residual reduction pass)."""
        nonlocal path
        if path is None:
            path = followed_path(clip, built, model, model.opt.timestep, root_smoothing, balance)
        reference = offset_reference(path, built, model, offset)
        controller = TrackingController(model, layout, reference, floor, gains, residual)
        return reference, controller, reference_residual(model, controller, REFERENCE_STRIDE)

    if assisted is not None:
        reference, clip_residual = assisted.reference, assisted.reference_residual
        raw_residual = assisted.raw_reference_residual
        controller = TrackingController(model, layout, reference, floor, gains, residual)
    else:
        reference, controller, clip_residual = follow(None)
        raw_residual = clip_residual
    weight = layout.mass * controller.gravity

    first_pass_done: list[float] = []  # the first pass also builds what all passes share
    # each pass's mean residual, and the lowest pass (the first of equals): only it and the
    # current one are held, not every pass's reference
    means: list[float] = []
    lowest: tuple[ReferenceMotion, TrackingController, np.ndarray] | None = None

    def reduced(done: int) -> None:
        nonlocal lowest
        means.append(_mean_force(clip_residual))
        if lowest is None or means[-1] < min(means[:-1]):
            lowest = (reference, controller, clip_residual)
        if done == 1:
            first_pass_done.append(time.perf_counter())
        if progress is not None:
            left = 100.0 * means[-1] / weight
            # later passes are timed from the first one's end
            since, counted = (start, 0) if done == 1 else (first_pass_done[0], 1)
            eta = _time_left(since, done - counted, PASSES + 1 - counted)
            progress(f"{clip.source}: reference residual {left:.1f} % BW after residual "
                     f"reduction pass {done}/{PASSES + 1}, {time.perf_counter() - start:.0f} "
                     f"s wall{eta}")  # fmt: skip

    if consistent and assisted is None:
        offset = root_filter(reference.trans, reference.dt)
        reference, controller, clip_residual = follow(offset)
        reduced(1)
    for done in range(PASSES if consistent and assisted is None else 0):
        times = np.arange(0, reference.n_steps, REFERENCE_STRIDE) * reference.dt
        offset = offset + root_correction(clip_residual[:, :3], times, layout.mass,
                                          controller.gravity, reference.dt,
                                          reference.n_steps)  # fmt: skip
        reference, controller, clip_residual = follow(offset)
        reduced(done + 2)
    if means and (chosen := followed_pass(means)) != len(means) - 1:
        reference, controller, clip_residual = lowest
        if progress is not None:
            progress(f"{clip.source}: the last pass diverged; following pass {chosen + 1}'s "
                     f"reference")  # fmt: skip
    policy = None
    if planner is not None:
        steps_done = _seconds_progress(progress, clip.source, reference.dt, start)
        said = None if progress is None else lambda line: progress(f"{clip.source}: {line}")
        policy = planner.plan(TrackingProblem(model, layout, assisted, steps_done, said,
                                              watched))  # fmt: skip
    data = mujoco.MjData(model)
    data.qpos[:] = reference.qpos[0]
    data.qvel[:] = reference.qvel[0]
    n = reference.n_steps
    body_pos = np.zeros((n, len(JOINT_NAMES), 3))
    rows = {"residual": np.zeros((n, 6)), "torque": np.zeros((n, model.nu)),
            "slip": np.full((n, 2), np.nan), "contact": np.zeros((n, 3)),
            "grf": np.zeros((n, 2, 3)), "qvel": np.zeros((n, model.nv)),
            "ctrl": np.zeros((n, model.nu))}  # fmt: skip
    qpos = np.zeros((n, model.nq))
    fall_step = None
    is_diverged = False
    steps = n
    per_second, loop_begun = round(1.0 / reference.dt), time.perf_counter()
    for i in range(n):
        mujoco.mj_step1(model, data)
        if diverged(data):
            is_diverged, fall_step, steps = True, max(i - 1, 0), max(i, 1)
            break
        body_pos[i] = data.xpos[layout.body_ids]
        qpos[i] = data.qpos
        rows["qvel"][i] = data.qvel
        rows["slip"][i] = foot_slip_speeds(model, data, floor)
        if progress is not None and i and i % per_second == 0:
            error = 1000 * np.linalg.norm(body_pos[i] - reference.body_pos[i], axis=1).mean()
            wall = time.perf_counter() - start
            progress(f"{clip.source}: {i * reference.dt:.1f}/{(n - 1) * reference.dt:.1f} s, "
                     f"joint error {error:.0f} mm, {wall:.0f} s wall"
                     f"{_time_left(loop_begun, i, n - 1)}")  # fmt: skip
        if fallen(body_pos[i], reference.body_pos[i]):
            fall_step, steps = i, i + 1
            break
        if i == n - 1:
            break
        if policy is not None and i >= policy.n_steps:
            fall_step, steps = i, i + 1  # the assisted run it planned from fell here
            break
        if policy is not None:
            rows["torque"][i] = policy(data, i)
        else:
            command = controller(data, i)
            data.ctrl[:] = command.ctrl
            data.qfrc_applied[layout.root_dofs] = command.residual if residual else 0.0
            rows["residual"][i] = command.residual
            rows["torque"][i] = command.torque
            rows["contact"][i] = command.contact_force
        rows["ctrl"][i] = data.ctrl
        if step_hook is not None:
            step_hook(i, data)
        mujoco.mj_step2(model, data)
        rows["grf"][i] = foot_ground_forces(model, data, floor)
    # the last recorded state has no command of its own: repeat the previous one
    if steps > 1:
        for key in ("residual", "torque", "contact", "grf", "ctrl"):
            rows[key][steps - 1] = rows[key][steps - 2]
    if policy is not None:
        rows["contact"] = rows["grf"].sum(axis=1)
    torque = rows["torque"][:steps]
    low, high = layout.torque_limits.T
    return TrackingResult(
        reference=reference,
        body_pos=body_pos[:steps],
        qpos=qpos[:steps],
        residual=rows["residual"][:steps],
        torque=torque,
        saturated=(torque < low) | (torque > high),
        foot_slip=rows["slip"][:steps],
        contact_force=rows["contact"][:steps],
        residual_mode=residual,
        fall_step=fall_step,
        mass=layout.mass,
        gravity=float(np.linalg.norm(model.opt.gravity)),
        actuator_names=tuple(model.actuator(a).name for a in range(model.nu)),
        torque_limits=layout.torque_limits,
        wall_time=time.perf_counter() - start,
        gains=controller.gains,
        clip_fps=clip.fps,
        source=clip.source,
        diverged=is_diverged,
        reference_residual=clip_residual,
        ground_force=rows["grf"][:steps],
        planner=planner,
        raw_reference_residual=raw_residual,
        qvel=rows["qvel"][:steps],
        ctrl=rows["ctrl"][:steps],
        assisted=assisted,
        choice=None if policy is None else policy.choice,
    )


def _mean_force(residual: np.ndarray) -> float:
    """Mean norm (N) of the force part of a residual (T, 6)."""
    return float(np.linalg.norm(residual[:, :3], axis=1).mean())
