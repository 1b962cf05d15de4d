"""Python side of the model-free control project: the fmpy closed-loop runner (``closed_loop``),
the demo, the studies and the tuner's evidence. The plants are the plant FMUs (fmu/plants); the
Python side runs them through fmpy and reads their parameters from their model description."""
