"""Slide joints that reproduce SKEL's spine and scapula translations, and their couplings.

SKEL moves the spine joints (constant curvature) and the scapulae (on an ellipsoid) by an
offset in the parent's frame that depends on the joint's own angles (skel2mjcf/SKEL_MATH.md §4.5);
the offset formulas come from :mod:`skel2mjcf.skel.forward`. MuJoCo represents each offset
component as a slide joint on the ``<joint>_offset`` body whose value is a function of one
*driver* ``s = Σ c_k·q_k`` of SKEL angles:

- spine joint (bending b, extension e): x = fx(b), y = fy(b) + gy(e), z = gz(e), so four
  slides x, y_bending, y_extension, z, each driven by one angle;
- scapula (abduction ab, elevation el): z = fz(ab), y = fy(el), and the product term
  x ∝ cos(el ± π/4)·cos(ab) = F(el + ab) + F(el - ab) (from ``cos u·cos v =
  (cos(u+v) + cos(u-v))/2``), with ``F(s) = x(ab=s/2, el=s/2)``: two x slides driven by
  ``el + ab`` and ``el - ab``.

In simulation a quartic ``slide = c1·x + ... + c4·x⁴`` (``c0 = 0``: every slide is 0 at the
rest pose, where all ``qpos0`` are 0) holds each slide: a ``<equality joint>`` when the
driver is one hinge (``x`` = the hinge's MuJoCo angle), else an ``<equality tendon>``
between a one-joint tendon on the slide and a fixed tendon whose length is the driver.
Kinematic posing does not use the quartic: :meth:`CoupledSlide.exact` gives the exact value.

The ``fast`` physics preset has no slides: :func:`add_hinge_anchors` moves the anchor of each
hinge of a translating joint off the joint centre instead, so that rotating about those
anchors moves the joint centre as close as a rigid rotation can to where the slides would
put it (a least-squares fit over the joint's DOF ranges, :func:`fit_hinge_anchors`). The
body orientations stay exact; the positions do not (the spine's translation does not turn
with its twist, a rotation about an anchor does).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from skel2mjcf.mjcf.kinematic_tree import KinematicTree, offset_body_name
from skel2mjcf.skel.forward import scapula_offset, spine_offset
from skel2mjcf.skel.skeleton import (
    DOF_NAMES,
    DOF_RANGES,
    JOINT_DOFS,
    JOINT_NAMES,
    SCAPULA_JOINTS,
    SPINE_JOINTS,
)

_AXES = np.eye(3)
#: Fraction of a driver's range added on each side when fitting its quartic.
FIT_MARGIN = 0.05
_FIT_NODES = 801
_CHECK_POINTS = 2001
#: Grid points per DOF (over its range) on which :func:`fit_hinge_anchors` fits and checks.
_ANCHOR_GRID = 9


@dataclass(frozen=True)
class CoupledSlide:
    """One slide joint of a translating SKEL joint, as a function of a driver of SKEL angles.

    ``axis`` is the slide direction in the parent's (= SKEL world rest) frame; ``driver``
    pairs (DOF index, coefficient): ``s = Σ c·q`` in SKEL radians; ``offset(s)`` the slide
    value in metres (exact, from the reference formulas, 0 at ``s = 0``).
    """

    name: str
    joint: int
    axis: np.ndarray
    driver: tuple[tuple[int, float], ...]
    offset: Callable[[np.ndarray], np.ndarray]

    def driver_value(self, poses: np.ndarray) -> np.ndarray:
        """The driver ``s`` for SKEL poses (..., 46) in radians."""
        poses = np.asarray(poses, dtype=float)
        return sum(c * poses[..., dof] for dof, c in self.driver)

    def exact(self, poses: np.ndarray) -> np.ndarray:
        """Exact slide value (metres) for SKEL poses (..., 46)."""
        return self.offset(self.driver_value(poses))

    def driver_range(self) -> tuple[float, float]:
        """Range of the driver over the DOF ranges (interval sum), SKEL radians."""
        lo = sum(min(c * DOF_RANGES[d, 0], c * DOF_RANGES[d, 1]) for d, c in self.driver)
        hi = sum(max(c * DOF_RANGES[d, 0], c * DOF_RANGES[d, 1]) for d, c in self.driver)
        return float(lo), float(hi)


@dataclass(frozen=True)
class CouplingFit:
    """The quartic of one coupled slide and its worst error over the driver's range.

    ``variable_scale`` converts the driver ``s`` (SKEL radians) into the polynomial's
    variable: the hinge's MuJoCo angle for a joint equality, 1 for a tendon equality.
    """

    slide: CoupledSlide
    polycoef: np.ndarray  # (5,), c0 = 0
    variable_scale: float
    max_error: float  # metres, over the driver's range
    fit_range: tuple[float, float]  # driver range incl. margin, SKEL radians

    def evaluate(self, s: np.ndarray) -> np.ndarray:
        """The quartic's slide value (metres) at driver values ``s`` (SKEL radians)."""
        x = np.asarray(s, dtype=float) * self.variable_scale
        return np.polynomial.polynomial.polyval(x, self.polycoef)


def spine_slides(joint: int, arc_length: float) -> list[CoupledSlide]:
    """The four slides of spine joint ``joint`` (11, 12 or 13) with arc length ``l`` (m)."""
    bend, ext = JOINT_DOFS[joint][0], JOINT_DOFS[joint][1]
    base = offset_body_name(joint)

    def component(axis: int, by_bending: bool) -> Callable[[np.ndarray], np.ndarray]:
        def offset(s: np.ndarray) -> np.ndarray:
            zero = np.zeros_like(s)
            pair = (s, zero) if by_bending else (zero, s)
            return spine_offset(pair[0], pair[1], arc_length)[..., axis]

        return offset

    return [
        CoupledSlide(f"{base}_x", joint, _AXES[0], ((bend, 1.0),), component(0, True)),
        CoupledSlide(f"{base}_y_bending", joint, _AXES[1], ((bend, 1.0),), component(1, True)),
        CoupledSlide(f"{base}_y_extension", joint, _AXES[1], ((ext, 1.0),), component(1, False)),
        CoupledSlide(f"{base}_z", joint, _AXES[2], ((ext, 1.0),), component(2, False)),
    ]


def scapula_slides(joint: int, width: float, height: float) -> list[CoupledSlide]:
    """The four slides of scapula joint ``joint`` (14 right, 19 left); ``w, h`` in metres."""
    side = "r" if JOINT_NAMES[joint].endswith("_r") else "l"
    abd, elev = JOINT_DOFS[joint][0], JOINT_DOFS[joint][1]
    base = offset_body_name(joint)

    def offset_at(abduction: np.ndarray, elevation: np.ndarray, axis: int) -> np.ndarray:
        return scapula_offset(side, abduction, elevation, width, height)[..., axis]

    def z_of_abduction(s: np.ndarray) -> np.ndarray:
        return offset_at(s, np.zeros_like(s), 2)

    def y_of_elevation(s: np.ndarray) -> np.ndarray:
        return offset_at(np.zeros_like(s), s, 1)

    def x_half(s: np.ndarray) -> np.ndarray:
        # F(s) = x(ab = s/2, el = s/2), so that x(ab, el) = F(el + ab) + F(el - ab).
        return offset_at(s / 2, s / 2, 0)

    return [
        CoupledSlide(f"{base}_x_sum", joint, _AXES[0], ((elev, 1.0), (abd, 1.0)), x_half),
        CoupledSlide(f"{base}_x_difference", joint, _AXES[0], ((elev, 1.0), (abd, -1.0)), x_half),
        CoupledSlide(f"{base}_y", joint, _AXES[1], ((elev, 1.0),), y_of_elevation),
        CoupledSlide(f"{base}_z", joint, _AXES[2], ((abd, 1.0),), z_of_abduction),
    ]


def coupled_slides(arc_lengths: np.ndarray, scapula_dims: np.ndarray) -> list[CoupledSlide]:
    """All 20 coupled slides for one β, grouped by joint (spine joints, then scapulae).

    ``arc_lengths`` (3,) for joints 11, 12, 13 and ``scapula_dims`` (2,) = (w, h), metres,
    from :class:`skel2mjcf.skel.forward.SkelReference`.
    """
    slides: list[CoupledSlide] = []
    for joint, length in zip(SPINE_JOINTS, np.asarray(arc_lengths, dtype=float), strict=True):
        slides += spine_slides(joint, float(length))
    width, height = (float(v) for v in scapula_dims)
    for joint in SCAPULA_JOINTS:
        slides += scapula_slides(joint, width, height)
    return slides


def fit_quartic(slide: CoupledSlide, variable_scale: float) -> CouplingFit:
    """Least-squares quartic with ``c0 = 0`` on Chebyshev nodes over the driver's range
    widened by :data:`FIT_MARGIN` on each side; error checked on a dense grid of the range.
    """
    lo, hi = slide.driver_range()
    margin = FIT_MARGIN * (hi - lo)
    fit_lo, fit_hi = lo - margin, hi + margin
    nodes = np.cos(np.pi * (np.arange(_FIT_NODES) + 0.5) / _FIT_NODES)
    s = 0.5 * (fit_lo + fit_hi) + 0.5 * (fit_hi - fit_lo) * nodes
    x = s * variable_scale
    basis = np.stack([x**k for k in range(1, 5)], axis=-1)
    coef, *_ = np.linalg.lstsq(basis, slide.offset(s), rcond=None)
    polycoef = np.concatenate([[0.0], coef])
    fit = CouplingFit(slide, polycoef, variable_scale, 0.0, (fit_lo, fit_hi))
    check = np.linspace(lo, hi, _CHECK_POINTS)
    error = float(np.max(np.abs(fit.evaluate(check) - slide.offset(check))))
    return CouplingFit(slide, polycoef, variable_scale, error, (fit_lo, fit_hi))


def driver_tendon_name(slide: CoupledSlide) -> str:
    """Name of the fixed tendon whose length is the slide's driver (multi-DOF drivers)."""
    return f"{slide.name}_driver"


def slide_tendon_name(slide: CoupledSlide) -> str:
    """Name of the one-joint tendon on the slide itself (for a tendon equality)."""
    return f"{slide.name}_length"


def add_couplings(
    spec: mujoco.MjSpec,
    tree: KinematicTree,
    slides: list[CoupledSlide],
    *,
    slide_class: mujoco.MjsDefault | None = None,
    equality_class: mujoco.MjsDefault | None = None,
) -> list[CouplingFit]:
    """Add each slide to its ``<joint>_offset`` body (before the SKEL body's hinges, in the
    parent frame) and the equality (and tendons) that hold it; returns the quartic fits.

    A tendon's length is ``Σ coef·qpos``; with ``qpos = q·|a|`` for a hinge the coefficient
    ``c/|a|`` makes the tendon length the driver in SKEL radians.
    """
    fits: list[CouplingFit] = []
    for slide in slides:
        tree.offset_bodies[slide.joint].add_joint(
            default=slide_class,
            name=slide.name,
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=slide.axis,
        )
        if len(slide.driver) == 1:
            dof, c = slide.driver[0]
            fit = fit_quartic(slide, float(tree.hinge_scale[dof] / c))
            equality = spec.add_equality(
                default=equality_class,
                name=f"{slide.name}_coupling",
                type=mujoco.mjtEq.mjEQ_JOINT,
                name1=slide.name,
                name2=DOF_NAMES[dof],
            )
        else:
            fit = fit_quartic(slide, 1.0)
            own = spec.add_tendon(name=slide_tendon_name(slide))
            own.wrap_joint(slide.name, 1.0)
            driver = spec.add_tendon(name=driver_tendon_name(slide))
            for dof, c in slide.driver:
                driver.wrap_joint(DOF_NAMES[dof], c / float(tree.hinge_scale[dof]))
            equality = spec.add_equality(
                default=equality_class,
                name=f"{slide.name}_coupling",
                type=mujoco.mjtEq.mjEQ_TENDON,
                name1=own.name,
                name2=driver.name,
            )
        equality.data[:5] = fit.polycoef
        fits.append(fit)
    return fits


@dataclass(frozen=True)
class AnchorFit:
    """Hinge anchors standing in for the slides of one translating joint (``fast`` preset).

    ``hinges``: the joint's hinge names in MuJoCo order (reverse DOF order); ``anchors``
    (n, 3): each hinge's ``pos`` in the body frame (metres; the parent's axes at rest);
    ``max_error_m`` / ``rms_error_m``: distance between the joint centre placed by the
    anchored hinges and by the exact slides, worst and root mean square over the grid of
    the joint's DOF ranges (this joint alone: errors of joints above it add up below it).
    """

    joint: int
    hinges: tuple[str, ...]
    anchors: np.ndarray
    max_error_m: float
    rms_error_m: float


def fit_hinge_anchors(
    joint: int, slides: list[CoupledSlide], hinge_axes: np.ndarray, hinge_scale: np.ndarray
) -> AnchorFit:
    """Least-squares anchors of joint ``joint``'s hinges for its ``slides``.

    ``hinge_axes`` (46, 3) are the unit hinge axes (body frame = SKEL world at rest) and
    ``hinge_scale`` (46,) the SKEL-to-MuJoCo angle factors. MuJoCo turns a body with hinges
    j1..jn about their anchors p_k, which moves its origin by
    ``Σ_k R(j1)···R(j(k-1))·(I - R(jk))·p_k`` in the parent frame: linear in the anchors,
    fitted to the slides' exact offset ``Σ slide·axis`` on a grid of the joint's DOFs.
    """
    dofs = list(reversed(JOINT_DOFS[joint]))  # MuJoCo order
    grids = np.meshgrid(*(np.linspace(*DOF_RANGES[d], _ANCHOR_GRID) for d in dofs))
    poses = np.zeros((grids[0].size, len(DOF_NAMES)))
    for dof, grid in zip(dofs, grids, strict=True):
        poses[:, dof] = grid.ravel()
    offset = sum(np.outer(s.exact(poses), s.axis) for s in slides if s.joint == joint)
    columns, turned = [], np.eye(3)
    for dof in dofs:
        angle = poses[:, dof, None] * hinge_scale[dof]
        rotation = Rotation.from_rotvec(angle * hinge_axes[dof]).as_matrix()
        columns.append(turned @ (np.eye(3) - rotation))
        turned = turned @ rotation
    design = np.concatenate(columns, axis=2)  # (samples, 3, 3n)
    anchors, *_ = np.linalg.lstsq(design.reshape(-1, design.shape[2]), offset.ravel(), rcond=None)
    error = np.linalg.norm(offset - design @ anchors, axis=1)
    return AnchorFit(
        joint, tuple(DOF_NAMES[d] for d in dofs), anchors.reshape(len(dofs), 3),
        float(error.max()), float(np.sqrt(np.mean(error**2))),
    )  # fmt: skip


def add_hinge_anchors(
    spec: mujoco.MjSpec, tree: KinematicTree, slides: list[CoupledSlide]
) -> list[AnchorFit]:
    """Set the anchors (``pos``) of the hinges of every joint that ``slides`` translate, in
    place of the slides (``fast`` preset; no slide, tendon or equality is added)."""
    axes = np.zeros((len(DOF_NAMES), 3))
    for dof in tree.hinge_dofs:
        axes[dof] = spec.joint(DOF_NAMES[dof]).axis
    fits = []
    for joint in dict.fromkeys(s.joint for s in slides):
        fit = fit_hinge_anchors(joint, slides, axes, tree.hinge_scale)
        for name, anchor in zip(fit.hinges, fit.anchors, strict=True):
            spec.joint(name).pos = anchor
        fits.append(fit)
    return fits
