"""The runtime of an exported block FMU (:mod:`orftpc_cosim.app.export`): the pythonfmu
(``block.py``, FMI 2) and pythonfmu3 (``block3.py``, FMI 3) slaves and the semantics they
share (:mod:`~orftpc_cosim.app.exported.forwarding`). It runs inside the FMU: it imports
nothing of the package until the pickled slave is loaded."""
