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
PAPER_BEST_SETTINGS = {  # (value, where the paper names it), per method; Sec. IV-D is "Parameter studies"
    # Sec. IV-D: "the action size of 3 achieves the best performance" (Fig. 6a), one for both methods
    "env.a_max": {"bresa": (3.0, "Sec. IV-D"), "baseline": (3.0, "Sec. IV-D")},
    # Sec. IV-B.1b: "We identified different optimal discount factor values for each method: For the baseline
    # gamma_safe=0.80, gamma_task=0.94; for Bresa gamma_safe=0.65, gamma_task=0.95" (config/nav.yaml's)
    "agent.gamma_safe": {"bresa": (0.65, "Sec. IV-B.1b"), "baseline": (0.80, "Sec. IV-B.1b")},
    "agent.gamma_task": {"bresa": (0.95, "Sec. IV-B.1b"), "baseline": (0.94, "Sec. IV-B.1b")},
}
"""The best value the paper names for each swept parameter of Fig. 6, per method: the discounts' optima of
Sec. IV-B.1b (per method, "see Sec. IV-D for the details of the parameter study"), the action size's of
Sec. IV-D (one for both). Sigma has none: the paper reports how robust each method is to it
(``PAPER_SIGMA_IMPROVEMENT``)."""
PAPER_BEST_BOTH = {"agent.gamma_safe": (0.75, "Sec. IV-D"), "agent.gamma_task": (0.95, "Sec. IV-D")}
"""The one best per discount that Sec. IV-D's discussion of Fig. 6c/d names, for no method in particular: "The
best gamma_safe (0.75) is smaller than the best gamma_task (0.95)" (its gamma_safe is neither method's of
Sec. IV-B.1b); the report sets it beside ``PAPER_BEST_SETTINGS``."""
