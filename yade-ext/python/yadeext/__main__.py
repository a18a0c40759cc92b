"""``python -m yadeext ...`` is the ``yadeext`` command (see cli.py)."""
import sys

from .cli import main

sys.exit(main())
