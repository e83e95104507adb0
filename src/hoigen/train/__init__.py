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
    "single-stage",  # the evaluation's one-DDPM baseline (not part of the chain)
)
CHAIN_STAGES = STAGES[:-1]  # what `hoigen train all` trains
PRESET_NAMES = ("tiny", "cpu", "paper")
