"""FrogSlider: frictional thermoelastic contact with self-excited stick-slip (the "frog-slider").

The public API (``from frogslider_core import FrogSlider, Parameters, ...``) is loaded on first
use, so that ``frogslider --help`` and the analysis commands do not pay for the stepper.

Subpackages: ``model`` (the equations' ingredients: parameters, friction laws, thermal modes,
stick-slip rules, scales), ``solver`` (the stepping object and its compiled stepper) — these two
are what the FMU carries —, ``analysis`` (the paper's stationary and stability analysis, sweeps,
figures), ``baselines`` (independent reference solvers for tests and the benchmark), ``tools``
(benchmark, extremes, doctor, FMU runs) and ``cli``.
"""
from importlib import import_module

__version__ = "0.2.0"

_API = {
    "FrogSlider": "solver.stepper", "SolverError": "solver.stepper", "OUTPUTS": "model.parameters",
    "Parameters": "model.parameters", "SolverOptions": "solver.options",
    "FrictionLaw": "model.friction", "Stribeck": "model.friction", "Coulomb": "model.friction",
    "Tabulated": "model.friction", "UserLaw": "model.friction", "make_law": "model.friction",
}
__all__ = [*_API, "__version__"]


def __getattr__(name):
    if name in _API:
        value = getattr(import_module(f".{_API[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_API))
