"""Robust MPC (method.md 5.2-5.3): the LMIs written once, the online MPC, its compiled
Clarabel path, the offline (real-time) MPC, and the LQR baseline gain."""
