"""yade: the YADE backend -- a scene description (or a staged run) run in YADE 2023.02a.

yade_runner (the caller side: YADE's capability check, the subprocess; and the YADE side that builds
the scene), yade_staged (the YADE side of a staged run). The YADE side runs under Debian's python3
with YADE's module path: it imports YADE's own ``yade`` module by absolute import, which this package
(``yadeext.yade``) never shadows, and it never loads the compiled engine.

May import: yadeext.description, the foundation (yadeext.util, yadeext.models, yadeext._version)
and the standard library. Nothing from core, lab, calibration, equipment or loop.
"""
