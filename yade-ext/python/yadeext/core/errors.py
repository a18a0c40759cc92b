"""Exceptions raised by yadeext."""
try:
    from yadeext._yadeext import PhysicsError  # raised by the C++ engine: NaN, energy runaway, overlap, dt too large
except ImportError as exc:  # pragma: no cover - the build step makes the module
    raise ImportError(
        "yadeext's compiled module _yadeext is missing: run the set-up command in README.md "
        "(tools/setup.sh) to build it") from exc

__all__ = ["PhysicsError"]
