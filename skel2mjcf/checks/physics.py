"""Physics check: the coupled slides stay on their exact values while the body falls.

The spine and scapula slides follow the hinge angles only through soft equality
constraints. This check drops the standing model (``stand`` keyframe) onto a floor with its
actuators disabled and steps it for a few seconds, comparing every step each slide with its
exact value from the hinge angles (the mapping's offset formulas); it also watches for
NaNs and MuJoCo's solver warnings (``data.warning``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import mujoco
import numpy as np

from skel2mjcf.mjcf.scene import FLOOR_NAME

#: The slides must stay within this distance (m) of their exact values.
DRIFT_TARGET = 1e-3


@dataclass(frozen=True)
class DriftCheck:
    """Result of :func:`falling_drift_check`; distances in metres, times in seconds.

    ``max_drift_m`` is the worst |slide - exact value| over all coupled slides and steps,
    ``worst_slide`` the slide where it happened; ``warnings`` MuJoCo's warning counters
    that fired (name -> count); ``final_root_height_m`` the root's height at the end.
    """

    seconds: float
    steps: int
    max_drift_m: float
    worst_slide: str
    nan: bool
    warnings: dict[str, int]
    final_root_height_m: float
    target_m: float = DRIFT_TARGET

    @property
    def passed(self) -> bool:
        return not self.nan and not self.warnings and self.max_drift_m <= self.target_m

    def to_dict(self) -> dict:
        out = asdict(self)
        out["passed"] = self.passed
        return out

    def format_line(self) -> str:
        status = "ok" if self.passed else "FAILED"
        warn = ", ".join(f"{k}={v}" for k, v in self.warnings.items()) or "none"
        drift = (
            f"max coupled-slide drift {self.max_drift_m:.3e} m ({self.worst_slide}; target "
            f"{self.target_m:.0e} m)"
            if self.worst_slide
            else "no coupled slides"
        )
        return (
            f"physics check ({self.seconds:g} s fall, actuators off): {drift}, "
            f"NaN: {'yes' if self.nan else 'no'}, solver warnings: {warn} -> {status}"
        )


def scene_model(spec: mujoco.MjSpec) -> mujoco.MjModel:
    """Compile ``spec`` with a floor plane at z = 0 added (the spec is not modified)."""
    scene = spec.copy()
    scene.worldbody.add_geom(
        name=FLOOR_NAME, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 0.05]
    )
    return scene.compile()


def falling_drift_check(built, seconds: float = 5.0) -> DriftCheck:
    """Drop ``built`` (a BuiltModel) from its ``stand`` keyframe for ``seconds``, actuators off.

    Returns the worst coupled-slide drift (metres) from the exact values computed from the
    hinge angles through ``built.mapping``, plus NaN and solver-warning flags.
    """
    model = scene_model(built.spec)
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_ACTUATION
    data = mujoco.MjData(model)
    key = next((k for k in range(model.nkey) if model.key(k).name == "stand"), None)
    if key is None:
        mujoco.mj_resetData(model, data)
    else:
        mujoco.mj_resetDataKeyframe(model, data, key)
    mapping = built.mapping
    slides, adr = mapping.slides, np.asarray(mapping.slide_adr, dtype=int)
    steps = round(seconds / model.opt.timestep)
    history = np.empty((steps, model.nq))
    nan = False
    for step in range(steps):
        mujoco.mj_step(model, data)
        history[step] = data.qpos
        if not np.all(np.isfinite(data.qpos)):
            nan, history = True, history[:step]
            break
    worst, worst_slide = 0.0, ""
    if slides and len(history):
        poses, _ = mapping.skel_from_qpos(history)
        exact = np.stack([s.exact(poses) for s in slides], axis=1)
        drift = np.abs(history[:, adr] - exact).max(axis=0)
        worst, worst_slide = float(drift.max()), slides[int(np.argmax(drift))].name
    warnings = {
        mujoco.mjtWarning(w).name: int(data.warning[w].number)
        for w in range(mujoco.mjtWarning.mjNWARNING)
        if data.warning[w].number > 0
    }
    root_z = float(data.xpos[1, 2]) if model.nbody > 1 else 0.0
    return DriftCheck(float(seconds), steps, worst, worst_slide, nan, warnings, root_z)
