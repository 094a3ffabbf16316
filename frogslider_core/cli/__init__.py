"""The ``frogslider`` command line.

Each command family registers its arguments from a light module of this package (argparse
only); the module that does the work is imported when the command runs, so ``--help`` and the
analysis commands answer at once.
"""
from __future__ import annotations

import argparse
import sys
from importlib import import_module

# command family -> module of this package with register(subparsers)
FAMILIES = ["simulate", "analysis", "figures", "sweep", "bench", "extremes", "doctor"]


def lazy(target: str):
    """``func(args)`` that imports ``package.module:function`` when the command runs."""
    module, _, name = target.partition(":")

    def run(args):
        return getattr(import_module(module, __package__), name)(args)
    return run


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="frogslider", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    for family in FAMILIES:
        import_module(f".{family}", __package__).register(sub)
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, OSError, RuntimeError) as e:
        # bad input (a value, a file, a scene) is one line naming it, exit status 2
        print(f"frogslider {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"frogslider {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
