"""Solver back ends of FrogSlider (cstepper: the C stepper through ctypes)."""
