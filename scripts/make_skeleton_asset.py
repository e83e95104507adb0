"""Build src/hoigen/assets/skeleton.npz from the SAMP clips: bone offsets and a default standing pose.

offsets (22, 3): the 22-joint skeleton's bone offsets (all SAMP clips share one subject skeleton).
standing_pose (264,): the median of the pose features over still Idle frames (speed < 0.05 m/s,
pelvis above 0.85 m), with velocities zeroed; the default start pose of ``hoigen generate``.
Usage: python scripts/make_skeleton_asset.py [../shared/data/samp]
"""

import sys
from pathlib import Path

import numpy as np

from hoigen.data.clips import IDLE, find_clips, load_clip
from hoigen.data.features import joint_velocities, pose_features, root_from_joints

data = Path(
    sys.argv[1] if len(sys.argv) > 1 else Path(__file__).resolve().parents[1].parent / "shared/data/samp"
)
poses, offsets = [], None
for folder in find_clips(data):
    c = load_clip(folder)
    m = c.motion
    offsets = m.offsets if offsets is None else offsets
    roots = root_from_joints(m.positions)
    pose = pose_features(m.positions, m.rotations, roots, c.fps)
    speed = np.linalg.norm(joint_velocities(m.positions, c.fps)[:, 0], axis=-1)
    still = (c.labels == IDLE) & (speed < 0.05) & (m.positions[:, 0, 1] > 0.85)
    poses.append(pose[still])
pose = np.median(np.concatenate(poses), axis=0).reshape(22, 12)
pose[:, 9:] = 0.0  # standing still
out = Path(__file__).resolve().parents[1] / "src/hoigen/assets/skeleton.npz"
np.savez(out, offsets=offsets.astype(np.float32), standing_pose=pose.reshape(264).astype(np.float32))
print(out, "from", sum(len(p) for p in poses), "still frames")
