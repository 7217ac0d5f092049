"""Bounds of the model's exports, importable without Pinocchio (the command line's ranges)."""

from __future__ import annotations

#: Largest MuJoCo time step (s) :func:`~stewart_dyn.model.mjcf.mjcf_string` writes.
MAX_TIMESTEP = 1.0
