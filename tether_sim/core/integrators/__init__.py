"""Compiled integrators of the core: Taylor series (Eq. 1), the extended model, DOP853."""
