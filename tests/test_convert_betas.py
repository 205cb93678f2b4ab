"""``--fit-betas``: SKEL β from a scaled OpenSim model's segment lengths (needs opensim)."""

from __future__ import annotations

import numpy as np
import pytest

from skel2mjcf.convert.betas_fit import fit_betas, model_stature, osim_lengths, skel_lengths
from skel2mjcf.convert.betas_fit import stature as skel_stature
from skel2mjcf.convert.opensim_fit import Mapping
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.source import load_model

pytest.importorskip("opensim", reason="opensim is not installed (pip install skel2mjcf[opensim])")

from osim_fixture import write_skel_legs_osim

from skel2mjcf.convert.opensim_model import OpenSimModel

#: Subjects unlike the stand-in's mean body: a long thigh on a short shank, a long forearm,
#: a long foot; and a short, broad one.
SUBJECTS = (
    np.array([1.0, -0.5, 0.8, 0.3, -0.6, 0.7, -0.9, -1.2, 1.0, -1.5]),
    np.array([-1.5, 1.0, -0.6, 0.8, 0.9, -0.4, 0.5, 1.3, -0.8, 1.2]),
)


@pytest.fixture(scope="module")
def reference() -> SkelReference:
    return SkelReference(load_model(None, "male"))


@pytest.mark.parametrize("subject", range(len(SUBJECTS)))
def test_fitted_body_has_the_models_segment_lengths_and_stature(
    tmp_path, reference, subject
) -> None:
    """The model is a SKEL body of known β (joint centres, and a ``Top.Head`` marker on top
    of its skin): the fit must give back its lengths within 1 % and its stature within 1 cm,
    from the zero start, with no knowledge of β."""
    betas = SUBJECTS[subject]
    path = write_skel_legs_osim(reference, betas, tmp_path / "body.osim", whole_body=True)
    model = OpenSimModel(path)
    mapping = Mapping.of(model)
    wanted = osim_lengths(model, mapping)
    assert {"thigh_r", "shank_r", "upper_arm_r", "forearm_r", "trunk_r"} <= set(wanted)
    fitted = fit_betas(reference, model)
    got = skel_lengths(reference, fitted[None], mapping)[0]
    for (name, length), value in zip(wanted.items(), got, strict=True):
        assert value == pytest.approx(length, rel=0.01), name
    assert model_stature(reference, model, fitted) == pytest.approx(
        skel_stature(reference, betas), abs=0.005
    )
    assert skel_stature(reference, fitted) == pytest.approx(
        skel_stature(reference, betas), abs=0.01
    )


@pytest.mark.parametrize("change", (-0.03, 0.03))
def test_measured_stature_is_met_where_the_model_has_no_head(tmp_path, reference, change) -> None:
    """A model without a head-top marker says nothing of the head's size; the subject's
    measured height 3 cm off the β body's own must then be met within 5 mm, with every
    segment length still within 3 % (the trunk gives way least: its lengths see the
    shoulders, not the head)."""
    betas = SUBJECTS[0]
    path = write_skel_legs_osim(reference, betas, tmp_path / "body.osim", whole_body=True,
                                head_marker=False)  # fmt: skip
    model = OpenSimModel(path)
    assert model_stature(reference, model, betas) is None
    mapping = Mapping.of(model)
    wanted = osim_lengths(model, mapping)
    measured = skel_stature(reference, betas) + change
    fitted = fit_betas(reference, model, stature_m=measured)
    assert skel_stature(reference, fitted) == pytest.approx(measured, abs=0.005)
    got = skel_lengths(reference, fitted[None], mapping)[0]
    for (name, length), value in zip(wanted.items(), got, strict=True):
        assert value == pytest.approx(length, rel=0.03), name
