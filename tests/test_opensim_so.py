"""``animuscle muscles`` on OpenSim's example walk against OpenSim 4.6's Static Optimization
(issue 13's "what it must show"; OpenSim is the test-only peer).

Setup, the same on both sides:

- model: gait10dof18musc's ``subject01.osim`` (the scaled model OpenSim's walk pipeline uses),
  18 Millard2012EquilibriumMuscle muscles; motion ``IK/subject01_walk_IK.mot`` (151 frames at
  60 Hz, 0-2.5 s) low-passed once at 6 Hz by OpenSim's own ``Storage.pad`` + ``lowpassIIR``
  (what its tools do with ``lowpass_cutoff_frequency_for_coordinates = 6``), written to a
  temporary file that both read, neither filtering again; external loads
  ``ExperimentalData/subject01_walk_grf.xml`` with its GRF .mot.
- OpenSim: AnalyzeTool with a StaticOptimization analysis, activation exponent 2 (Σ a²),
  ``use_muscle_physiology`` on (force-length-velocity), tendons rigid (OpenSim's static
  optimisation always is), the model's forces plus one CoordinateActuator per coordinate
  (10: pelvis, hips, knees, ankles, lumbar) of optimal force 1 N·m (1 N for the pelvis
  translations) with unbounded controls, so that the muscles, not the reserves, carry the
  moments; activations bounded below by the muscles' ``minimum_activation`` (0.01).
- animuscle: ``animuscle muscles --osim ... --motion ... --external-loads ...`` with its
  defaults, which pose the same problem (Σ a², rigid tendon, F_a as OpenSim's
  ``calcInextensibleTendonActiveFiberForce``, passive force left out as OpenSim does, 1 N·m
  reserves on the six leg coordinates; the pelvis and lumbar rows have no muscle moment arm,
  so their reserves do not change the muscles' answer). Its moments come from its own
  inverse dynamics of the motion (OpenSim's quintic spline for q̇, q̈), its moment arms
  from its own paths on the model's kinematic tree.

The knee: ``subject01.osim``'s knee translates with the knee angle (about 1 cm over the
walk); animuscle's inverse dynamics carries it (a MovingJoint of the SagittalModel,
:mod:`animuscle.io.osim_skeleton`) and its muscle paths follow the model's own knee, so the
comparison is on the original model.

The per-muscle figures are printed (``pytest -s``) and carried in the assertion messages.
"""

from __future__ import annotations

import numpy as np
import pytest
from opensim_walk import (
    LOADS,
    MODEL,
    WALK,
    filtered_motion,
    opensim_static_optimization,
    read_sto,
)

from animuscle.cli import main

pytestmark = pytest.mark.realdata

MIN_R, MAX_PEAK_DIFFERENCE = 0.95, 0.05


def _compare(model, walk, tmp_path, capsys):
    motion = filtered_motion(walk, tmp_path)
    labels, theirs = opensim_static_optimization(model, motion, walk / LOADS, tmp_path)
    out = tmp_path / "animuscle"
    assert main(["muscles", "--osim", str(model), "--motion", str(motion), "--external-loads",
                 str(walk / LOADS), "-o", str(out), "--quiet", "--no-plots"]) == 0
    ours_labels, ours = read_sto(out / f"{motion.stem}_activations.sto")
    np.testing.assert_allclose(ours[:, 0], theirs[:, 0], atol=1e-6)     # the same frames
    muscles = ours_labels[1:]
    assert len(muscles) == 18 and set(muscles) <= set(labels)
    rows = {}
    for k, name in enumerate(muscles, start=1):
        a, b = theirs[:, labels.index(name)], ours[:, k]
        rows[name] = (float(np.corrcoef(a, b)[0, 1]), float(b.max() - a.max()),
                      float(np.abs(b - a).max()))
    table = "\n".join(f"{m:13s} r {r:.4f}  peak ours - OpenSim {d:+.3f}  max |Δa| {e:.3f}"
                      for m, (r, d, e) in rows.items())
    with capsys.disabled():
        print(f"\n{model.name}: animuscle vs OpenSim Static Optimization, per muscle\n{table}")
    return rows, table


def test_static_optimization_matches_opensim(data_dir, tmp_path, capsys):
    walk = (data_dir / WALK).resolve()  # OpenSim resolves the loads' data file from its own folder
    rows, table = _compare(walk / MODEL, walk, tmp_path, capsys)
    assert min(r for r, _, _ in rows.values()) >= MIN_R, table
    assert max(abs(d) for _, d, _ in rows.values()) <= MAX_PEAK_DIFFERENCE, table
