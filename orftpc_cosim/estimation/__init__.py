"""State and sensor-fault observers (method.md section 4) behind one interface
(:class:`~orftpc_cosim.estimation.base.Observer`), and their LMI design (5.1)."""
