"""taichi-mps: weakly-compressible MPS for sand, water and granular-fluid flows."""
__version__ = "0.1.0"
