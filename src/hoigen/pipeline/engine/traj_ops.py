"""Trajectory post-processing of the inference chain (method_spec.md 1.12 and 2.9 steps 3-6).

Conventions: roots are planar (x, z, fx, fz) 4-vectors, +Y up, metres, 30 fps.
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy.ndimage import gaussian_filter1d

from hoigen.data.windows import FPS
from hoigen.geometry import planar

ENDPOINT_FADE = 15  # frames over which a smoothed track returns to its fixed end frames


def blend_roots(a: np.ndarray, b: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Per element blend of two root tracks (..., N, 4) with weights w (N,) from a (0) to b (1).

    Position: (1 - w) a + w b; heading: spherical interpolation of the yaw (2D slerp), the way round
    chosen once per track: the yaw difference is kept continuous along the N frames and taken the
    short way round on its median. Why: where the two tracks face nearly opposite ways, the short
    way flips side from one frame to the next, and the blended heading spun up to 180 degrees in a
    frame (a leave to a point behind the seat: the whole body turned 130 degrees in 4 frames).
    """
    yaw_a, yaw_b = planar.root_yaw(a), planar.root_yaw(b)
    d = np.unwrap(np.angle(np.exp(1j * (yaw_b - yaw_a))), axis=-1)  # (..., N), continuous in time
    d -= 2 * np.pi * np.round(np.median(d, axis=-1, keepdims=True) / (2 * np.pi))
    yaw = yaw_a + w * d
    pos = (1 - w)[..., None] * a[..., :2] + w[..., None] * b[..., :2]
    return np.concatenate([pos, np.sin(yaw)[..., None], np.cos(yaw)[..., None]], axis=-1)


def pin_ends(track: np.ndarray, first: np.ndarray | None, last: np.ndarray | None) -> np.ndarray:
    """Root tracks (..., N, 4) moved to start at ``first`` (..., 4) and end at ``last`` (where not
    None), each end's offset faded out over ``ENDPOINT_FADE`` frames (headings renormalised).

    Why not only the end frames set: a trajectory DDPM's own first frame strays from the milestone
    it starts at, and setting that frame alone left a step to the next (0.25 in root units, a
    15-degree turn of a seated person, from the hold's last frame to the leave's first)."""
    n = track.shape[-2]
    fade = np.clip(1.0 - np.arange(n) / ENDPOINT_FADE, 0.0, 1.0)[:, None]  # (N, 1): 1 at frame 0
    out = np.array(track, dtype=np.float64)
    if first is not None:
        out += fade * (np.asarray(first)[..., None, :] - out[..., :1, :])
    if last is not None:
        out += fade[::-1] * (np.asarray(last)[..., None, :] - out[..., -1:, :])
    out = planar.normalize_root(out)
    if first is not None:
        out[..., 0, :] = first
    if last is not None:
        out[..., -1, :] = last
    return out


def milestone_blend_weights(n: int, n_interaction: int) -> np.ndarray:
    """Weights (n,) from the absolute (0) to the inverse (1) milestone track (2.9 step 3).

    k = floor((n - n_interaction) / 3) + 1; the first k weights are 0, the last k + n_interaction are 1,
    linear in between.
    """
    k = (n - n_interaction) // 3 + 1
    w = np.zeros(n)
    lo, hi = min(k, n), max(n - k - n_interaction, 0)
    if hi > lo:
        w[lo:hi] = np.linspace(0, 1, hi - lo + 2)[1:-1]
    w[max(hi, lo) :] = 1.0
    return w


def straight_segment(a: np.ndarray, b: np.ndarray, frames: int) -> np.ndarray:
    """Linear positions and slerped headings from root a (4,) to b (4,): (frames, 4)."""
    w = np.linspace(0, 1, frames)
    return blend_roots(np.broadcast_to(a, (frames, 4)), np.broadcast_to(b, (frames, 4)), w)


def savgol(y: np.ndarray, window: int, order: int) -> np.ndarray:
    """Savitzky-Golay filter along axis 0 of (T, D), T >= window (odd), with the edge handling of
    ``scipy.signal.savgol_filter(mode="interp")``: the polynomial fitted to the first and the last
    ``window`` samples gives the first and last window // 2 outputs. (numpy only: importing
    scipy.signal costs a cold ``hoigen generate`` about a second.)"""
    half = window // 2
    vander = np.vander(np.arange(-half, half + 1.0), order + 1, increasing=True)  # (W, order + 1)
    fit = np.linalg.pinv(vander)  # (order + 1, W): least-squares polynomial coefficients
    out = np.empty_like(y, dtype=np.float64)
    out[half:-half] = sliding_window_view(y, window, axis=0) @ fit[0]  # (T - W + 1, D): value at 0
    out[:half] = vander[:half] @ (fit @ y[:window])  # the first fit evaluated at -half .. -1
    out[-half:] = vander[half + 1 :] @ (fit @ y[-window:])  # the last fit at 1 .. half
    return out


def smooth_trajectory(
    roots: np.ndarray, sigma: float = 2.6, savgol_window: int = 15, savgol_order: int = 5
) -> np.ndarray:
    """Gaussian (sigma frames) on x, z, fx, fz then Savitzky-Golay on x, z; endpoints kept, the
    smoothing's change at each end faded out over ``ENDPOINT_FADE`` frames. (T, 4).

    Why the fade (``pin_ends``): setting only the end frames back made a step between them and the
    smoothed frame next to them."""
    out = roots.astype(np.float64).copy()
    if len(out) < 3:
        return out
    out = gaussian_filter1d(out, sigma, axis=0, mode="nearest")
    if len(out) >= savgol_window:
        out[:, :2] = savgol(out[:, :2], savgol_window, savgol_order)
    return pin_ends(out, roots[0], roots[-1])


@functools.cache
def lowpass_kernel(hz: float, fps: float = FPS, order: int = 4, half: int = 45) -> np.ndarray:
    """Impulse response (2 half + 1,) of a zero-phase Butterworth low-pass of ``order`` run forward
    and backward (``scipy.signal.filtfilt``'s response, without importing scipy.signal: 0.6 s of a
    cold start): the inverse FFT of its power response 1 / (1 + (tan(pi f / fps) / tan(pi hz / fps))
    ^ (2 order)), cut to +-``half`` frames and normalised to sum 1."""
    n = 1024
    f = np.fft.rfftfreq(n, d=1.0 / fps)
    ratio = np.tan(np.pi * np.minimum(f, 0.4999 * fps) / fps) / np.tan(np.pi * hz / fps)
    h = np.fft.irfft(1.0 / (1.0 + ratio ** (2 * order)), n)
    k = np.concatenate([h[-half:], h[: half + 1]])
    return k / k.sum()


def lowpass_keep_ends(x: np.ndarray, hz: float, fps: float = FPS) -> np.ndarray:
    """``lowpass_kernel(hz, fps)`` along axis 0 of (T, D) (ends extended by repetition, as
    ``scipy.ndimage.convolve1d`` mode "nearest"; by FFT, 3x faster than it for 91 taps), first and
    last rows kept."""
    if len(x) < 3:
        return x.copy()
    k = lowpass_kernel(float(hz), float(fps))  # (2 h + 1,)
    h = len(k) // 2
    padded = np.pad(np.asarray(x, np.float64), ((h, h), (0, 0)), mode="edge")  # (T + 2 h, D)
    n = 1 << int(np.ceil(np.log2(len(padded) + 2 * h)))  # no wrap-around of the linear convolution
    full = np.fft.irfft(np.fft.rfft(padded, n, axis=0) * np.fft.rfft(k, n)[:, None], n, axis=0)
    y = full[2 * h : 2 * h + len(x)]
    y[0], y[-1] = x[0], x[-1]
    return y


def crossfade_weights(length: int, overlap: int) -> np.ndarray:
    """Per-frame weight (length,) of one window in a linear cross-fade with ``overlap`` frames each side."""
    w = np.ones(length)
    ramp = np.arange(1, overlap + 1) / (overlap + 1)
    w[:overlap] = ramp
    w[length - overlap :] = ramp[::-1]
    return w
