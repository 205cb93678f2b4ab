"""Props in the tracking scene (:func:`skel2mjcf.tracking.tracker.scene_model`): static
boxes where the clip says, that carry the body standing or sitting on them; ``track
--props`` and the ``props`` and ``activity_phases`` of ``report.json``."""

from __future__ import annotations

import functools
import json

import mujoco
import numpy as np
import pytest
from activity_fixtures import box_drop, sit_to_stand
from tracking_fixtures import walk_body

from skel2mjcf.cli.main import main
from skel2mjcf.convert.postprocess import foot_heights
from skel2mjcf.convert.props import find_props
from skel2mjcf.mjcf.kinematic_tree import SKEL_TO_MUJOCO
from skel2mjcf.mjcf.scene import lowest_collision_z
from skel2mjcf.motion import MotionClip, write_skel_motion
from skel2mjcf.motion.clip import Prop
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.tracking.tracker import scene_model

#: Passive physics time of the support checks, s.
SETTLE_S = 0.2


@functools.cache
def _with_props(activity: str) -> MotionClip:
    """The box drop or the sit-to-stand (on the walk body, β = 0) with the props found."""
    reference = SkelReference(walk_body().skel_model)
    clip = {"drop": box_drop, "sit": sit_to_stand}[activity](reference)
    found = find_props(clip, reference.model, foot_heights(clip, reference.model))
    return clip.replace(props=tuple(f.prop for f in found))


#: The corners of a box (8, 3), in half-sizes.
CORNERS = np.array(np.meshgrid(*[[-1.0, 1.0]] * 3, indexing="ij")).reshape(3, -1).T


def test_the_scene_has_each_prop_where_the_clip_says() -> None:
    """Each prop is a static box of the world body, named by its index and kind, whose
    corners are the prop's (SKEL world) in MuJoCo's Z-up world to 1e-9 m, and which collides
    with the body's geoms."""
    turn = np.deg2rad(30.0)
    props = (Prop("box", [0.2, 0.15, 0.5], [0.3, 0.15, 0.2],
                  [np.cos(turn / 2), 0.0, np.sin(turn / 2), 0.0]),
             Prop("seat", [0.0, 0.22, -0.4], [0.2, 0.22, 0.15], [1.0, 0.0, 0.0, 0.0]))  # fmt: skip
    model, floor = scene_model(walk_body(), props=props)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    foot = model.geom(model.body("calcn_r").geomadr[0])
    for k, prop in enumerate(props):
        geom = model.geom(f"prop_{k}_{prop.kind}")
        assert geom.bodyid[0] == 0 and geom.type[0] == mujoco.mjtGeom.mjGEOM_BOX
        rotation = data.geom_xmat[geom.id].reshape(3, 3)
        got = data.geom_xpos[geom.id] + (CORNERS * geom.size) @ rotation.T
        want = (prop.center + (CORNERS * prop.half_sizes) @ prop.rotation.T) @ SKEL_TO_MUJOCO.T
        assert np.linalg.norm(got[:, None] - want[None], axis=-1).min(axis=0).max() < 1e-9
        assert (geom.contype & foot.conaffinity) or (foot.contype & geom.conaffinity)
    assert model.geom(floor).name == "floor"
    plain, _ = scene_model(walk_body())
    assert model.ngeom == plain.ngeom + len(props)


def _settle(clip: MotionClip, props: tuple[Prop, ...]) -> tuple[float, float]:
    """The walk body put in ``clip``'s first frame in a scene with ``props`` and left to
    passive physics (no motor) for ``SETTLE_S``: how far its pelvis dropped and its lowest
    collision point then, m (MuJoCo world)."""
    body = walk_body()
    model, _ = scene_model(body, props=props)
    data = mujoco.MjData(model)
    data.qpos[:] = body.mapping.qpos_from_skel(clip.poses[:1], clip.trans[:1])[0]
    start = data.qpos[2]
    for _ in range(round(SETTLE_S / model.opt.timestep)):
        mujoco.mj_step(model, data)
    return start - data.qpos[2], lowest_collision_z(model, data.qpos)


@pytest.mark.parametrize("activity", ["drop", "sit"])
def test_the_body_stands_and_sits_on_its_props(activity) -> None:
    """On the box its drop starts on, the limp body's lowest point stays within 1 cm of the
    box's top, and on the chair of its sit-to-stand its pelvis sinks less than 2 cm; without
    them, both fall freely (the pelvis more than 15 cm in ``SETTLE_S``)."""
    clip = _with_props(activity)
    [prop] = clip.props
    dropped, lowest = _settle(clip, clip.props)
    if activity == "drop":
        assert lowest == pytest.approx(prop.top, abs=0.01)
    else:
        assert dropped < 0.02
    fell, _ = _settle(clip, ())
    assert fell > 0.15


def test_track_puts_the_clip_props_in_its_scene_and_report(tmp_path) -> None:
    """``track`` (residual mode, 0.1 s) of a sit-to-stand converted with its chair reports
    the chair under ``props`` and every followed frame seated; ``--props none`` tracks on
    the floor alone, where the same frames stand on the feet."""
    clip = _with_props("sit")
    path = write_skel_motion(clip, tmp_path / "sit.npz")
    reports = {}
    for option in ("auto", "none"):
        out = tmp_path / option
        argv = ["track", str(path), "--residual", "--duration", "0.1", "--props", option,
                "--out", str(out)]  # fmt: skip
        assert main(argv) == 0
        reports[option] = json.loads((out / "sit" / "residual" / "report.json").read_text())
    auto, none = reports["auto"], reports["none"]
    assert [p["kind"] for p in auto["props"]] == ["seat"]
    assert auto["props"][0]["top_m"] == pytest.approx(clip.props[0].top)
    assert auto["activity_phases"]["phase"] == ["seated"] * 11
    assert auto["activity_phases"]["seconds"] == {"seated": 0.11}
    assert none["props"] == [] and set(none["activity_phases"]["phase"]) == {"contact"}
