"""Choose the body model: the user's SKEL files or, without them, the synthetic stand-in.

This is the one place that knows both sources, so that the loader (:mod:`skel2mjcf.skel.model`)
never imports the stand-in's recipe (which itself uses the reference and the loader).
"""

from __future__ import annotations

import os

from skel2mjcf.skel.model import (
    MODEL_DIR_ENV,
    SYNTHETIC_SOURCE,
    SkelModel,
    check_gender,
    load_model_file,
    model_file_candidates,
    model_from_dict,
)


def load_model(source: str | os.PathLike | None = None, gender: str = "male") -> SkelModel:
    """Load and validate a SKEL model.

    ``source`` is a ``.pkl`` file, a folder holding ``skel_<gender>.pkl``, or ``None``:
    then the folder named by the ``SKEL2MJCF_MODEL_DIR`` environment variable, and when
    that is unset the bundled synthetic stand-in (the project's own body model, not SKEL).
    """
    check_gender(gender)
    candidates = model_file_candidates(source, gender)
    if not candidates:
        from skel2mjcf.synthetic import synthetic_model_dict

        return model_from_dict(synthetic_model_dict(gender), SYNTHETIC_SOURCE, gender)
    hint = f" (set by {MODEL_DIR_ENV})" if source is None else ""
    return load_model_file(candidates, gender, hint)
