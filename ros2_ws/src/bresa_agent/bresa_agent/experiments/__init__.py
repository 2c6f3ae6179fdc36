"""Experiments over many runs: studies, `bresa tune`, `bresa report`, `bresa compare`, the results export."""
