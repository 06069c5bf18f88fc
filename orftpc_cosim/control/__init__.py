"""The controller (method.md 4-5): the designed ORFTPC controller over arrays and its
settings; the robust MPC of 5.2 (its problem data, LMIs, cvxpy program and online solvers),
the offline (real-time) MPC of 5.3, and the LQR baseline gain."""
