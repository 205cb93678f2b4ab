"""The ``skel2mjcf`` command line: one module per command, their shared options, batches."""
