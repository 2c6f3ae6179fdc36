"""Bresa's simulated CMDP tasks: 2-D navigation (Sec. IV-A.1) and, later, the MuJoCo maze (Sec. IV-A.2)."""
