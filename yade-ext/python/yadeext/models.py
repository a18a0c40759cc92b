"""The model families of the engine, read from its compiled registry (yade-ext/include/yadeext/registry.hpp).

Every Python table of model names -- the Scene's arguments, the scene description's fields, the test
files' settings, the damping-ratio table of the time step -- is built from these, so the C++ list is
the only spelling of a model list (docs/adding_a_contact_model.md)::

    from yadeext import models
    models.ROLLING.names                 # ('none', 'A', 'C', 'yade'), in enum order
    models.ROLLING.value("C")            # 2, what the kernels switch on
    models.ROLLING.parameters("C")       # ('rolling_friction', 'rolling_damping'): PairSpec fields it reads
    models.ADHESION.with_parameter("adhesive_distance")   # ('constant', 'linear')
"""
from dataclasses import dataclass

try:
    from yadeext import _yadeext
except ImportError as exc:  # pragma: no cover - the build step makes the module
    raise ImportError("yadeext's compiled module _yadeext is missing: run the set-up command in README.md "
                      "(tools/setup.sh) to build it") from exc

__all__ = ["Model", "Family", "ROLLING", "ADHESION", "JKR_BREAK", "DAMPING", "TANGENTIAL", "INTEGRATOR", "FAMILIES",
           "damping_factor"]


@dataclass(frozen=True)
class Model:
    """One registered sub-model: its name, enum value, the PairSpec/AdhesionParams fields it reads."""
    name: str
    value: int
    parameters: tuple
    summary: str
    clips_attraction: bool = None   # damping models only
    yade_style: bool = None         # damping models only


class Family:
    """The registered models of one family, in enum order."""

    def __init__(self, key, label, entries):
        self.key = key          # the registry's name of the family ("rolling", ...)
        self.label = label      # how errors name the choice ("rolling_model", ...)
        self.models = tuple(Model(e["name"], int(e["value"]), tuple(e["parameters"]), e["summary"],
                                  e.get("clips_attraction"), e.get("yade_style")) for e in entries)
        self._by_name = {m.name: m for m in self.models}
        self._by_value = {m.value: m for m in self.models}
        if len(self._by_name) != len(self.models) or len(self._by_value) != len(self.models):
            raise ImportError("the compiled registry repeats a %s name or value: %s" % (key, self.models))

    @property
    def names(self):
        return tuple(m.name for m in self.models)

    @property
    def values(self):
        """{name: enum value}."""
        return {m.name: m.value for m in self.models}

    def __contains__(self, name):
        return name in self._by_name

    def __iter__(self):
        return iter(self.names)

    def __len__(self):
        return len(self.models)

    def model(self, name):
        """The registered model of this name; ValueError naming the allowed ones otherwise."""
        try:
            return self._by_name[name]
        except (KeyError, TypeError):
            raise ValueError("%s = %r; allowed: %s" % (self.label, name, sorted(self._by_name))) from None

    def value(self, name):
        return self.model(name).value

    def name(self, value):
        return self._by_value[int(value)].name

    def parameters(self, name):
        return self.model(name).parameters

    def with_parameter(self, parameter):
        """Names of the models that read `parameter`, in enum order."""
        return tuple(m.name for m in self.models if parameter in m.parameters)

    def __repr__(self):
        return "Family(%r, %s)" % (self.key, list(self.names))


_REGISTRY = _yadeext.model_registry()
ROLLING = Family("rolling", "rolling_model", _REGISTRY["rolling"])
ADHESION = Family("adhesion", "adhesion_model", _REGISTRY["adhesion"])
JKR_BREAK = Family("jkr_break", "jkr_break", _REGISTRY["jkr_break"])
DAMPING = Family("damping", "damping_model", _REGISTRY["damping"])
TANGENTIAL = Family("tangential", "tangential_model", _REGISTRY["tangential"])
INTEGRATOR = Family("integrator", "integrator", _REGISTRY["integrator"])
FAMILIES = {f.key: f for f in (ROLLING, ADHESION, JKR_BREAK, DAMPING, TANGENTIAL, INTEGRATOR)}


def damping_factor(model, restitution):
    """The engine's damping factor c / sqrt(S m*) of a damping model at restitution e (its registered mapping)."""
    return _yadeext.damping_factor(DAMPING.model(model).name, float(restitution))
