"""Gait metrics on a synthetic walk with known answers: a 10 cm ankle lift, toes still while down."""

import numpy as np

from hoigen.data import skeleton as sk
from hoigen.data.clips import SIT, WALK
from hoigen.data.sequence import MotionSequence
from hoigen.eval.gait import ankle_lift_cm, toe_speed_floor


def _walk(slide: float) -> MotionSequence:
    """300 frames at 30 fps: each foot swings 0.1 m up every other second; a planted toe slides at
    ``slide`` m/s; the last 60 frames are labelled Sit (not counted)."""
    t = np.arange(300) / 30.0
    pos = np.zeros((300, 22, 3))
    for k, (ankle, toe) in enumerate(((sk.LEFT_ANKLE, sk.LEFT_FOOT), (sk.RIGHT_ANKLE, sk.RIGHT_FOOT))):
        swing = np.maximum(np.sin(np.pi * (t + k)), 0.0)  # up half of the time
        pos[:, ankle, 1] = 0.08 + 0.1 * swing
        pos[:, toe, 1] = 0.02 + 0.1 * swing
        pos[:, toe, 0] = np.cumsum(np.where(swing > 0, 1.5, slide)) / 30.0  # fast in the air
    labels = np.full(300, WALK)
    labels[240:] = SIT
    rot = np.broadcast_to(np.eye(3), (300, 22, 3, 3)).copy()
    root = np.tile([0.0, 0.0, 0.0, 1.0], (300, 1))
    return MotionSequence(pos, rot, root, labels, np.zeros((300, 5)), np.zeros((22, 3)), 30.0, {})


def test_ankle_lift_and_planted_toe_speed():
    still, sliding = _walk(0.0), _walk(0.3)
    assert abs(ankle_lift_cm(still) - 10.0) < 0.5  # the swing's top is 10 cm above the floor level
    assert toe_speed_floor(still) < 0.01
    assert abs(toe_speed_floor(sliding) - 0.3) < 0.02
    flat = _walk(0.0)
    flat.positions[:, [sk.LEFT_ANKLE, sk.RIGHT_ANKLE], 1] = 0.08  # a shuffle: the ankles never rise
    assert ankle_lift_cm(flat) < 0.1
