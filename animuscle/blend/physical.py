"""The physical in-between (ours): the spline corrected towards physics.

Over each gap between keys a < b the coordinates are the warm start w (the C2 spline
through the keys, :func:`animuscle.blend.inbetween.spline`) plus a correction
delta(t) = sum_i c_i N_i(t), a clamped uniform B-spline of degree 5 over the gap whose
first three and last three coefficients are zero: delta, delta' and delta'' vanish at
both keys, so the keys' poses, velocities and accelerations are the spline's and the
gaps join C2. Its N_FREE free coefficients per coordinate and gap (all gaps in one
problem) minimise, with ``scipy.optimize.least_squares`` (trust region reflective), the
sum of squares of these residuals, each made dimensionless (m g the body weight):

- torque rate and effort: the six joint moments tau from inverse dynamics with the
  top-down predicted ground reactions (:func:`animuscle.skeleton.contact.predict_ground_reactions`,
  smooth sharing, on the contacts below), W_RATE · Δtau · rate / (m g) per frame pair and
  W_EFFORT · tau / (m g) per frame;
- no sliding: W_SLIP · (floor slip, :func:`animuscle.blend.metrics.floor_slip`, m) per
  frame pair at which a foot is in contact;
- no penetration: W_FLOOR · max(0, floor - y) (m) of every heel and toe point;
- plausible ground reaction, from the whole-body balance F = (F_x, F_y) (the total force
  the motion needs) and its centre of pressure c: with a foot in contact,
  W_FORCE · max(0, -F_y) / (m g) (the floor only pushes), W_FORCE · max(0, |F_x| - μ F_y)
  / (m g) (friction cone, μ = :data:`animuscle.blend.metrics.FRICTION`), and W_COP · the
  distance (m) of c outside the support (the span of the feet in contact, from the
  heel's contact area to the hallux). Frames with neither foot in contact get no
  ground-reaction penalty: flight would need F = 0 (a W_FORCE · |F| / (m g) residual),
  which is not there yet (walking has no flight phase);
- joint limits: W_LIMIT · the angle (rad) outside :data:`JOINT_LIMITS`;
- a pull towards the warm start, W_PRIOR · delta (m or rad).

Velocities and accelerations are analytic (the spline's derivatives plus the basis
functions' derivatives). The Jacobian is by forward differences; each residual depends
only on its own gap's coefficients, so one column of every gap is perturbed at once, and
the 9 · N_FREE perturbed trajectories and the unperturbed one go through the residuals
(and the C++ inverse dynamics) in one batched call per Jacobian, however many gaps there
are. The trust-region steps are solved by LSMR, held to LSMR_ITERATIONS.

Contacts come from the keys (:func:`key_contacts`), never from the frames left out: the
trial's event detector run on the warm start, and a foot in contact at both keys of a
gap shorter than STEP_TIME stays in contact throughout (no step fits in it).

The weights, N_FREE, STEP_TIME and the joint limits are our choices (module constants).
"""

from __future__ import annotations

import itertools

import numpy as np

from ..bspline import basis_functions, clamped_uniform_knots
from ..skeleton import inverse_dynamics, segment_kinematics
from ..skeleton.contact import HEEL_MARKER_BEHIND_SOLE, TOE_MARKER_BEHIND_HALLUX
from ..skeleton.dynamics import Wrench
from .errors import BlendError
from .inbetween import check_keys, spline
from .metrics import FRICTION, _phases, floor_slip

__all__ = ["JOINT_LIMITS", "STEP_TIME", "correct_gaps", "hold_over_short_gaps", "key_contacts", "physical",
           "warm_start"]

DEGREE = 5
N_FREE = 5
MIN_GAP = 6  # frames: shorter gaps keep the spline (too few frames to correct)
LSMR_ITERATIONS = 60  # per trust-region step: the steps need not be exact, the gaps are separate
STEP_TIME = 0.3  # s: no step (lift-off, swing, strike) fits in a shorter gap
# Hip, knee, ankle (rad, our sign conventions: flexion and dorsiflexion positive), generous
# bounds around the normal adult ranges of motion (Soucie et al. 2011, Haemophilia 17:500):
# the markers' zero for the ankle is the heel-to-toe line, a few degrees off anatomical.
JOINT_LIMITS = np.radians([[-30.0, 125.0], [-10.0, 150.0], [-60.0, 40.0]])
W_RATE, W_EFFORT, W_SLIP, W_FLOOR, W_PRIOR = 0.1, 0.02, 3000.0, 3000.0, 3.0
W_FORCE, W_COP, W_LIMIT = 10.0, 100.0, 100.0


def _gap_basis(m: int) -> np.ndarray:
    """(3, m, N_FREE): the free basis functions and their first two derivatives per frame."""
    n_coef = N_FREE + 6
    knots = clamped_uniform_knots(n_coef, DEGREE, 0.0, float(m - 1))
    span, vals = basis_functions(knots, DEGREE, np.arange(m, dtype=float), 2)
    out = np.zeros((3, m, n_coef))
    for d in range(3):
        for j in range(DEGREE + 1):
            out[d, np.arange(m), span - DEGREE + j] += vals[:, d, j]
    return out[:, :, 3:-3]


def key_contacts(model, warm, keys, rate: float) -> np.ndarray:
    """(m, 2) bool: the contacts the keys imply over the warm start's frames.

    warm : (m, 9) the warm start over keys[0]..keys[-1]; keys : their frame indices
    (keys[0] is warm's frame 0). The trial's own event detector
    (:func:`animuscle.skeleton.contact.detect_contacts`: Zeni 2008 and the heel's landing)
    on the warm start; then a foot in contact at both keys of a gap shorter than
    STEP_TIME stays in contact throughout it (no step fits in the gap).
    """
    from ..skeleton.contact import detect_contacts

    detected = detect_contacts(model, segment_kinematics(model, warm), warm, rate).contact
    return hold_over_short_gaps(detected, np.asarray(keys) - keys[0], rate)


def hold_over_short_gaps(contact, keys, rate: float) -> np.ndarray:
    """contact (m, 2) with every foot in contact at both keys of a gap shorter than
    STEP_TIME kept in contact over the whole gap; keys index contact's frames."""
    out = np.array(contact, dtype=bool)
    for a, b in itertools.pairwise(keys):
        if (b - a) / rate < STEP_TIME:
            out[a:b + 1] |= out[a] & out[b]
    return out


def _support_distance(contact, heel, toe, cop_x) -> np.ndarray:
    """(..., n) m: how far the total centre of pressure lies outside the feet in contact.

    contact : (n, 2); heel, toe : (..., n, 2, 2) the feet's points; cop_x : (..., n)."""
    along = np.sign(toe[..., 0] - heel[..., 0])
    back = np.where(contact, heel[..., 0] + HEEL_MARKER_BEHIND_SOLE * along, np.nan)
    front = np.where(contact, toe[..., 0] + TOE_MARKER_BEHIND_HALLUX * along, np.nan)
    where = np.broadcast_to(contact, back.shape)
    lo = np.fmin(back, front).min(-1, initial=np.inf, where=where)
    hi = np.fmax(back, front).max(-1, initial=-np.inf, where=where)
    with np.errstate(invalid="ignore"):
        d = np.clip(lo - cop_x, 0.0, None) + np.clip(cop_x - hi, 0.0, None)
    return np.where(contact.any(-1) & np.isfinite(cop_x), d, 0.0)


def correct_gaps(model, warm, warm_d, warm_dd, gaps, contact, rate: float, floor: float,
                 max_nfev: int = 30, jacobian: str = "batched") -> np.ndarray:
    """The warm start corrected over ``gaps`` (see the module docstring); returns (m, 9).

    warm, warm_d, warm_dd : (m, 9) the warm start and its first two time derivatives
    (per s); gaps : (a, b) frame pairs into warm (those with b - a < MIN_GAP stay as they
    are); contact : (m, 2) bool;
    jacobian : "batched" (one call over all perturbed trajectories per Jacobian) or
    "scipy" (scipy's own sparse finite differences, one call per perturbation: the
    benchmark's peer: the same problem and steps, scipy's own column order).
    """
    from scipy.optimize import least_squares
    from scipy.sparse import csr_matrix

    from ..skeleton.contact import foot_points, predict_ground_reactions

    m = warm.shape[0]
    weight = model.body_mass * model.gravity
    gaps = [(int(a), int(b)) for a, b in gaps if b - a >= MIN_GAP]
    if not gaps:
        return warm.copy()
    # One global basis: columns gap-major, N_FREE per gap.
    G = np.zeros((3, m, N_FREE * len(gaps)))
    frame_gap = np.full(m, -1)  # the gap whose interior holds the frame (keys: none)
    pair_gap = np.full(m - 1, -1)  # the gap holding the frame pair (f, f + 1)
    for g, (a, b) in enumerate(gaps):
        G[:, a:b + 1, g * N_FREE:(g + 1) * N_FREE] = _gap_basis(b - a + 1)
        frame_gap[a + 1:b] = g
        pair_gap[a:b] = g
    G[1] *= rate
    G[2] *= rate**2
    phases = _phases(contact)
    pair_contact = contact[:-1] & contact[1:]
    in_contact = contact.any(1)
    lo, hi = np.tile(JOINT_LIMITS[:, 0], 2), np.tile(JOINT_LIMITS[:, 1], 2)

    def residuals(x):
        """(B, n_res) residuals of B parameter vectors x (B, n_x) in one batched pass."""
        c = x.reshape(x.shape[0], -1, 9)
        delta = G[0] @ c  # (B, m, 9)
        q, qd, qdd = warm + delta, warm_d + G[1] @ c, warm_dd + G[2] @ c
        def flat(a):  # (B, m, ...) -> (B m, ...): every frame of the batch in one call
            return a.reshape((-1,) + a.shape[2:])

        kin = segment_kinematics(model, flat(q), flat(qd), flat(qdd))
        grf = predict_ground_reactions(model, q, qd, qdd, phases, "smooth", floor=floor, kin=kin)
        loads = {name: Wrench(flat(grf.force[:, :, s]), flat(grf.foot_cop[:, :, s]))
                 for s, name in enumerate(("foot_r", "foot_l"))}
        tau = inverse_dynamics(model, flat(q), flat(qd), flat(qdd), loads)[:, 3:]
        tau = tau.reshape(q.shape[:2] + (6,)) / weight
        total = grf.force.sum(2) / weight  # (B, m, 2)
        heel, toe = (p.reshape(q.shape[:2] + (2, 2)) for p in foot_points(model, kin))
        y = np.stack([heel[..., 1], toe[..., 1]], -1)  # (B, m, side, point)
        cone = np.abs(total[..., 0]) - FRICTION * total[..., 1]
        support = _support_distance(contact, heel, toe, grf.cop[..., 0])
        size = q.shape[0]
        return np.concatenate([
            (np.diff(tau, axis=1) * (rate * W_RATE)).reshape(size, -1),
            (tau * W_EFFORT).reshape(size, -1),
            (floor_slip(model, q, floor, kin) * pair_contact * W_SLIP).reshape(size, -1),
            (np.clip(floor - y, 0.0, None) * W_FLOOR).reshape(size, -1),
            np.clip(-total[..., 1], 0.0, None) * in_contact * W_FORCE,
            np.clip(cone, 0.0, None) * in_contact * W_FORCE,
            support * W_COP,
            ((np.clip(lo - q[..., 3:], 0.0, None) + np.clip(q[..., 3:] - hi, 0.0, None))
             * W_LIMIT).reshape(size, -1),
            (delta * W_PRIOR).reshape(size, -1),
        ], axis=1)

    # Which gap each residual row belongs to, in the order above (-1: none).
    row_gap = np.concatenate([np.repeat(pair_gap, 6), np.repeat(frame_gap, 6), np.repeat(pair_gap, 2),
                              np.repeat(frame_gap, 4), frame_gap, frame_gap, frame_gap,
                              np.repeat(frame_gap, 6), np.repeat(frame_gap, 9)])
    per_gap = 9 * N_FREE
    n_x = per_gap * len(gaps)
    x_gap = np.arange(n_x) // per_gap  # x is c (N_FREE n_gaps, 9) raveled, gap-major
    rows, cols = np.nonzero(row_gap[:, None] == x_gap[None, :])
    step = 1e-6

    def batched_jacobian(x):
        """Forward differences, one column of every gap perturbed at once: residuals of
        different gaps never share a coefficient (the block sparsity)."""
        trial = np.repeat(x[None], per_gap + 1, axis=0)
        for j in range(per_gap):
            trial[j + 1, j::per_gap] += step
        r = residuals(trial)
        local = cols % per_gap
        vals = (r[local + 1, rows] - r[0, rows]) / step
        return csr_matrix((vals, (rows, cols)), shape=(row_gap.size, n_x))

    if jacobian == "batched":
        options = {"jac": batched_jacobian}
    elif jacobian == "scipy":
        options = {"jac_sparsity": csr_matrix((np.ones(rows.size), (rows, cols)), shape=(row_gap.size, n_x)),
                   "diff_step": step}
    else:
        raise BlendError(f"jacobian must be 'batched' or 'scipy', got {jacobian!r}")
    sol = least_squares(lambda x: residuals(x[None])[0], np.zeros(n_x), method="trf",
                        x_scale=0.01, max_nfev=max_nfev, tr_options={"maxiter": LSMR_ITERATIONS}, **options)
    return warm + G[0] @ sol.x.reshape(-1, 9)


def warm_start(q, keys, rate: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The C2 spline through the keys and its first two time derivatives (per s), each
    (keys[-1] - keys[0] + 1, 9) over frames keys[0]..keys[-1] (a line for two keys)."""
    from scipy.interpolate import CubicSpline

    q = np.asarray(q, dtype=np.float64)
    k = check_keys(keys, q.shape[0])
    warm = spline(q, k)
    if k.size == 2:
        warm_d = np.broadcast_to((q[k[1]] - q[k[0]]) * rate / (k[1] - k[0]), warm.shape).copy()
        return warm, warm_d, np.zeros_like(warm)
    cs = CubicSpline(k.astype(float), q[k], axis=0, bc_type="not-a-knot")
    frames = np.arange(k[0], k[-1] + 1, dtype=float)
    return warm, cs(frames, 1) * rate, cs(frames, 2) * rate**2


def physical(model, q, keys, rate: float, floor: float) -> np.ndarray:
    """The physical in-between over frames keys[0]..keys[-1] (see the module docstring).

    q : (n, 9) the trial (only the key rows are read); rate : Hz; floor : m.
    """
    k = check_keys(keys, np.shape(q)[0])
    warm, warm_d, warm_dd = warm_start(q, k, rate)
    contact = key_contacts(model, warm, k, rate)
    return correct_gaps(model, warm, warm_d, warm_dd, itertools.pairwise(k - k[0]), contact,
                        rate, floor)
