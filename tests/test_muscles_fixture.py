"""Muscles from the tests' own OpenSim model on the SKEL body it copies (needs opensim)."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from skel2mjcf.checks.match_report import match_report
from skel2mjcf.cli.main import main
from skel2mjcf.mjcf import build_from_model
from skel2mjcf.mjcf.assemble import OFFSET_BODY_MASS
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import DOF_NAMES
from skel2mjcf.skel.source import load_model

pytest.importorskip("opensim", reason="opensim is not installed (pip install skel2mjcf[opensim])")

from muscle_fixtures import KNEE_WRAP, LEG_MUSCLES, write_muscle_osim
from osim_fixture import opensim_coordinates

from skel2mjcf.muscles import add_muscles
from skel2mjcf.muscles.build import check_muscle_source
from skel2mjcf.muscles.osim_muscles import OsimMuscleModel
from skel2mjcf.muscles.sampling import coupled_jacobian, coupling_folds, tendon_jacobian

#: Muscles whose path OpenSim and MuJoCo share (the patella's through the coupled patella).
EXACT = ("hipflex_r", "quad_r", "ham_r", "calf_r", "patten_r")
HIP, KNEE, ANKLE = DOF_NAMES.index("hip_flexion_r"), DOF_NAMES.index("knee_angle_r"), 7


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    skel = load_model(None, "male")
    reference = SkelReference(skel)
    betas = np.zeros(10)
    path = write_muscle_osim(reference, betas, tmp_path_factory.mktemp("muscles"))
    built = build_from_model(betas, skel)
    summary = add_muscles(built, path, "legs")
    return reference, betas, path, built, summary, built.compile()


def _poses(n: int, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    poses = np.zeros((n, 46))
    poses[:, HIP] = rng.uniform(-0.4, 1.2, n)
    poses[:, 4] = rng.uniform(-0.3, 0.3, n)
    poses[:, 5] = rng.uniform(-0.4, 0.4, n)
    poses[:, KNEE] = rng.uniform(0.0, 2.0, n)
    poses[:, ANKLE] = rng.uniform(-0.6, 0.4, n)
    return poses


def _compare(case, poses: np.ndarray):
    """MuJoCo and OpenSim lengths (N, M) and moment arms about hip flexion and the knee
    (N, M, 2) of the muscles EXACT, in OpenSim's coordinates (its knee flexes negatively)."""
    reference, betas, path, built, _, model = case
    source = OsimMuscleModel(path)
    data = mujoco.MjData(model)
    coords = opensim_coordinates(reference, betas, poses, np.zeros((len(poses), 3)))
    ids = [model.tendon(n).id for n in EXACT]
    dofs = [model.joint(DOF_NAMES[k]).dofadr[0] for k in (HIP, KNEE)]
    scale = built.mapping.hinge_scale[[HIP, KNEE]] * np.array([1.0, -1.0])
    out = np.zeros((4, len(poses), len(EXACT), 2))
    slides, folds = coupling_folds(model, built.mapping, poses)
    for i, qpos in enumerate(built.mapping.qpos_from_skel(poses)):
        data.qpos[:] = qpos
        mujoco.mj_fwdPosition(model, data)
        source.pose({k: v[i] for k, v in coords.items()})
        out[0, i, :, 0] = data.ten_length[ids]
        out[1, i, :, 0] = [source.length(n) for n in EXACT]
        jacobian = coupled_jacobian(tendon_jacobian(model, data), slides, folds[i])
        out[2, i] = -jacobian[np.ix_(ids, dofs)] * scale
        out[3, i] = [[source.moment_arm(n, c) for c in ("hip_flexion_r", "knee_angle_r")]
                     for n in EXACT]  # fmt: skip
    return out


def test_lengths_and_moment_arms_equal_opensims_on_its_own_body(case):
    mj_len, os_len, mj_arm, os_arm = _compare(case, _poses(12))
    # straight segments, via points and a conditional point: round-off; the knee wrap
    # cylinder: MuJoCo's and OpenSim's geodesics agree within 0.1 mm
    assert np.max(np.abs(mj_len - os_len)[..., 0]) < 1e-4
    assert np.max(np.abs(mj_arm - os_arm)) < 5e-4
    assert np.max(np.abs(os_arm[:, EXACT.index("quad_r"), 1])) > 0.03  # it does wrap


def test_the_set_the_paths_and_the_reserve_motors(case):
    _, _, path, built, summary, model = case
    assert [p.name for p in summary.parameters] == list(LEG_MUSCLES)
    assert summary.skipped == {"spine_r": "not a leg muscle"}
    assert check_muscle_source(path, "all") == len(LEG_MUSCLES) + 1
    # ham_r has three sites (p0-p2): its conditional point active at the neutral pose is
    # kept, the one inactive there dropped
    assert model.site("ham_r_p2") is not None
    with pytest.raises(KeyError):
        model.site("ham_r_p3")
    assert model.geom(f"wrap_{KNEE_WRAP}").type[0] == mujoco.mjtGeom.mjGEOM_CYLINDER
    assert model.site(f"wrap_{KNEE_WRAP}_side") is not None
    crossed = set(summary.crossed)
    assert {"hip_flexion_r", "knee_angle_r", "ankle_angle_r"} <= crossed
    motors = {model.actuator(i).name for i in range(model.nu)
              if model.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_JOINT}  # fmt: skip
    assert not motors & crossed
    assert {"lumbar_extension", "elbow_flexion_r", "knee_angle_l"} <= motors
    assert model.na == len(LEG_MUSCLES)
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    # the wrap geoms and sites add no mass; the coupled patella body a gram
    plain = build_from_model(built.betas, built.skel_model, skin=False, bones=False).compile()
    extra = model.body_subtreemass[0] - plain.body_subtreemass[0]
    assert extra == pytest.approx(OFFSET_BODY_MASS, abs=1e-9)


def test_parameters_follow_the_documented_mapping(case):
    """The compiled muscle has the fitted optimal and tendon lengths (scaled by ``k``), the
    fitted ``lmax`` and ``fpmax``, and ``F_max·cos α_0``."""
    _, _, path, _, summary, model = case
    osim = {m.name: m for m in OsimMuscleModel(path).muscles()}
    for p in summary.parameters:
        m, i = osim[p.name], model.actuator(p.name).id
        cos = np.cos(m.pennation_at_optimal)
        lo, hi = model.actuator_lengthrange[i]
        r0, r1 = model.actuator_gainprm[i, :2]
        optimal = (hi - lo) / (r1 - r0)  # what MuJoCo's muscle derives
        assert optimal == pytest.approx(p.length_scale * p.fit.optimal_length, rel=1e-9)
        assert lo - r0 * optimal == pytest.approx(p.length_scale * p.fit.tendon_length, rel=1e-9)
        assert model.actuator_gainprm[i, 2] == pytest.approx(m.max_isometric_force * cos)
        assert model.actuator_gainprm[i, [4, 5, 7, 8]] == pytest.approx(
            [0.5, p.fit.lmax, p.fit.fpmax, 1.2]
        )
        assert r0 < 1 < r1
    # on the fixture's own body the MTUs are as long as OpenSim's: no length scaling
    assert all(abs(p.length_scale - 1) < 1e-6 for p in summary.parameters[:4])


def test_static_muscle_forces_follow_opensims(case):
    """At OpenSim's own samples (one coordinate moved at a time, fibre and tendon in
    equilibrium), the compiled MuJoCo muscle's tendon force at full activation and at rest
    is within 5 % of ``F_max`` (RMS) of OpenSim's for every muscle, and no further than
    the plain mapping's (a rigid tendon at slack length, MuJoCo's default curves).
    Measured: 0.7-3.6 % with the fit, 1.0-27.4 % without."""
    _, _, path, _, summary, model = case
    source = OsimMuscleModel(path)
    f_max = {m.name: m.max_isometric_force for m in source.muscles()}
    params = {p.name: p for p in summary.parameters}
    samples = source.force_length_samples(list(params))
    for k, name in enumerate(samples.names):
        i, p = model.actuator(name).id, params[name]
        prm, lengthrange = model.actuator_gainprm[i, :9], model.actuator_lengthrange[i]
        rest = np.array([-mujoco.mju_muscleBias(x, lengthrange, 0.0, prm)
                         for x in samples.lengths[:, k] * p.length_scale])  # fmt: skip
        active = rest + np.array([-mujoco.mju_muscleGain(x, 0.0, lengthrange, 0.0, prm)
                                  for x in samples.lengths[:, k] * p.length_scale])  # fmt: skip
        error = np.concatenate([active - samples.active[:, k], rest - samples.passive[:, k]])
        assert np.sqrt(np.mean(error**2)) / f_max[name] < 0.05, name
        assert np.sqrt(np.mean(error**2)) / f_max[name] == pytest.approx(p.fit.rms_after, abs=1e-6)
        assert p.fit.rms_after <= p.fit.rms_before, name


def test_muscles_pull_their_joints_the_right_way_and_simulate_stably(case):
    _, _, _, built, _, model = case
    data = mujoco.MjData(model)
    pose = np.zeros((1, 46))
    pose[0, KNEE], pose[0, HIP] = 0.8, 0.3
    expected = {"hipflex_r": (HIP, 1.0), "quad_r": (KNEE, -1.0), "calf_r": (ANKLE, -1.0)}
    data.qpos[:] = built.mapping.qpos_from_skel(pose)[0]
    mujoco.mj_forward(model, data)
    passive = data.qfrc_actuator.copy()
    for name, (dof, sign) in expected.items():
        data.act[:] = 0.0
        data.act[model.actuator(name).actadr[0]] = 1.0
        mujoco.mj_forward(model, data)
        torque = (data.qfrc_actuator - passive)[model.joint(DOF_NAMES[dof]).dofadr[0]]
        assert sign * torque > 10.0, (name, torque)
    mujoco.mj_resetDataKeyframe(model, data, model.key("stand").id)
    rng = np.random.default_rng(0)
    muscles = [model.actuator(n).id for n in ("hipflex_r", "quad_r", "ham_r", "calf_r")]
    for step in range(250):
        if step % 25 == 0:
            data.ctrl[muscles] = rng.uniform(0, 1, len(muscles))
        mujoco.mj_step(model, data)
    assert np.all(np.isfinite(data.qpos))
    assert all(w.number == 0 for w in data.warning)


def test_the_match_report_still_passes(case):
    assert match_report(case[3], n_poses=5).passed


def test_cli_writes_a_taller_body_with_its_sites_on_its_bones(case, tmp_path):
    _, _, path, _, _, _ = case
    betas = np.zeros(10)
    betas[0] = 2.0
    np.save(tmp_path / "tall.npy", betas)
    status = main(["--betas", str(tmp_path / "tall.npy"), "--muscles", str(path),
                   "--out", str(tmp_path / "out"), "--no-report"])  # fmt: skip
    assert status == 0
    folder = tmp_path / "out" / "tall"
    record = json.loads((folder / "model.json").read_text())["muscles"]
    assert record["muscle_set"] == "legs" and len(record["muscles"]) == len(LEG_MUSCLES)
    (errors,) = record["coupled_patellae"].values()
    assert errors["patella_r_r"] < 5e-3  # rad: the hinge follows its spline
    assert all(e < 1e-4 for j, e in errors.items() if j != "patella_r_r")  # m
    model = mujoco.MjModel.from_xml_path(str(folder / "scene.xml"))
    # the knee cylinder (at OpenSim's knee centre) sits at this body's knee centre
    knee = model.body("tibia_r").pos
    assert np.linalg.norm(model.geom(f"wrap_{KNEE_WRAP}").pos - knee) < 5e-3
    small = case[3].compile()
    assert np.linalg.norm(knee - small.body("tibia_r").pos) > 0.01  # a longer femur


def test_cli_refuses_bad_muscle_files(tmp_path, capsys):
    np.save(tmp_path / "b.npy", np.zeros(10))
    bad = tmp_path / "bad.osim"
    bad.write_text("<not a model")
    for given in (str(bad), str(tmp_path / "missing.osim")):
        status = main(["--betas", str(tmp_path / "b.npy"), "--muscles", given,
                       "--out", str(tmp_path / "out")])  # fmt: skip
        assert status == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()
