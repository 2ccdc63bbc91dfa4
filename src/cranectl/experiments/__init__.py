"""Experiments: the chapter's experiment, and the model-side analysis of runs."""
