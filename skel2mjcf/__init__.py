"""skel2mjcf: SKEL biomechanical body models as MuJoCo simulation assets.

``skel2mjcf.build(betas, gender)`` makes the MuJoCo model of one body shape,
``skel2mjcf.match_report(built)`` proves it poses like the numpy SKEL reference, and
``skel2mjcf.load_model`` reads SKEL model files (or the bundled synthetic stand-in).
"""

__version__ = "0.1.0"  # first, so modules imported below can read it

from skel2mjcf.api import build
from skel2mjcf.mjcf import BuiltModel
from skel2mjcf.model import SkelModel
from skel2mjcf.model_source import load_model
from skel2mjcf.report import MatchReport, match_report

__all__ = ["BuiltModel", "MatchReport", "SkelModel", "build", "load_model", "match_report"]
