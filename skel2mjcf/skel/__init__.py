"""The SKEL body model: its joint table, its model files and the numpy forward function
(the project's reference for correctness)."""
