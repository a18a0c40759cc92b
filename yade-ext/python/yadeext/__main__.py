"""``python -m yadeext ...`` is the ``yadeext`` command (see cli.py)."""
import sys

from yadeext.cli import main

# guarded: Dask's worker processes are spawned and re-import the main module
if __name__ == "__main__":
    sys.exit(main())
