"""FrogSliderSI (SPEC §10): the variables and capabilities of the FMU in SI units.

Time is t in seconds (tau = t/t*); temperatures are absolute (T_ref is the stress-free initial
temperature). The map onto the tau model is frogslider_core.model.si.PlateSI. Strict bounds FMI
cannot state (L > 0, nu < 0.5, ...) are in the descriptions; ``nominal`` gives masters the
magnitude of quantities far from 1.
"""
from ..fmi.variables import Var
from ..frogslider_core.model.si import PlateSI

MODEL = "FrogSliderSI"
DESCRIPTION = ("Frictional thermoelastic contact with self-excited stick-slip (the "
               "frog-slider), in SI units: time in s, forces in N, temperatures in K")
CAPABILITIES = dict(canGetAndSetFMUstate=True, canSerializeFMUstate=True,
                    canHandleVariableCommunicationStepSize=True, needsExecutionTool=True)
_D = PlateSI()
# tau 0..20 with steps of 0.05, in seconds for the default plate
DEFAULT_EXPERIMENT = dict(start_time=0.0, stop_time=round(20.0 * _D.t_star, 6),
                          step_size=round(0.05 * _D.t_star, 9))


def _pos(name, unit, start, text, nominal=None):
    return Var(name, "parameter", f"{text} (> 0)", unit=unit, start=start, min=0.0,
               open_min=True, nominal=nominal)


VARIABLES = (
    Var("F", "input", "drive force on the plate along the slide (m0*h_F = F/(2 A P*))", unit="N",
        start=9.31e4, nominal=1e5),
    Var("T_amb", "input", "ambient temperature (h_T = (T_amb - T_ref)/T0) (> 0 K)", unit="K",
        start=_D.T_ref + 5.0, min=0.0, open_min=True, nominal=300.0),
    _pos("L", "m", _D.L, "half thickness of the plate"),
    _pos("E", "Pa", _D.E, "Young's modulus E1", 1e11),
    Var("nu", "parameter", "Poisson's ratio nu1, 0 <= nu < 0.5", start=_D.nu, min=0.0,
        max=0.5, open_max=True),
    _pos("alpha_th", "1/K", _D.alpha_th, "linear thermal expansion alpha1", 1e-5),
    _pos("k_th", "W/(m.K)", _D.k_th, "thermal conductivity lambda1", 10.0),
    _pos("a_th", "m2/s", _D.a_th, "thermal diffusivity a1", 1e-5),
    _pos("h_c", "W/(m2.K)", _D.h_c, "heat transfer coefficient to the surroundings alpha_T "
         "(Bi = L h_c/k_th)", 1e4),
    _pos("M", "kg", _D.M, "plate mass (eps1 = 2 P* t*^2 A/(M L))"),
    _pos("A", "m2", _D.A, "area of one contact face"),
    _pos("T_ref", "K", _D.T_ref, "stress-free initial temperature of the plate", 300.0),
    Var("f_c", "parameter", "Stribeck Coulomb level (>= 0)", start=_D.f_c, min=0.0),
    Var("f_s", "parameter", "Stribeck static excess (>= 0); F_static = f_c + f_s", start=_D.f_s,
        min=0.0),
    _pos("v_s", "m/s", _D.v_s, "Stribeck velocity", 1e-2),
    Var("f_v", "parameter", "viscous friction coefficient (>= 0)", unit="s/m", start=_D.f_v,
        min=0.0),
    Var("x0", "parameter", "initial displacement", unit="m", start=_D.x0),
    Var("v", "output", "plate velocity v = v* zdot", unit="m/s", nominal=1e-3),
    Var("x", "output", "plate displacement x = L z", unit="m", nominal=1e-2),
    Var("P", "output", "contact pressure P = P* p", unit="Pa", nominal=1e7),
    Var("T_face", "output", "contact-face temperature T_ref + T0 theta(1)", unit="K",
        nominal=300.0),
    Var("T_center", "output", "mid-plane temperature T_ref + T0 theta(0)", unit="K",
        nominal=300.0),
    Var("F_friction", "output", "friction force on both faces 2 A P* friction", unit="N",
        nominal=1e5, depends=("F",)),
    Var("stuck", "output", "true while the plate sticks", type="Boolean", depends=("F",)),
)
