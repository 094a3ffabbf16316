"""``frogslider doctor``: what a host needs to run the FMU."""
from __future__ import annotations

from . import lazy

PYTHON_ENV = "FROGSLIDER_DOCTOR_PYTHON"  # the Python whose environment the FMU will use


def register(sub) -> None:
    p = sub.add_parser(
        "doctor", help="check what a host needs to run the FMU (Python, LD_PRELOAD, imports)",
        description="What a host needs to run the FrogSlider FMU, as a checklist: the Python it "
                    "will embed, the LD_PRELOAD line a non-Python host needs, whether the FMU's "
                    "imports and requirements resolve, and an fmpy smoke test. Exit status 0 "
                    "when no check failed, 1 otherwise.")
    p.add_argument("fmu", nargs="?", metavar="FMU", help="the FMU (default dist/FrogSlider.fmu)")
    p.add_argument("--python", metavar="EXE",
                   help=f"the Python interpreter whose environment the FMU will use (default "
                        f"${PYTHON_ENV}, else the one running this command)")
    p.add_argument("--no-smoke", action="store_true", help="skip the fmpy smoke test")
    p.set_defaults(func=lazy("..tools.doctor:cmd_doctor"))
