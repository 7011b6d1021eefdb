"""Pre-execution verification of planned motions (IK, collisions, limits, reports).

Empty until the verification issue lands: the package exists so that the project's
layers (workcell -> lfd -> verify -> execution) have their place from the start.
"""
