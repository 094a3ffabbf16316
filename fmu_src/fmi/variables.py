"""Variables declared once: name, causality, variability, type, unit, start, range, nominal,
description and the inputs an output depends on directly. The modelDescription (through
pythonfmu's ``to_xml``), the registration of the slave's variables and the documentation page
are all generated from these declarations."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from xml.etree.ElementTree import Element, SubElement

# SI base-unit exponents (kg, m, s, A, K, mol, cd, rad) of the units the FMUs use; "1": none
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
UNITS = {
    "1": {},
    "s": {"s": 1},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "s/m": {"m": -1, "s": 1},
    "m2": {"m": 2},
    "m2/s": {"m": 2, "s": -1},
    "kg": {"kg": 1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "Pa": {"kg": 1, "m": -1, "s": -2},
    "K": {"K": 1},
    "1/K": {"K": -1},
    "W/(m.K)": {"kg": 1, "m": 1, "s": -3, "K": -1},
    "W/(m2.K)": {"kg": 1, "s": -3, "K": -1},
}


@dataclass(frozen=True)
class Var:
    """One FMI variable. ``min``/``max`` are FMI's inclusive bounds; a strict bound is also
    stated in the description (FMI cannot say it). ``depends``: the inputs an output depends on
    directly (ModelStructure); the others depend on the inputs through the state only."""

    name: str
    causality: str                 # input | output | parameter
    description: str
    unit: str = "1"
    start: float | bool | None = None
    type: str = "Real"             # Real | Boolean
    variability: str | None = None  # default: continuous (Real), discrete (Boolean), fixed (param)
    min: float | None = None
    max: float | None = None
    nominal: float | None = None
    depends: tuple = field(default_factory=tuple)
    open_min: bool = False         # min / max exclusive (FMI cannot say it: the description does)
    open_max: bool = False

    def __post_init__(self):
        if self.unit not in UNITS:
            raise ValueError(f"{self.name}: unit {self.unit!r} is not in variables.UNITS")
        if self.variability is None:
            v = ("fixed" if self.causality == "parameter" else
                 "discrete" if self.type == "Boolean" else "continuous")
            object.__setattr__(self, "variability", v)

    @property
    def initial(self) -> str | None:
        return {"parameter": "exact", "output": "calculated"}.get(self.causality)

    def bounds_error(self, x: float) -> str | None:
        """The declared range (min/max) checked, the message naming the value and its unit."""
        unit = "" if self.unit == "1" else f" {self.unit}"
        if not math.isfinite(x):
            return f"{self.name} must be finite, got {self.name} = {x!r}{unit}"
        if self.min is not None and (x <= self.min if self.open_min else x < self.min):
            return (f"{self.name} must be {'>' if self.open_min else '>='} {self.min:g}{unit}, "
                    f"got {self.name} = {x!r}{unit}")
        if self.max is not None and (x >= self.max if self.open_max else x > self.max):
            return (f"{self.name} must be {'<' if self.open_max else '<='} {self.max:g}{unit}, "
                    f"got {self.name} = {x!r}{unit}")
        return None


def unit_definitions(variables) -> Element:
    """<UnitDefinitions> for the units the variables use, with their base-unit exponents."""
    el = Element("UnitDefinitions")
    for name in sorted({v.unit for v in variables if v.type == "Real"}):
        unit = SubElement(el, "Unit", name=name)
        SubElement(unit, "BaseUnit", {k: str(e) for k, e in UNITS[name].items()})
    return el


def complete(root: Element, variables, license_: str, copyright_: str) -> Element:
    """pythonfmu's modelDescription with what it cannot declare: units and UnitDefinitions,
    min/max/nominal, license and copyright, ModelStructure (Outputs with their direct
    dependencies, InitialUnknowns)."""
    root.set("license", license_)
    root.set("copyright", copyright_)
    # FMI 2.0 order: CoSimulation, UnitDefinitions, TypeDefinitions, LogCategories, ...
    cosim = list(root).index(root.find("CoSimulation"))
    root.insert(cosim + 1, unit_definitions(variables))
    by_name = {v.name: v for v in variables}
    scalars = root.find("ModelVariables").findall("ScalarVariable")
    index = {sv.get("name"): i + 1 for i, sv in enumerate(scalars)}
    for sv in scalars:
        v = by_name[sv.get("name")]
        typ = sv.find(v.type)
        if v.type == "Real":
            for attr, value in (("unit", v.unit), ("min", v.min), ("max", v.max),
                                ("nominal", v.nominal)):
                if value is not None:
                    typ.set(attr, value if isinstance(value, str) else f"{value:.16g}")
    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    outputs = [v for v in variables if v.causality == "output"]
    if outputs:
        out = SubElement(structure, "Outputs")
        for v in outputs:
            deps = [str(index[d]) for d in v.depends]
            attrs = {"index": str(index[v.name]), "dependencies": " ".join(deps)}
            if deps:
                attrs["dependenciesKind"] = " ".join("dependent" for _ in deps)
            SubElement(out, "Unknown", attrs)
        init = SubElement(structure, "InitialUnknowns")
        for v in outputs:
            SubElement(init, "Unknown", {"index": str(index[v.name])})
    return root
