"""One run: a seed's training and its decision loop, `bresa train`, `bresa evaluate`, the run's files and figures."""
