"""Where the feet stand: contact phases of a clip, from each foot's lowest skin point.

Input everywhere is a lowest-foot-point record ``feet`` (N, 2, 3): per frame, the lowest
skin point of the right and the left foot (SKEL world, m), as
:func:`skel2mjcf.convert.postprocess.foot_heights` gives it.

* A **contact** (:class:`Contact`) is a foot that is *loaded and still*: a run of at least
  ``MIN_STEP_S`` in which the foot is within ``STEP_BAND`` of the lowest foot point within
  ``BAND_WINDOW_S`` (so it does not move up or down by more than that) and, at some time in
  the run, the lower of the two feet (it carries the body; a swinging foot dipping low
  while the other one stands falls out, and so does a flight phase, in which no foot stays
  down). Its lowest point is where the foot stood. Whatever the activity: a step of a walk,
  a foot standing through a squat or a balance task, or standing on a box.
  Where no foot stays down that long (a sprint), the floor goes through the feet's brief
  touches instead, runs of at least ``BRIEF_STEP_S`` (:func:`~.postprocess.fit_floor`).
* A contact may be on something that is not the floor (a drop-jump box, a step): a
  **prop** (:func:`on_props`) stands more than ``PROP_HEIGHT`` above the lowest contact
  within ``PROP_WINDOW_S`` of it. No IK drift comes near that in so short a time (Hamner's
  RRA running trial, which sinks about 2 cm a step, sinks 5 cm in a second), and a box or a
  stair step is higher.
* Contacts of the two feet that share most of their time (more than ``SAME_STANCE`` of the
  shorter one) are one **stance** (:func:`stances`): both feet standing through a squat,
  or landing together from a jump. Only separate stances say how the floor drifts over
  time; the two feet of one stance differ only by the left-right error of the data.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import minimum_filter1d

#: Height band above the lowest foot point within ``BAND_WINDOW_S`` in which a foot
#: counts as down, m.
STEP_BAND = 0.03
#: Window for that lowest point, s: local, so that a clip drifting up or down keeps its
#: steps (at least one foot stands in any half second of walking or running).
BAND_WINDOW_S = 0.5
#: Shortest stay of a foot in the band that counts as a contact, s.
MIN_STEP_S = 0.1
#: Shortest stay that counts where no foot stays ``MIN_STEP_S``, s: a sprinter's foot is on
#: the ground for about 0.1 s, and after the converter's 6 Hz low-pass its lowest point is
#: within ``STEP_BAND`` of where it stood for 0.04-0.06 s (a 9 m/s sprint at 250 Hz).
BRIEF_STEP_S = 0.03
#: Height above the lowest nearby contact from which a contact is on a prop, m.
PROP_HEIGHT = 0.1
#: How near in time (between the two contacts' frames) that lowest contact is, s.
PROP_WINDOW_S = 1.0
#: Share of the shorter of two contacts that they must overlap to be one stance.
SAME_STANCE = 0.5


@dataclass(frozen=True)
class Contact:
    """One foot (0 right, 1 left) loaded and still over frames ``[start, stop)``; its
    lowest point is at frame ``lowest``, ``height`` m (SKEL world Y)."""

    foot: int
    start: int
    stop: int
    lowest: int
    height: float

    def cut(self, n_frames: int) -> tuple[int, ...]:
        """Frames from the lowest point to each end of the clip the contact is cut by
        (none for a whole one)."""
        return tuple(
            [self.lowest] * (self.start == 0)
            + [n_frames - 1 - self.lowest] * (self.stop == n_frames)
        )

    def gap(self, other: Contact) -> int:
        """Frames between the two contacts (0 when they overlap)."""
        return max(0, max(self.start, other.start) - min(self.stop, other.stop))

    def overlap(self, other: Contact) -> int:
        """Frames the two contacts share."""
        return max(0, min(self.stop, other.stop) - max(self.start, other.start))


def foot_contacts(feet: np.ndarray, fps: float, min_seconds: float = MIN_STEP_S) -> list[Contact]:
    """Every contact of both feet (see module doc) that lasts ``min_seconds`` or more, right
    foot first, in time order."""
    window = max(1, round(BAND_WINDOW_S * fps))
    band = minimum_filter1d(feet[..., 1].min(axis=1), window, mode="nearest") + STEP_BAND
    shortest = max(2, round(min_seconds * fps))
    found = []
    for f in range(2):
        height = feet[:, f, 1]
        down = height < band
        breaks = np.flatnonzero(np.diff(down.astype(int)) != 0) + 1
        for run in np.split(np.arange(len(height)), breaks):
            if not down[run[0]] or len(run) < shortest:
                continue
            if np.all(height[run] > feet[run, 1 - f, 1]):
                continue  # never the lower foot: swinging past while the other one stands
            lowest = int(run[np.argmin(height[run])])
            found.append(Contact(f, int(run[0]), int(run[-1]) + 1, lowest, float(height[lowest])))
    return found


def on_props(found: list[Contact], fps: float) -> list[bool]:
    """For each contact, whether it stands on a prop (see module doc)."""
    window = PROP_WINDOW_S * fps
    out = []
    for contact in found:
        near = [c.height for c in found if c.gap(contact) <= window]
        out.append(contact.height > min(near) + PROP_HEIGHT)
    return out


def stances(found: list[Contact]) -> list[list[Contact]]:
    """``found`` grouped into stances (see module doc), each group and the groups in the
    order of ``found``."""
    group = list(range(len(found)))

    def root(k: int) -> int:
        while group[k] != k:
            k = group[k]
        return k

    for i, a in enumerate(found):
        for j in range(i):
            if _same_stance(a, found[j]):
                group[root(i)] = root(j)
    roots = [root(k) for k in range(len(found))]
    return [
        [c for c, r in zip(found, roots, strict=True) if r == top] for top in dict.fromkeys(roots)
    ]


def _same_stance(a: Contact, b: Contact) -> bool:
    return a.overlap(b) > SAME_STANCE * min(a.stop - a.start, b.stop - b.start)
