"""Simulation speed of the SKEL walker per physics preset, against dm_control's CMU humanoid.

1. Drop test: each body dropped in dm_control's locomotion ``Floor`` arena (whose
   ``<option>`` sets elliptic friction cones and 5 noslip iterations; 2 ms steps), upright
   with its joints at its standing pose, zero velocity and zero controls, stepped
   ``--steps`` times (default 3000, 6 s) with ``mujoco.mj_step``. Two starts: the root at
   1 m (the CMU humanoid stands at 1.143 m, so its feet start inside the floor) and each
   body at its own standing root height. Rounds are interleaved over the bodies and the
   best of ``--rounds`` is kept; steps per second of this thread's CPU time (robust to
   other load on a shared machine) and of wall time, with nv, geoms, equality
   constraints, the mean constraint rows per step, the contacts at the end and the worst
   drift (mm) of the coupled slides from their exact values during the drop.
   Bodies: the CMU humanoid (``CMUHumanoidPositionControlledV2020``, the reference of the
   "× CMU" column), ``SkelWalker(skin=False, bones=False)`` in the ``exact`` preset, the
   same with the sparse constraint Jacobian MuJoCo picks by itself (the setting before the
   dense one), and the ``fast`` preset; then two pairs that act alike at zero controls.
   The V2020 humanoid's position servos hold every joint at a fixed angle, so it lands
   stiff, lying on its back on ~5 contacts, while the SKEL walker's torque motors at zero
   go limp and it lies in a heap on 14-16 contacts with joints at their range ends. The
   limp pair: dm_control's torque-driven ``CMUHumanoid`` (the reference of the "× limp"
   column); the servo pair: the SKEL walker with ``actuators="position"`` in each preset.
2. dm_control environment steps per second (``skel2mjcf.dm_control.make_environment``,
   30 ms control steps of 15 physics steps, uniformly random actions, resets included) of
   the ``stand`` task and of the ``track`` task on the bundled walk, per preset.
3. Profile of one step, from ``mujoco.MjData.timer`` (a thread-CPU-time ``mjcb_time``):
   µs per step in each pipeline stage, averaged over states of the drop test (every 10th
   step). Each state is stepped twice, with and without noslip, which splits the
   constraint stage into the Newton solver and the noslip pass; the projection
   ``J·M⁻¹·Jᵀ`` is computed only for noslip. Then where the SKEL body's extra cost over
   the CMU humanoid goes, stage by stage. The Python timer callback costs time of its own
   (~50 µs per step, mostly in "other"): compare stages between bodies, not with 1/rate.
4. What each kind of constraint costs: the drop test's steps per second again with the
   contacts off (``mjDSBL_CONTACT``: the body falls through the floor, so only couplings
   and joint limits remain) and with every constraint off (``mjDSBL_CONSTRAINT``).
5. Settings tried on ``exact`` (each on a fresh ``exact`` walker's compiled model, in the
   drop test beside the two CMU humanoids): the Newton solver's ``iterations`` 3 (the
   drop needs ~6), ``ls_iterations`` 5, ``tolerance`` 1e-6, and ``fast``'s contacts
   (the condim-1 geoms above the floor's priority: trunk and limbs frictionless).
6. What ``fast`` costs: the per-body pose error (mm) against the SKEL reference
   (:func:`skel2mjcf.checks.match_report.pose_error`) over the match report's 100 random
   poses and over the frames of the bundled walk.

Run: ``python benchmarks/sim_speed.py [--rounds 4] [--steps 3000] [--env-steps 200]``.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable
from dataclasses import dataclass

os.environ.setdefault("MUJOCO_GL", "egl")  # dm_control imports a GL backend; none renders

import mujoco
import numpy as np
from dm_control import mjcf
from dm_control.locomotion.arenas import floors
from dm_control.locomotion.walkers import cmu_humanoid

from skel2mjcf.checks.match_report import pose_error
from skel2mjcf.dm_control import SkelWalker, make_environment
from skel2mjcf.io.bundled import demo_walk_path
from skel2mjcf.mjcf import build_from_model
from skel2mjcf.mjcf.collision import FRICTIONLESS_CONDIM, FRICTIONLESS_PRIORITY
from skel2mjcf.mjcf.kinematic_tree import FREE_JOINT_NAME
from skel2mjcf.mjcf.scene import PHYSICS_PRESETS
from skel2mjcf.motion import read_motion
from skel2mjcf.skel.source import load_model

DROP_ROOT_HEIGHT = 1.0  # m
CMU = "CMU humanoid (V2020, position)"
CMU_LIMP = "CMU humanoid (torque, limp)"
EXACT = "SKEL exact"
FAST = "SKEL fast"
#: Profiled bodies: (column, label).
PROFILED = (("CMU", CMU), ("CMU limp", CMU_LIMP), ("exact", EXACT), ("fast", FAST))
#: Section 4: (column, disabled constraint kinds).
CONSTRAINTS_OFF = (
    ("all on", 0),
    ("no contacts", mujoco.mjtDisableBit.mjDSBL_CONTACT),
    ("none", mujoco.mjtDisableBit.mjDSBL_CONSTRAINT),
)
PROFILE_STRIDE = 10  # profile every 10th state of the drop test
#: MuJoCo constraint types counted per step (mjtConstraint).
ROW_KINDS = {
    "equality": (mujoco.mjtConstraint.mjCNSTR_EQUALITY,),
    "limit": (mujoco.mjtConstraint.mjCNSTR_LIMIT_JOINT,),
    "contact": (
        mujoco.mjtConstraint.mjCNSTR_CONTACT_FRICTIONLESS,
        mujoco.mjtConstraint.mjCNSTR_CONTACT_PYRAMIDAL,
        mujoco.mjtConstraint.mjCNSTR_CONTACT_ELLIPTIC,
    ),
}
_T = mujoco.mjtTimer
#: Leaf stages of mj_step: (label, timers summed).
STAGES = (
    ("kinematics", (_T.mjTIMER_POS_KINEMATICS,)),
    ("inertia (CRB, factor M)", (_T.mjTIMER_POS_INERTIA,)),
    ("collision", (_T.mjTIMER_COL_BROAD, _T.mjTIMER_COL_NARROW)),
    ("make constraint", (_T.mjTIMER_POS_MAKE,)),
    ("project J·M⁻¹·Jᵀ (noslip)", (_T.mjTIMER_POS_PROJECT,)),
    ("velocity", (_T.mjTIMER_VELOCITY,)),
    ("actuation", (_T.mjTIMER_ACTUATION,)),
    ("constraint solve", (_T.mjTIMER_CONSTRAINT,)),
    ("advance", (_T.mjTIMER_ADVANCE,)),
)


@dataclass
class Body:
    """One walker in its own ``Floor`` arena, ready to be dropped."""

    label: str
    physics: mjcf.Physics
    start: np.ndarray  # qpos at the start of the drop
    walker: SkelWalker | None  # None: the CMU humanoid

    @property
    def model(self) -> mujoco.MjModel:
        return self.physics.model.ptr

    @property
    def data(self) -> mujoco.MjData:
        return self.physics.data.ptr

    def reset(self) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = self.start


def drop_body(label: str, walker, root_height: float | None) -> Body:
    """``walker`` in a ``Floor`` arena, upright at its standing pose, the root at
    ``root_height`` m (None: its own standing root height)."""
    arena = floors.Floor()
    walker.create_root_joints(arena.attach(walker))
    physics = mjcf.Physics.from_mjcf_model(arena.mjcf_model)
    pose = walker.upright_pose
    if pose.qpos is not None:
        physics.bind(walker.mocap_joints).qpos = pose.qpos
    height = pose.xpos[2] if root_height is None else root_height
    walker.set_pose(physics, position=(0.0, 0.0, height), quaternion=pose.xquat)
    skel = walker if isinstance(walker, SkelWalker) else None
    return Body(label, physics, physics.data.qpos.copy(), skel)


def kinematic_qpos(walker: SkelWalker, physics: mjcf.Physics) -> np.ndarray:
    """The walker's state in an arena as a ``qpos`` of its kinematic model."""
    model = walker.kinematic_model
    qpos = np.zeros(model.nq)
    adr = model.joint(FREE_JOINT_NAME).qposadr[0]
    qpos[adr : adr + 7] = physics.bind(mjcf.get_frame_freejoint(walker.mjcf_model)).qpos
    qpos[walker.mocap_qpos_index] = physics.bind(walker.mocap_joints).qpos
    return qpos


def slide_drift_mm(walker: SkelWalker, history: np.ndarray) -> float | None:
    """Worst |slide - exact value| (mm) over kinematic ``qpos`` rows; None without slides."""
    mapping = walker.mapping
    if not mapping.slides:
        return None
    poses, _ = mapping.skel_from_qpos(history)
    exact = np.stack([slide.exact(poses) for slide in mapping.slides], axis=1)
    return float(1e3 * np.abs(history[:, mapping.slide_adr] - exact).max())


def skel_walker(physics: str, jacobian: str | None = None, actuators: str = "motor") -> SkelWalker:
    """The benchmarked SKEL walker (no skin or bone meshes) with ``actuators`` ('motor':
    torque motors, 'position': servos); ``jacobian`` overrides the constraint Jacobian
    option ('auto': MuJoCo's own choice, sparse at this nv)."""
    walker = SkelWalker(skin=False, bones=False, physics=physics, actuators=actuators)
    if jacobian is not None:
        walker.mjcf_model.option.jacobian = jacobian
    return walker


def bodies(root_height: float | None) -> list[Body]:
    makers: list[tuple[str, Callable[[], object]]] = [
        (CMU, cmu_humanoid.CMUHumanoidPositionControlledV2020),
        (EXACT, lambda: skel_walker("exact")),
        ("SKEL exact, sparse Jacobian (before)", lambda: skel_walker("exact", "auto")),
        (FAST, lambda: skel_walker("fast")),
        (CMU_LIMP, cmu_humanoid.CMUHumanoid),
        ("SKEL exact, position actuators", lambda: skel_walker("exact", actuators="position")),
        ("SKEL fast, position actuators", lambda: skel_walker("fast", actuators="position")),
    ]
    return [drop_body(label, make(), root_height) for label, make in makers]


def drop(body: Body, steps: int) -> tuple[float, float, dict[str, float], int, float | None]:
    """Steps per second (thread CPU time, wall time), mean constraint rows per step by
    kind, contacts at the end and coupled-slide drift (mm, or None) of one drop."""
    body.reset()
    model, data = body.model, body.data
    rows = dict.fromkeys(ROW_KINDS, 0)
    cpu, wall = time.thread_time(), time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    cpu, wall = time.thread_time() - cpu, time.perf_counter() - wall
    body.reset()  # again, counting rows and recording the state (outside the timed loop)
    history = []
    for _ in range(steps):
        mujoco.mj_step(model, data)
        types = data.efc_type[: data.nefc]
        for kind, codes in ROW_KINDS.items():
            rows[kind] += int(np.isin(types, codes).sum())
        if body.walker is not None:
            history.append(kinematic_qpos(body.walker, body.physics))
    drift = None if body.walker is None else slide_drift_mm(body.walker, np.array(history))
    rates = steps / cpu, steps / wall
    return *rates, {k: v / steps for k, v in rows.items()}, int(data.ncon), drift


def drop_table(group: list[Body], steps: int, rounds: int) -> None:
    best = {b.label: (0.0, 0.0) for b in group}
    info = {}
    for _ in range(rounds):
        for body in group:
            cpu, wall, rows, ncon, drift = drop(body, steps)
            best[body.label] = (max(best[body.label][0], cpu), max(best[body.label][1], wall))
            info[body.label] = (rows, ncon, drift)
    reference, limp = best[CMU][0], best[CMU_LIMP][0]
    print(f"{'body':<38} {'nv':>3} {'geoms':>5} {'eq':>3} {'rows eq/lim/con':>16} "
          f"{'ncon':>4} {'drift mm':>8} {'steps/s cpu':>11} {'wall':>7} {'× CMU':>6} "
          f"{'× limp':>6}")  # fmt: skip
    for body in group:
        rows, ncon, drift = info[body.label]
        m = body.model
        split = "/".join(f"{rows[k]:.0f}" for k in ROW_KINDS)
        shown = "-" if drift is None else f"{drift:.3f}"
        cpu, wall = best[body.label]
        print(f"{body.label:<38} {m.nv:>3} {m.ngeom - 1:>5} {m.neq:>3} {split:>16} {ncon:>4} "
              f"{shown:>8} {cpu:>11,.0f} {wall:>7,.0f} {cpu / reference:>6.2f} "
              f"{cpu / limp:>6.2f}")  # fmt: skip


def _timers(data: mujoco.MjData) -> dict[str, float]:
    return {label: sum(data.timer[t].duration for t in timers) for label, timers in STAGES}


def profile(body: Body, steps: int) -> dict[str, float]:
    """µs per step in each stage (see the module docstring), noslip split off."""
    body.reset()
    model, data = body.model, body.data
    states = []
    for step in range(steps):
        mujoco.mj_step(model, data)
        if step % PROFILE_STRIDE == 0:
            states.append(mujoco.MjData(model))
            mujoco.mj_copyData(states[-1], model, data)
    scratch = mujoco.MjData(model)
    noslip = model.opt.noslip_iterations
    keys = [label for label, _ in STAGES] + ["step"]
    totals = {iterations: dict.fromkeys(keys, 0.0) for iterations in (noslip, 0)}
    mujoco.set_mjcb_time(lambda: 1e6 * time.thread_time())
    try:
        for state in states:
            for iterations, sums in totals.items():  # alternating: no drift between the two
                model.opt.noslip_iterations = iterations
                mujoco.mj_copyData(scratch, model, state)
                for t in range(mujoco.mjtTimer.mjNTIMER):  # timers accumulate: start at 0
                    scratch.timer[t].duration = 0.0
                    scratch.timer[t].number = 0
                mujoco.mj_step(model, scratch)
                for label, value in _timers(scratch).items():
                    sums[label] += value / len(states)
                sums["step"] += scratch.timer[_T.mjTIMER_STEP].duration / len(states)
    finally:
        mujoco.set_mjcb_time(None)
        model.opt.noslip_iterations = noslip
    with_noslip, without = totals[noslip], totals[0]
    out = {label: with_noslip[label] for label, _ in STAGES if label != "constraint solve"}
    out["solver (Newton)"] = without["constraint solve"]
    out["noslip"] = with_noslip["constraint solve"] - without["constraint solve"]
    # untimed parts (passive forces, sensors) and most of the Python timer callback's cost
    out["other"] = with_noslip["step"] - sum(with_noslip[label] for label, _ in STAGES)
    out["step"] = with_noslip["step"]
    return out


def profile_table(group: list[Body], steps: int) -> None:
    by_label = {b.label: b for b in group}
    profiles = {column: profile(by_label[label], steps) for column, label in PROFILED}
    labels = list(profiles["CMU"])
    print(f"{'µs per step':<28}" + "".join(f"{column:>9}" for column in profiles))
    for label in labels:
        print(f"{label:<28}" + "".join(f"{p[label]:>9.1f}" for p in profiles.values()))
    cmu, skel = profiles["CMU"], profiles["exact"]
    extra = {k: skel[k] - cmu[k] for k in labels if k != "step"}
    total = skel["step"] - cmu["step"]
    print(f"where SKEL exact's extra {total:.1f} µs per step over the CMU humanoid goes:")
    for label, value in sorted(extra.items(), key=lambda kv: -kv[1]):
        print(f"  {label:<28} {value:>7.1f} µs  ({100 * value / total:>5.1f} %)")


def frictionless_trunk(model: mujoco.MjModel) -> None:
    """``fast``'s contacts on ``model``: its condim-1 body geoms win over the floor."""
    trunk = (model.geom_bodyid > 0) & (model.geom_condim == FRICTIONLESS_CONDIM)
    model.geom_priority[trunk] = FRICTIONLESS_PRIORITY


def _set_option(name: str, value: float) -> Callable[[mujoco.MjModel], None]:
    return lambda model: setattr(model.opt, name, value)


#: Section 5: (label, edit of the exact walker's compiled model).
EXACT_VARIANTS: tuple[tuple[str, Callable[[mujoco.MjModel], None]], ...] = (
    ("SKEL exact, iterations 3", _set_option("iterations", 3)),
    ("SKEL exact, ls_iterations 5", _set_option("ls_iterations", 5)),
    ("SKEL exact, tolerance 1e-6", _set_option("tolerance", 1e-6)),
    ("SKEL exact, frictionless trunk/limbs", frictionless_trunk),
)


def variants_table(group: list[Body], steps: int, rounds: int) -> None:
    """The drop table of :data:`EXACT_VARIANTS` beside the CMU humanoids and ``exact``."""
    variants = []
    for label, edit in EXACT_VARIANTS:
        body = drop_body(label, skel_walker("exact"), DROP_ROOT_HEIGHT)
        edit(body.model)
        variants.append(body)
    kept = [b for b in group if b.label in (CMU, CMU_LIMP, EXACT)]
    drop_table(kept + variants, steps, rounds)


def constraint_cost_table(group: list[Body], steps: int, rounds: int) -> None:
    """Drop-test steps/s (thread CPU time, best of ``rounds``, interleaved) of the profiled
    bodies with all constraints, without contacts and without any constraint."""
    profiled = {label for _, label in PROFILED}
    bodies_ = [b for b in group if b.label in profiled]
    best = {(b.label, column): 0.0 for b in bodies_ for column, _ in CONSTRAINTS_OFF}
    for _ in range(rounds):
        for body in bodies_:
            flags = body.model.opt.disableflags
            for column, bits in CONSTRAINTS_OFF:
                body.model.opt.disableflags = flags | bits
                try:
                    rate = drop(body, steps)[0]
                finally:
                    body.model.opt.disableflags = flags
                best[body.label, column] = max(best[body.label, column], rate)
    print(f"{'steps/s cpu (× CMU)':<38}" + "".join(f"{c:>16}" for c, _ in CONSTRAINTS_OFF))
    reference = best[CMU, CONSTRAINTS_OFF[0][0]]
    for body in bodies_:
        cells = [best[body.label, column] for column, _ in CONSTRAINTS_OFF]
        print(f"{body.label:<38}" + "".join(f"{r:>9,.0f} ({r / reference:.2f})" for r in cells))


def environment_rates(steps: int, rounds: int) -> None:
    """Env steps/s (thread CPU time) of stand and track per preset, best of ``rounds``."""
    clip = read_motion(demo_walk_path())

    def env(task: str, physics: str):
        if task == "track":
            walker = SkelWalker(betas=clip.subject_betas, gender=clip.gender, physics=physics)
            return make_environment("track", walker, clip, random_state=0)
        return make_environment("stand", SkelWalker(physics=physics), random_state=0)

    envs = {(t, p): env(t, p) for t in ("stand", "track") for p in PHYSICS_PRESETS}
    best = dict.fromkeys(envs, 0.0)
    resets = {}
    for _ in range(rounds):
        for key, environment in envs.items():
            rng = np.random.default_rng(0)
            spec = environment.action_spec()
            timestep, count = environment.reset(), 0
            cpu = time.thread_time()
            for _ in range(steps):
                timestep = environment.step(rng.uniform(spec.minimum, spec.maximum))
                if timestep.last():
                    timestep, count = environment.reset(), count + 1
            best[key] = max(best[key], steps / (time.thread_time() - cpu))
            resets[key] = count
    print(f"{'task':<6} {'preset':<6} {'env steps/s cpu':>15} {'resets':>6} {'× exact':>8}")
    for (task, physics), rate in best.items():
        ratio = rate / best[(task, "exact")]
        print(f"{task:<6} {physics:<6} {rate:>15,.1f} {resets[(task, physics)]:>6} {ratio:>8.2f}")


def pose_error_table() -> None:
    clip = read_motion(demo_walk_path())
    model = load_model(None, clip.gender or "male")
    built = build_from_model(clip.subject_betas, model=model, skin=False, bones=False,
                             physics="fast")  # fmt: skip
    random = pose_error(built)
    walk = pose_error(built, clip.poses, clip.trans)
    print(
        f"fast preset, pose error against SKEL (mm; {model.gender}, the clip's β): worst "
        f"/ mean over {random.n_poses} random poses, over the {walk.n_poses} walk frames"
    )
    for name, worst in random.max_mm.items():
        if worst > 1e-3:
            print(f"  {name:<12} {worst:7.1f} {random.mean_mm[name]:6.1f}   "
                  f"{walk.max_mm[name]:7.1f} {walk.mean_mm[name]:6.1f}")  # fmt: skip
    exact = [name for name, worst in random.max_mm.items() if worst <= 1e-3]
    print(f"  exact: {', '.join(exact)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=4)
    parser.add_argument("--steps", type=int, default=3000, help="physics steps per drop")
    parser.add_argument("--env-steps", type=int, default=200, help="env steps per run")
    args = parser.parse_args()
    print(f"MuJoCo {mujoco.__version__}, load average {os.getloadavg()}")
    groups = {}
    for title, height in ((f"root at {DROP_ROOT_HEIGHT} m", DROP_ROOT_HEIGHT),
                          ("each at its own standing root height", None)):  # fmt: skip
        groups[title] = bodies(height)
        print(f"\n1. drop test, Floor arena, {args.steps} steps, {title}, best of {args.rounds}")
        drop_table(groups[title], args.steps, args.rounds)
    print(f"\n2. dm_control environments, {args.env_steps} env steps, best of {args.rounds}")
    environment_rates(args.env_steps, args.rounds)
    title = next(iter(groups))
    print(f"\n3. profile of one step (drop test, {title}, load {os.getloadavg()[0]:.2f})")
    profile_table(groups[title], args.steps)
    print(f"\n4. constraint cost, drop test, {title}, best of {args.rounds}")
    constraint_cost_table(groups[title], args.steps, args.rounds)
    print(f"\n5. settings tried on exact, drop test, {title}, best of {args.rounds}")
    variants_table(groups[title], args.steps, args.rounds)
    print("\n6. ", end="")
    pose_error_table()
    print(f"\nload average {os.getloadavg()}")


if __name__ == "__main__":
    main()
