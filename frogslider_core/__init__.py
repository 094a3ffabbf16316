"""FrogSlider: frictional thermoelastic contact with self-excited stick-slip (the "frog-slider")."""
from .friction import Coulomb, FrictionLaw, Stribeck, Tabulated, UserLaw, make_law
from .parameters import Parameters, SolverOptions
from .slider import OUTPUTS, FrogSlider, SolverError

__version__ = "0.1.0"
__all__ = ["FrogSlider", "Parameters", "SolverOptions", "SolverError", "OUTPUTS", "FrictionLaw",
           "Stribeck", "Coulomb", "Tabulated", "UserLaw", "make_law", "__version__"]
