"""Closed-loop validation of the robust law (eq. 22) against the normal MPC, on two plants."""
