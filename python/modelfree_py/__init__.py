"""Python side of the model-free control project: plant models (``plants``) and, later, the
closed-loop runner."""
