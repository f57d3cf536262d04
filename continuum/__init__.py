"""Continuum twin: 2D isotropic elasticity with scikit-fem."""
