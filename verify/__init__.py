"""Pre-execution verification: a planned motion is proved safe before the simulator runs it.

:func:`verify.plan.plan_scene` turns each subtask's TCP path (a
:class:`verify.plan.SubtaskMotion`) into a joint trajectory by Drake IK and Toppra
(:mod:`verify.trajectory`) and checks it on the full cell (:mod:`verify.collision`,
:mod:`verify.verification`): collisions, exact between samples, joint limits, path
error, singularities. Only a plan that passed becomes the simulator's joint plan
(:func:`verify.plan.execution_plan`); :mod:`verify.report` writes verification.json,
report.html and the meshcat preview. This package imports nothing from :mod:`lfd`.
"""
