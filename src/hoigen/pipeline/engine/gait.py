"""A walking gait's ankle contacts for the stages after the trajectory (motion_quality.md section 21).

The trajectory DDPM's contacts are blurred (the chain blurs them further, ``chain.blurred_contacts``):
they say that the feet are down, not which one is. Given those, the motion stage averages the gait's
phases: both feet near the floor, short steps. On the frames where the root walks, this step
replaces the two ankle contacts by an alternating pattern: left and right half a stride apart, each
down for ``DUTY`` of the stride, the stride frequency a function of the root's speed. The numbers
are the SAMP training clips' (122 walking runs of 1.5 s or more, faster than 0.2 m/s, of the 59
training clips): stride frequency 0.50 + 0.11 v Hz (median 0.57 Hz at 0.52 m/s), each foot down 55 %
of the time (median; 46-64 % from the 10th to the 90th percentile, both feet down 14 %). ``DUTY`` is
0.6: on seven of the training clips (``hoigen evaluate --clips armchair010,chair_mo015,highstool013,
lie_down_30,reebokstep018,sofa013,table017``) it slid least of 0.55, 0.6 and 0.65. Beyond the
clips' speeds (at most 0.73 m/s) a stride is at most ``MAX_STRIDE`` metres long, so the frequency
rises with the speed as in a brisk walk. The phase at the first walking frame is drawn per sample
from the chain's stream.

The roots then sway with the stance (``stance_sway``), as the training clips' walking roots do:
their deviation from a 1-s Gaussian average, regressed on the left-minus-right stance 4 frames
earlier, is -1.35 cm along (-fz, fx) and +1.15 degrees of heading per unit (correlation -0.37 and
+0.25; the roots sway 2.6 cm and 3.8 degrees in all, std). The motion stage reads its steps from the
roots' sway as well as from the contacts (motion_quality.md section 12).

States are (T, 122) per frame (``hoigen.data.features``): the contacts are their last 5 columns,
(pelvis, right wrist, left wrist, right ankle, left ankle).
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.ndimage import gaussian_filter1d

from hoigen.data.clips import ACTIONS
from hoigen.data.features import PIVOT
from hoigen.data.windows import FPS
from hoigen.geometry import planar
from hoigen.pipeline.engine.chain import CONTACTS, Context, Trajectory, recompute_states

DUTY = 0.6  # share of a stride a foot is down
STRIDE_HZ = (0.50, 0.11)  # stride frequency a + b v (v in m/s)
MAX_STRIDE = 1.5  # metres: at higher speeds the frequency is v / MAX_STRIDE
WALK_SPEED = 0.2  # m/s: the root walks above this speed (smoothed), labelled Walk
SPEED_SIGMA = 5.0  # frames: the root speed's smoothing
BLEND_SIGMA = 3.0  # frames: the gait fades in and out over about 0.1 s
RIGHT_ANKLE, LEFT_ANKLE = CONTACTS.start + 3, CONTACTS.start + 4  # contact columns of a state
WALK_WEIGHT = PIVOT * 9 + 4 + ACTIONS.index("Walk")  # the state's Walk weight at its current frame
# the sway per unit of left-minus-right stance, smoothed (sigma SWAY_SIGMA frames) and SWAY_LAG frames
# late: the regression's -1.35 cm and +1.15 degrees per unit of the square stance signal, taken up to
# -2 cm and +1.5 degrees for its smoothed peaks (not tuned)
SWAY_SIDE = -0.02  # metres along (-fz, fx)
SWAY_TURN = 1.5  # degrees, from the root's heading towards (-fz, fx)
SWAY_LAG = 4  # frames
SWAY_SIGMA = 4.0  # frames
END_FRAMES = 10  # the sway ramps in and out over the leg's first and last frames


def stride_frequency(speed: np.ndarray) -> np.ndarray:
    """Strides per second (...,) at root speeds (...,) m/s."""
    return np.maximum(STRIDE_HZ[0] + STRIDE_HZ[1] * speed, speed / MAX_STRIDE)


def walk_weight(roots: np.ndarray, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where roots (T, 4) walk: their smoothed speed (T,) m/s and a weight (T,) in [0, 1], 1 on frames
    faster than ``WALK_SPEED`` labelled Walk, fading over ``BLEND_SIGMA`` frames."""
    step = np.linalg.norm(np.diff(roots[:, :2], axis=0), axis=1) * FPS  # (T - 1,) m/s
    speed = gaussian_filter1d(np.r_[step[:1], step], SPEED_SIGMA, mode="nearest")  # (T,)
    walking = (speed > WALK_SPEED) & (states[:, WALK_WEIGHT] > 0.5)
    return speed, gaussian_filter1d(walking.astype(np.float64), BLEND_SIGMA, mode="nearest")


def gait_contacts(states: np.ndarray, speed: np.ndarray, weight: np.ndarray, phase: float) -> np.ndarray:
    """States (T, 122) whose ankle contacts alternate where the root walks (``walk_weight``: its
    smoothed speed (T,) m/s and walking weight (T,)).

    ``phase`` (radians) is the gait's phase when the walk starts; it advances only while walking.
    The left foot is down while the phase modulo 2 pi is below 2 pi DUTY, the right foot half a
    stride later; outside the walk (and fading over ``BLEND_SIGMA`` frames) the contacts stay.
    """
    phi = phase + np.cumsum(2.0 * np.pi * stride_frequency(speed) * weight / FPS)  # (T,)
    down = 2.0 * np.pi * DUTY
    left = (np.mod(phi, 2.0 * np.pi) < down).astype(np.float64)
    right = (np.mod(phi + np.pi, 2.0 * np.pi) < down).astype(np.float64)
    out = states.copy()
    out[:, LEFT_ANKLE] = weight * left + (1.0 - weight) * states[:, LEFT_ANKLE]
    out[:, RIGHT_ANKLE] = weight * right + (1.0 - weight) * states[:, RIGHT_ANKLE]
    return out


def stance_sway(roots: np.ndarray, states: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """Roots (T, 4) moved sideways and turned with the stance of the states' ankle contacts (T, 122)
    where they walk (``weight`` (T,), ``walk_weight``); the first and last roots (the leg's start and
    goal) stay where they are."""
    stance = states[:, LEFT_ANKLE] - states[:, RIGHT_ANKLE]  # (T,) in [-1, 1], 0 where both are down
    late = np.r_[np.zeros(SWAY_LAG), stance][: len(stance)]  # (T,) SWAY_LAG frames late
    t = np.arange(len(roots))
    ends = np.minimum(np.minimum(t, t[::-1]) / END_FRAMES, 1.0)  # (T,) 0 at the first and last frames
    g = gaussian_filter1d(late, SWAY_SIGMA, mode="nearest") * weight * ends  # (T,)
    # in each root's own frame: SWAY_SIDE g along -X, the root's right (-fz, fx), and a turn of
    # SWAY_TURN g degrees from its heading towards that side
    a = np.radians(SWAY_TURN) * g
    local = np.c_[-SWAY_SIDE * g, np.zeros_like(g), -np.sin(a), np.cos(a)]  # (T, 4)
    return planar.compose_root(roots, local)


def gait_stage(ctx: Context, tr: Trajectory, sway: bool = True) -> Trajectory:
    """The trajectory with every sample's walk given a gait's contacts, its phase drawn per sample,
    and (``sway``) its roots swaying with the stance, the state windows recomputed from them."""
    g = ctx.sampling.generator
    phases = 2.0 * np.pi * torch.rand(len(tr.roots), generator=g, device=g.device).cpu().numpy()  # (K,)
    walks = [walk_weight(r, s) for r, s in zip(tr.roots, tr.states, strict=True)]  # (speed, weight) each
    states = [gait_contacts(s, *w, p) for s, w, p in zip(tr.states, walks, phases, strict=True)]
    if not sway:
        return Trajectory(tr.roots, states)
    roots = [stance_sway(r, s, w[1]) for r, s, w in zip(tr.roots, states, walks, strict=True)]
    return Trajectory(roots, [recompute_states(r, s) for r, s in zip(roots, states, strict=True)])
