"""Bresa's decision loop: task policy (SAC), recovery policy (DDPG), safety critic Q_risk, training."""
