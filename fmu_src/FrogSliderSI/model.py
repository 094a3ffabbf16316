"""FrogSliderSI: the FMI calls in SI units mapped onto frogslider_core (SPEC §10).

The same core as FrogSlider; the SI <-> tau map is frogslider_core.model.si.PlateSI (parameters,
inputs, outputs, time): a doStep of dt seconds advances the core by dt/t*.

The contract on parameters (fmi.slave): fmi2SetReal checks each SI value on its own
(``check_parameters``); fmi2ExitInitializationMode checks them together (``make_core``: every
derived scale and tau parameter representable, the core accepting them) and otherwise is
fmi2Error naming the SI parameters and the quantity, the instance left in initialization mode.
"""
from __future__ import annotations

from pythonfmu.default_experiment import DefaultExperiment

from . import interface as I
from ..fmi.slave import Slave
from ..frogslider_core import OUTPUTS, FrogSlider, SolverOptions, __version__
from ..frogslider_core.model.si import PlateSI

_PARAMS = tuple(v.name for v in I.VARIABLES if v.causality == "parameter")


class Model(Slave):
    MODEL = I.MODEL
    VARIABLES = I.VARIABLES
    OUTPUTS_MAY_OVERFLOW = True  # the SI scales (P*, v*, T0, ...) times a finite tau state
    version = __version__

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.description = I.DESCRIPTION
        self.default_experiment = DefaultExperiment(**I.DEFAULT_EXPERIMENT)
        self._plate = PlateSI()

    def _plate_of(self, values: dict) -> PlateSI:
        return PlateSI(**{n: values[n] for n in _PARAMS})

    def check_parameters(self, values: dict) -> str | None:
        """Each SI value on its own (fmi2SetReal); their combination is make_core's."""
        try:
            self._plate_of(values)
        except ValueError as e:
            return str(e)
        return None

    def make_core(self, values: dict) -> FrogSlider:
        """The core of the SI parameters together (fmi2ExitInitializationMode): ValueError naming
        the SI parameters and the derived quantity that overflows or underflows (PlateSI), or
        the tau parameters they make when the core refuses those."""
        plate = self._plate_of(values)
        params = plate.parameters()
        opts = {"tol": self._tolerance} if self._tolerance else {}
        try:
            core = FrogSlider(params, options=SolverOptions(**opts))
        except (ValueError, ArithmeticError) as e:
            raise ValueError(f"the SI parameters make Bi = {params.Bi:.6g}, gamma = "
                             f"{params.gamma:.6g}, eps1 = {params.eps1:.6g}, v_s = "
                             f"{params.v_s:.6g}, f_v = {params.f_v:.6g}, z0 = {params.z0:.6g} "
                             f"in tau: {e}") from None
        self._plate = plate
        return core

    def advance(self, core: FrogSlider, dt: float) -> None:
        p, v = self._plate, self.values
        core.advance(p.tau(dt), p.h_F(v["F"]), p.h_T(v["T_amb"]))

    _CORE_OUTPUT = {si: core for core, si in PlateSI.SI_NAMES.items()}

    def restore_core(self, values: dict, payload):
        """make_core's plate is this instance's only with the core it made: a state whose core
        part is refused keeps the plate of the core that stays."""
        plate = self._plate
        try:
            return super().restore_core(values, payload)
        except BaseException:
            self._plate = plate
            raise

    def core_output_of(self, name: str) -> str:
        return self._CORE_OUTPUT[name]

    def fast_inputs(self, fast) -> bool:
        p, v = self._plate, self.values
        fast.h_F, fast.h_T = p.h_F(v["F"]), p.h_T(v["T_amb"])
        if self.__dict__.get("_fast_plate") is not p:  # the plate's map, once per plate
            fast.dt_unit, fast.check = p.t_star, 1
            m = p.output_map()  # in the order of the core's outputs (fs_outputs)
            for k, name in enumerate(OUTPUTS):
                fast.scale[k], fast.offset[k] = m[name]
            self._fast_plate = p
        return True

    def outputs(self, core: FrogSlider) -> dict:
        return self._plate.to_si(core.outputs(h_F=self._plate.h_F(self.values["F"])))
