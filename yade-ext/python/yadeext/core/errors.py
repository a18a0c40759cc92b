"""Exceptions raised by yadeext's engine."""
from yadeext import models  # noqa: F401  (first: says how to build a missing compiled module)
from yadeext._yadeext import PhysicsError  # raised by the C++ engine: NaN, energy runaway, overlap, dt too large

__all__ = ["PhysicsError"]
