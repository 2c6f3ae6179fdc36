"""Benchmarks that print figures: training, the control loop, the node graph, the executor, the FLOP floor."""
