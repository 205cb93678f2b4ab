"""Motions in from OpenSim: ``skel2mjcf convert`` and the on-the-fly conversion of ``track``.

:func:`~skel2mjcf.convert.pipeline.convert_motion` reads a coordinate file
(:mod:`skel2mjcf.motion.opensim_table`), filters it (:mod:`.postprocess`), runs the
OpenSim model's forward kinematics (:mod:`.opensim_model`), maps OpenSim ground into
SKEL's world (:mod:`.frames`), fits SKEL's poses (:mod:`.opensim_fit`, :mod:`.fit`,
:mod:`.solver`; scapula from :mod:`.rhythm`, β from :mod:`.betas_fit`) and puts the feet
on the floor.
"""
