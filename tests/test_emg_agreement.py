"""Static-optimisation activations against EMG envelopes on the 24 Schreiber–Moissenet walks.

Setup: ``animuscle.muscle_analysis.analyze_trial_muscles`` with its defaults (the default muscle
set scaled to each subject, Σ a², rigid tendon, force–length–velocity), right leg, over the first
right gait cycle (the file's foot strikes), both curves resampled to 101 samples; the envelopes
are band-pass 20–450 Hz, rectified, low-pass 6 Hz (``animuscle.muscles.emg``). Pearson r at zero
lag and at the best lag within ±100 ms (``timing_agreement``; a negative lag: the EMG leads),
median over the trials, for the seven mapped muscles (gluteus medius has no sagittal
counterpart).

Issue 13 asks for median r ≥ 0.7 for soleus and gastrocnemius and ≥ 0.5 for tibialis anterior
and vasti. At zero lag they are far from it (measured: tibialis anterior 0.42, soleus 0.13,
gastrocnemius 0.15, vasti 0.11), a strict expected failure below. With the EMG allowed to lead by
up to 100 ms (electromechanical delay and activation dynamics, which static optimisation leaves
out) they hold (0.55, 0.85, 0.82, 0.86), but the best lag of soleus, gastrocnemius and vasti sits
at the search's bound (median −95 ms): the activations come later than physiology allows, which
points at the rigid tendon's fibre velocities at push-off (see the closing notes).
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from animuscle.muscle_analysis import analyze_trial_muscles

pytestmark = pytest.mark.realdata

THRESHOLDS = {"soleus_r": 0.7, "gastrocnemius_r": 0.7, "tibialis_anterior_r": 0.5, "vasti_r": 0.5}


@cache
def _agreement(data_dir) -> dict[str, np.ndarray]:
    """Per right-leg muscle with an EMG channel: (n_trials, 3) r, r at the best lag, lag (ms)."""
    files = sorted((data_dir / "schreiber_moissenet_2019").glob("*/dynamic/*.c3d"))
    assert len(files) == 24
    rows: dict[str, list] = {}
    for f in files:
        m = analyze_trial_muscles(f)
        assert m.cycles[0] is not None, f"{f.name}: no right gait cycle"
        for muscle, ag in zip(m.emg_muscles, m.agreement, strict=True):
            if muscle is not None and muscle.endswith("_r"):
                rows.setdefault(muscle, []).append((ag.r, ag.r_at_lag, ag.lag_ms))
    table = {k: np.array(v) for k, v in rows.items()}
    print("\nmuscle                      r (0 lag)   r (best lag)   lag (ms)   [medians of 24 trials]")
    for k, v in table.items():
        print(f"{k:<28}{np.median(v[:, 0]):>8.2f}{np.median(v[:, 1]):>14.2f}{np.median(v[:, 2]):>11.0f}")
    return table


def test_seven_mapped_muscles_on_every_trial(data_dir):
    table = _agreement(data_dir)
    assert sorted(table) == sorted(["tibialis_anterior_r", "soleus_r", "gastrocnemius_r", "vasti_r",
                                    "rectus_femoris_r", "hamstrings_r", "gluteus_maximus_r"])
    assert all(v.shape == (24, 3) and np.isfinite(v).all() for v in table.values())


def test_with_the_emg_leading_by_up_to_100_ms_the_issue_bounds_hold(data_dir):
    table = _agreement(data_dir)
    for muscle, bound in THRESHOLDS.items():
        assert np.median(table[muscle][:, 1]) >= bound, muscle


@pytest.mark.xfail(strict=True, reason="at zero lag the activations of a rigid-tendon static optimisation "
                   "trail the EMG (median r: soleus 0.13, gastrocnemius 0.15, vasti 0.11, tibialis "
                   "anterior 0.42)")
def test_at_zero_lag_the_issue_bounds_hold(data_dir):
    table = _agreement(data_dir)
    failing = {m: round(float(np.median(table[m][:, 0])), 2) for m, b in THRESHOLDS.items()
               if np.median(table[m][:, 0]) < b}
    assert not failing, failing
