"""Transitions: from clip A at time t_from into clip B at time t_to over a window.

Clip time is frame / rate from each clip's first frame (both clips at one rate). B is
first moved to continue A (:func:`align`): its pelvis x is shifted so that B at t_to
stands where A is at t_from. The sagittal x of every trial already points along its own
direction of progression, so the heading continues with no rotation. The window has
m = round(window · rate) + 1 frames; its frame 0 is A at t_from and its last frame is B
at t_to + (m - 1) / rate.

- ``crossfade``: q(k) = (1 - w_k) A(i_a + k) + w_k B(i_b + k), w_k = k / (m - 1), both
  clips playing on through the window (what engines do by default);
- ``inertialize`` (Bollo 2018, "Inertialization: high-performance animation transitions
  in Gears of War", GDC): switch to B at once and add an offset x(t) that decays to zero,
  q(k) = B(i_b + k) + x(k / rate). Per coordinate, with the offset, its rate and its
  acceleration at the switch, x0 = A - B, v0 = A' - B', a0 = A'' - B'' (at i_a and i_b;
  the derivatives of each clip's quintic interpolating spline, :func:`clip_rates`), and
  the window T = (m - 1) / rate, x is the quintic

      x(t) = x0 + v0 t + a0 t²/2 + c3 t³ + c4 t⁴ + c5 t⁵,
      c3 = -(3 a0 T² + 12 v0 T + 20 x0) / (2 T³),
      c4 =  (3 a0 T² + 16 v0 T + 30 x0) / (2 T⁴),
      c5 = -(    a0 T² +  6 v0 T + 12 x0) / (2 T⁵),

  the one polynomial of degree five with x(0) = x0, x'(0) = v0, x''(0) = a0 and
  x(T) = x'(T) = x''(T) = 0: the output's position, velocity and acceleration are
  continuous with A at the switch and with B at the window's end. (Bollo decays the
  offset vector's length along its direction and clamps the overshoot; in the sagittal
  model every coordinate is a scalar, so each decays on its own, and with the measured
  a0 as the brief asks, with no clamp.)
"""

from __future__ import annotations

import numpy as np

from .errors import BlendError, TransitionError, WindowError

__all__ = ["TRANSITION_METHODS", "align", "clip_rates", "crossfade_transition", "inertialize",
           "inertialize_with_derivatives", "matching_time", "quintic_offset", "transition",
           "transition_frames"]


def _q(q, name) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != 9 or q.shape[0] < 2:
        raise TransitionError(f"clip {name} must be (n_frames >= 2, 9), got shape {q.shape}")
    return q


def transition_frames(n_a: int, n_b: int, rate: float, t_from: float, t_to: float,
                      window: float, *, need_a: bool = True) -> tuple[int, int, int]:
    """Validate a transition; returns (i_a, i_b, m): A's and B's frames and window frames."""
    if not rate > 0:
        raise TransitionError(f"rate must be positive, got {rate}")
    dur_a, dur_b = (n_a - 1) / rate, (n_b - 1) / rate
    if not window > 0:
        raise WindowError(f"transition window must be positive, got {window} s")
    for name, dur in (("A", dur_a), ("B", dur_b)):
        if window > dur + 0.5 / rate:
            raise WindowError(f"transition window {window:g} s is longer than clip {name} "
                              f"({dur:g} s)")
    for name, t, dur in (("A", t_from, dur_a), ("B", t_to, dur_b)):
        if not (np.isfinite(t) and -0.5 / rate <= t <= dur + 0.5 / rate):
            raise TransitionError(f"transition time {t:g} s is outside clip {name} (0..{dur:g} s)")
    i_a, i_b, m = round(t_from * rate), round(t_to * rate), round(window * rate) + 1
    if i_b + m > n_b:
        raise TransitionError(f"a {window:g} s window from {t_to:g} s runs past the end of clip B "
                              f"({dur_b:g} s)")
    if need_a and i_a + m > n_a:
        raise TransitionError(f"a {window:g} s window from {t_from:g} s runs past the end of clip A "
                              f"({dur_a:g} s)")
    return i_a, i_b, m


def align(qa, qb, i_a: int, i_b: int) -> np.ndarray:
    """B with its pelvis x shifted so that B at frame i_b stands where A is at i_a."""
    qb = np.array(qb, dtype=np.float64)
    qb[:, 0] += qa[i_a, 0] - qb[i_b, 0]
    return qb


def quintic_offset(x0, v0, a0, duration: float, t, nu: int = 0) -> np.ndarray:
    """x(t) of the module docstring (nu = 0), or its nu-th time derivative (nu = 1, 2:
    per s, per s²), for arrays x0, v0, a0 (d,) and times t (m,) in s: (m, d).

    Exactly zero (with zero rate and acceleration) from t = duration on.
    """
    x0, v0, a0 = (np.asarray(a, dtype=np.float64) for a in (x0, v0, a0))
    T = float(duration)
    t_in = np.asarray(t, dtype=np.float64)[:, None]
    t = np.clip(t_in, 0.0, T)
    c3 = -(3 * a0 * T**2 + 12 * v0 * T + 20 * x0) / (2 * T**3)
    c4 = (3 * a0 * T**2 + 16 * v0 * T + 30 * x0) / (2 * T**4)
    c5 = -(a0 * T**2 + 6 * v0 * T + 12 * x0) / (2 * T**5)
    if nu == 0:
        x = x0 + t * (v0 + t * (a0 / 2 + t * (c3 + t * (c4 + t * c5))))
    elif nu == 1:
        x = v0 + t * (a0 + t * (3 * c3 + t * (4 * c4 + t * 5 * c5)))
    elif nu == 2:
        x = a0 + t * (6 * c3 + t * (12 * c4 + t * 20 * c5))
    else:
        raise BlendError(f"quintic_offset gives derivatives 0, 1 or 2, not {nu!r}")
    return np.where(t_in >= T, 0.0, x)  # exactly zero at the end, not round-off


def clip_rates(q, rate: float, frames) -> tuple[np.ndarray, np.ndarray]:
    """A clip's rate and acceleration (per s, per s²) at ``frames``: each (len(frames), d).

    q : (n, d) at ``rate`` Hz. The derivatives of the clip's interpolating spline of
    degree 5 (not-a-knot ends; degree 3 or 1 for clips of under 6 or 4 frames): one
    smooth function through every sample, whose derivatives are the samples' to O(h⁴)
    (h = 1 / rate); central differences (np.gradient twice) are off by about h² q⁗ / 3 in
    the acceleration, a few rad/s² at 100 Hz in walking.
    """
    from scipy.interpolate import make_interp_spline

    q = np.asarray(q, dtype=np.float64)
    n = q.shape[0]
    degree = 5 if n >= 6 else 3 if n >= 4 else 1
    spline = make_interp_spline(np.arange(n, dtype=float), q, k=degree)
    frames = np.asarray(frames, dtype=float)
    return spline(frames, 1) * rate, spline(frames, 2) * rate**2


def matching_time(qa, qb, rate: float, t_from: float, window: float) -> float:
    """The time in B (s) to go into from A at ``t_from``: the frame of B, with room for the
    window after it, whose pose and velocity are nearest A's (motion matching's choice).

    The distance (ours) is the sum over the coordinates but pelvis x (where B goes is
    :func:`align`'s) of (A - B)² + (T (A' - B'))², T the window (s): the pose mismatch and
    the one the velocity mismatch builds over the window, in each coordinate's units (m
    and rad as they are: a centimetre weighs as 0.57°); pelvis x enters by its velocity,
    the walking speed. Rates from :func:`clip_rates`. No contact term: a stance leg's and a
    swing leg's hip and knee angles differ by tens of degrees.
    """
    qa, qb = _q(qa, "A"), _q(qb, "B")
    i_a, _, m = transition_frames(qa.shape[0], qb.shape[0], rate, t_from, 0.0, window,
                                  need_a=False)
    candidates = np.arange(qb.shape[0] - m + 1)
    va = clip_rates(qa, rate, [i_a])[0][0]
    vb = clip_rates(qb, rate, candidates)[0]
    pose = np.sum((qa[i_a, 1:] - qb[candidates, 1:]) ** 2, axis=1)
    speed = np.sum((window * (va - vb)) ** 2, axis=1)
    return round(float(candidates[np.argmin(pose + speed)] / rate), 9)  # s, to the ns


def inertialize_with_derivatives(qa, qb, rate: float, t_from: float, t_to: float,
                                 window: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The inertialized window and its first two time derivatives, each (m, 9).

    q = B + x (see the module docstring); q' = B' + x' and q'' = B'' + x'' (per s and s²),
    B's from its spline (:func:`clip_rates`, as are the offset's v0 and a0) and x's exact
    (the quintic's derivatives): the value and derivatives of one smooth function, which
    at t_from has A's pose and A's spline rate and acceleration, and at the window's end
    B's.
    """
    qa, qb = _q(qa, "A"), _q(qb, "B")
    i_a, i_b, m = transition_frames(qa.shape[0], qb.shape[0], rate, t_from, t_to, window,
                                    need_a=False)
    qb = align(qa, qb, i_a, i_b)
    va, aa = clip_rates(qa, rate, [i_a])
    vb, ab = clip_rates(qb, rate, np.arange(i_b, i_b + m))
    x0, v0, a0 = qa[i_a] - qb[i_b], va[0] - vb[0], aa[0] - ab[0]
    t, T = np.arange(m) / rate, (m - 1) / rate
    return tuple(b + quintic_offset(x0, v0, a0, T, t, nu)
                 for nu, b in enumerate((qb[i_b:i_b + m], vb, ab)))


def inertialize(qa, qb, rate: float, t_from: float, t_to: float, window: float) -> np.ndarray:
    """The window (m, 9) by inertialization (see the module docstring)."""
    return inertialize_with_derivatives(qa, qb, rate, t_from, t_to, window)[0]


def crossfade_transition(qa, qb, rate: float, t_from: float, t_to: float,
                         window: float) -> np.ndarray:
    """The window (m, 9) by a linear cross-fade of both clips playing on."""
    qa, qb = _q(qa, "A"), _q(qb, "B")
    i_a, i_b, m = transition_frames(qa.shape[0], qb.shape[0], rate, t_from, t_to, window)
    qb = align(qa, qb, i_a, i_b)
    w = (np.arange(m) / (m - 1))[:, None]
    return (1 - w) * qa[i_a:i_a + m] + w * qb[i_b:i_b + m]


TRANSITION_METHODS = {"crossfade": crossfade_transition, "inertialize": inertialize}


def transition(qa, qb, rate: float, t_from: float, t_to: float, window: float,
               method: str = "inertialize") -> np.ndarray:
    """Dispatch by name to one of :data:`TRANSITION_METHODS`."""
    try:
        fn = TRANSITION_METHODS[method]
    except KeyError:
        raise BlendError(f"unknown transition method {method!r}; choose one of "
                         f"{', '.join(TRANSITION_METHODS)}") from None
    return fn(qa, qb, rate, t_from, t_to, window)
