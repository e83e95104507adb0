"""Training: one loop for every stage, checkpoints and presets.

The stage and preset names live here, free of torch, so that the CLI can list them cheaply.
"""

STAGES = (
    "goalnet",
    "goalpose-vqvae",
    "goalpose-prior",
    "milestone",
    "milestone-pose",
    "trajectory",
    "motion",
)
PRESET_NAMES = ("tiny", "cpu", "paper")
