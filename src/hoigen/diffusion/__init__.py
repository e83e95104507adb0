"""Noise schedules and the sampling loop.

``DEFAULT_STEPS``: DDIM steps per stage at sampling time. Chosen from the study in
``docs/eval/steps_study.md``: on the held-out clips FD and foot sliding at 10 steps are within 2.5 %
of the reference's 250 steps, at a twentieth of the cost.
"""

DEFAULT_STEPS = 10
