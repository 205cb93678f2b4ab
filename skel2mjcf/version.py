"""The skel2mjcf version: one home, read by the package, its model folders and setuptools."""

__version__ = "0.1.0"
