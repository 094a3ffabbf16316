"""FrogSlider (SPEC §9): the variables and capabilities of the FMU in the paper's scales.

Time is tau = t/t*; every quantity is non-dimensional (unit "1"). Strict bounds FMI cannot state
(Bi > 0, v_s > 0) are in the descriptions; parameter values are checked by the core's
``Parameters`` (frogslider_core.model.parameters).
"""
from ..fmi.variables import Var
from ..frogslider_core.model.parameters import Parameters

MODEL = "FrogSlider"
DESCRIPTION = ("Frictional thermoelastic contact with self-excited stick-slip (the "
               "frog-slider); time is tau = t/t*")
CAPABILITIES = dict(canGetAndSetFMUstate=True, canSerializeFMUstate=True,
                    canHandleVariableCommunicationStepSize=True, needsExecutionTool=True)
DEFAULT_EXPERIMENT = dict(start_time=0.0, stop_time=20.0, step_size=0.05)

_P = Parameters()
VARIABLES = (
    Var("h_F", "input", "force history h_F(tau): the drive m0*h_F in units of (12)", start=1.0),
    Var("h_T", "input", "ambient temperature history h_T(tau), in units of T0", start=1.0),
    Var("Bi", "parameter", "Biot number L*alpha_T/lambda1 (> 0)", start=_P.Bi, min=0.0,
        open_min=True),
    Var("gamma", "parameter", "thermoelastic coupling E1*alpha1*a1/((1-2nu1)*lambda1) (>= 0)",
        start=_P.gamma, min=0.0),
    Var("eps1", "parameter", "inertia parameter 2 P* t*^2/(m L) (>= 0)", start=_P.eps1,
        min=0.0),
    Var("m0", "parameter", "force ratio F*/(2P*)", start=_P.m0),
    Var("f_c", "parameter", "Stribeck Coulomb level (>= 0)", start=_P.f_c, min=0.0),
    Var("f_s", "parameter", "Stribeck static excess (>= 0); F_static = f_c + f_s", start=_P.f_s,
        min=0.0),
    Var("v_s", "parameter", "Stribeck velocity (> 0), in units of v*", start=_P.v_s, min=0.0,
        open_min=True),
    Var("f_v", "parameter", "viscous friction coefficient (>= 0)", start=_P.f_v, min=0.0),
    Var("z0", "parameter", "initial displacement z(0)", start=_P.z0),
    Var("z", "output", "plate displacement z = Z/L"),
    Var("zdot", "output", "plate velocity dz/dtau"),
    Var("p", "output", "contact pressure p = P/P* (= mean temperature, eq. 7)"),
    Var("theta", "output", "contact (face) temperature theta(1, tau)"),
    Var("theta_center", "output", "mid-plane temperature theta(0, tau)"),
    Var("friction", "output", "friction force in units of (12): F(zdot)p sliding, m0*h_F stuck",
        depends=("h_F",)),
    Var("stuck", "output", "true while the plate sticks", type="Boolean", depends=("h_F",)),
)
