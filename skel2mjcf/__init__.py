"""skel2mjcf: SKEL biomechanical body models as MuJoCo simulation assets.

``skel2mjcf.build(betas, gender)`` makes the MuJoCo model of one body shape,
``skel2mjcf.match_report(built)`` proves it poses like the numpy SKEL reference
(``skel2mjcf.SkelReference``), ``skel2mjcf.write(built, folder)`` writes its model folder,
and ``skel2mjcf.load_model`` reads SKEL model files (or the bundled synthetic stand-in).
The dm_control walker is ``skel2mjcf.dm_control.SkelWalker``.

Data flows one way through the subpackages: ``skel`` (load, forward function) -> ``mjcf``
(build) -> ``checks`` -> ``io`` (write) -> ``motion``/``convert`` -> ``tracking`` and
``dm_control`` (simulate); ``viz`` draws, ``cli`` is the command line.
"""

from skel2mjcf.api import build, write
from skel2mjcf.checks.match_report import MatchReport, match_report
from skel2mjcf.mjcf import BuiltModel
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.model import SkelModel
from skel2mjcf.skel.source import load_model
from skel2mjcf.version import __version__

__all__ = [
    "BuiltModel",
    "MatchReport",
    "SkelModel",
    "SkelReference",
    "__version__",
    "build",
    "load_model",
    "match_report",
    "write",
]  # fmt: skip
