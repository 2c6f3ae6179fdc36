"""Bresa's control loop (Sec. III-C/D): minor actions, the reflex check, and the low-level controllers."""
