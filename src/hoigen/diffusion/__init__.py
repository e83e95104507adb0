"""Noise schedules and the sampling loop.

``DEFAULT_STEPS``: DDIM steps per stage at sampling time. Chosen from the study in
``docs/eval/steps_study.md``: on the held-out clips FD, APD and foot sliding are flat from 250 down to
3 steps (at 3: FD +0.7 %, sliding -0.3 % against 250 steps, 10 samples per clip); 1 step starts to
slide more (+4 %).

``DEFAULT_MILESTONE_GUIDANCE``: classifier-free guidance of the milestone stage (None or 1: off); at
0.5 the paths to a fixed goal vary 1.6x as much at equal FD and sliding (``docs/eval/diversity.md``).

``PRECISIONS``: the denoisers' precision options (``hoigen.diffusion.sampling.use_bf16``).

These live here, free of torch, so that the command line can show them without importing it.
"""

DEFAULT_STEPS = 3
DEFAULT_MILESTONE_GUIDANCE = 0.5
PRECISIONS = ("auto", "fp32", "bf16")
