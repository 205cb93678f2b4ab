"""Checks of a built model: the match report against the numpy reference, the physics check."""
