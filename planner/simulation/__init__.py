"""The forward simulator: the ground truth that verification, sweeps and tests replay plans in.

Integrates the coupled CM and relative equations of motion with SciPy under any prescribed
reel profile, solving the tether constraint ``A T = b`` for the tensions at every right-hand
side call, and keeps a dense output of the states and tensions; with unilateral tethers it also
finds the slack and re-tautening events and the impacts (``unilateral.py``, ``contact.py``,
``stepping.py``, ``unilateral_record.py``). It shares the model's term functions in
:mod:`planner.physics` with the transcription and nothing else. Imports :mod:`planner.problem`
and :mod:`planner.physics`. Described in ``docs/model.md``, sections 10 and 16.
"""
