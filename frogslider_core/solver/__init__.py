"""The stepping object (``stepper.FrogSlider``), its options and state layout, and the compiled
stepper it drives (``cstepper``, C sources in ``csrc/``)."""
