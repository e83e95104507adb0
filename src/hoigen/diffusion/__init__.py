"""Noise schedules and the sampling loop.

``DEFAULT_STEPS``: DDIM steps per stage at sampling time. Chosen from the study in
``docs/eval/steps_study.md``: on the held-out clips FD, APD and foot sliding are flat from 250 down to
3 steps (at 3: FD +0.7 %, sliding -0.3 % against 250 steps, 10 samples per clip); 1 step starts to
slide more (+4 %).
"""

DEFAULT_STEPS = 3
