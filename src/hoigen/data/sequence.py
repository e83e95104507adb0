"""A motion sequence of the 22-joint body: what generation returns and every exporter reads.

Conventions: right-handed, +Y up, metres, seconds. Rotations act on column vectors; a joint's world
rotation maps its local frame to the world (the BVH rest pose faces -Z with every joint frame equal
to the world frame).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hoigen.data.skeleton import BODY_JOINTS, BODY_PARENTS
from hoigen.data.windows import FPS


@dataclass
class MotionSequence:
    """One motion of the 22-joint body.

    Attributes
    ----------
    positions : (T, 22, 3) float, world joint positions.
    rotations : (T, 22, 3, 3) float, world joint rotations.
    root : (T, 4) float, planar root (x, z, fx, fz) per frame (``hoigen.geometry.planar``).
    labels : (T,) int, action index per frame (Idle, Walk, Run, Sit, Liedown; -1 none).
    contacts : (T, 5) float in [0, 1]: pelvis, right wrist, left wrist, right ankle, left ankle.
    offsets : (22, 3) float, bone offsets (child position in the parent's frame at rest).
    fps : float.
    phases : name -> (first, last) inclusive frame range, e.g. approach, interaction, leave.
    """

    positions: np.ndarray
    rotations: np.ndarray
    root: np.ndarray
    labels: np.ndarray
    contacts: np.ndarray
    offsets: np.ndarray
    fps: float = FPS
    phases: dict[str, tuple[int, int]] = field(default_factory=dict)

    @property
    def num_frames(self) -> int:
        return int(self.positions.shape[0])

    joint_names = BODY_JOINTS
    parents = BODY_PARENTS
