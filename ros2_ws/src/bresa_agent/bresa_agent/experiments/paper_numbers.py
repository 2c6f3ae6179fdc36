"""The paper's own numbers, which the report and the README's tables set beside ours.

Each is typed from the paper once, here, with the section or table it comes from, so that every table that
compares with the paper reads the same figures.
"""

PAPER_MEANS = {  # (successes, violations), means over the seeds
    "nav": {"bresa": (61.75, 1.08), "baseline": (12.50, 2.08)},  # Sec. IV-B.1c: 12 seeds x 120 episodes
    "maze": {"bresa": (81.6, 165.6), "baseline": (10.5, 271.1)},  # Sec. IV-B.2c: 12 seeds x 500 episodes
}
PAPER_SEEDS = {"nav": 12, "maze": 12}
"""Seeds of the paper's main experiments (Sec. IV-B.1b, IV-B.2b)."""
PAPER_SIGMA_IMPROVEMENT = {0.02: 292.0, 0.04: 750.0, 0.08: 656.0}
"""Sec. IV-C.2: Bresa's success-violation ratio over the baseline's, in % over 100, 20 seeds."""
PAPER_MODEL_TEST = {"runs": 200, "successes": 196, "violations": 2, "ratio": 98.0, "success_rate": 0.98}
"""Table I: the maze model test of Bresa's best seed."""
PAPER_REAL_WORLD = {"runs": 10, "successes": 10, "violations": 0, "success_rate": 1.0}
"""Table I (real world, Sec. IV-E): 10 consecutive runs on the robot with added obstacles and human
perturbation, of the best seed trained on to 1,500 episodes (the paper gives no ratio)."""
PAPER_BEST_SETTINGS = {  # Sec. IV-D ("Parameter studies", \label{sec:ablation}; the study files say IV-C)
    "env.a_max": 3.0,  # "the action size of 3 achieves the best performance" (Fig. 6a)
    "agent.gamma_safe": 0.75,  # "The best gamma_safe (0.75) is smaller than the best gamma_task (0.95)" (Fig. 6c)
    "agent.gamma_task": 0.95,  # (Fig. 6d)
}
"""The best value the paper names for each swept parameter of Fig. 6 (one per parameter, not per method); sigma
has none: the paper reports how robust each method is to it (``PAPER_SIGMA_IMPROVEMENT``)."""
