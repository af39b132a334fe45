"""Inverse dynamics on OpenSim's own example walk, against OpenSim 4.6's InverseDynamicsTool.

Setup (gait10dof18musc, OpenSim's ``Pipelines/Gait10dof18musc``):

- model ``subject01.osim`` (the one its ``ID/walk_Setup_ID.xml`` names), motion
  ``IK/subject01_walk_IK.mot`` (151 frames at 60 Hz, degrees), external loads
  ``ExperimentalData/subject01_walk_grf.xml`` with its ``subject01_walk_grf.mot`` (600 Hz);
  muscles excluded, time range the whole motion, as in the setup file.
- Filter: the setup file low-passes the coordinates at 6 Hz inside the tool. So that both sides
  differentiate the same samples, the test filters once with OpenSim's own ``Storage.pad`` +
  ``lowpassIIR(6)`` (what the tool does), writes that motion to a temporary folder, and runs the
  tool on it with no further filtering (``lowpass_cutoff_frequency_for_coordinates = -1``);
  animuscle reads the same file. The exactness test uses the unfiltered motion on both sides.
- Both sides differentiate with the natural quintic interpolating spline (OpenSim's GCVSplineSet
  of degree 5, zero error variance) and interpolate the 600 Hz loads at the motion's times with
  the natural cubic spline (OpenSim's ExternalForce).
- Signs: OpenSim's knee_angle is negative in flexion (the motion's knee angles run from about -5°
  to -70°); animuscle's knee flexion is its negative, and the generalised forces map with the same
  sign (tau_osim = sign·tau), which :func:`opensim_generalized_forces` applies.

What the SagittalModel carries and what it cannot (see :mod:`animuscle.io.osim_skeleton`): the
knee's translation as a function of the knee angle is carried (a moving joint); the lumbar joint
is not (torso held at lumbar extension 0 in the HAT). Two tests:

1. exactness: on a copy of the model whose knee translations are constants (the same values at
   knee angle 0), every hip, knee and ankle moment agrees with OpenSim to 1e-6 of its peak with
   the motion's moving lumbar joint (a tree: the torso does not enter the leg moments), and, with
   the lumbar column of the motion held at 0 (a rigid HAT on both sides), so do the pelvis
   residuals;
2. the issue's goal on the original model (knee translation following the knee angle), on the
   motion filtered as the setup file does: each hip, knee and ankle moment within 1 % of its peak
   (the assertion is 1e-6 of the peak, what the moving knee reaches; the test prints the
   errors). Freezing the knee at knee angle 0 instead missed the goal: hip 14.8 % / 16.2 %,
   knee 6.4 % / 6.8 %, ankle 3.5 % / 2.7 % of the peak, right / left.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import replace

import numpy as np
import opensim
import pytest

from animuscle.io.opensim_storage import (
    Storage,
    read_external_loads,
    read_storage,
    write_storage,
)
from animuscle.io.osim import read_osim
from animuscle.io.osim_skeleton import (
    inverse_dynamics_of_motion,
    sagittal_model_from_osim,
)

opensim.Logger.removeFileSink()  # OpenSim would otherwise write opensim.log into the working folder
opensim.Logger.setLevelString("warn")

pytestmark = pytest.mark.realdata

LEG = ("hip_flexion_r", "knee_angle_r", "ankle_angle_r", "hip_flexion_l", "knee_angle_l", "ankle_angle_l")
PELVIS = ("pelvis_tilt", "pelvis_tx", "pelvis_ty")


@pytest.fixture(scope="module")
def walk(data_dir):
    return data_dir / "opensim_models" / "Gait10dof18musc"


def _run_id_tool(model_file, motion_file, walk, out_dir, name) -> Storage:
    """OpenSim's InverseDynamicsTool as walk_Setup_ID.xml sets it up, without its filter."""
    tool = opensim.InverseDynamicsTool()
    tool.setModelFileName(str(model_file))
    tool.setCoordinatesFileName(str(motion_file))
    tool.setExternalLoadsFileName(str(walk / "ExperimentalData" / "subject01_walk_grf.xml"))
    tool.setLowpassCutoffFrequency(-1.0)
    tool.setStartTime(-1.0)
    tool.setEndTime(3.0)
    excluded = opensim.ArrayStr()
    excluded.append("Muscles")
    tool.setExcludedForces(excluded)
    tool.setResultsDir(str(out_dir))
    tool.setOutputGenForceFileName(name)
    assert tool.run()
    return read_storage(out_dir / name)


def _knee_translations_constant(walk, out, knee_angle=0.0):
    """A copy of subject01.osim whose knee translations are constants: their values at
    ``knee_angle``, computed by OpenSim from the original functions."""
    model = opensim.Model(str(walk / "subject01.osim"))
    tree = ET.parse(walk / "subject01.osim")
    for side in "rl":
        knee = opensim.CustomJoint.safeDownCast(model.getJointSet().get(f"knee_{side}"))
        transform = knee.getSpatialTransform()
        joint = next(e for e in tree.getroot().iter("CustomJoint") if e.get("name") == f"knee_{side}")
        for index, axis_name in ((3, "translation1"), (4, "translation2")):
            value = transform.getTransformAxis(index).getFunction().calcValue(opensim.Vector(1, knee_angle))
            axis = next(t for t in joint.iter("TransformAxis") if t.get("name") == axis_name)
            multiplier = axis.find("MultiplierFunction")
            scale = float(multiplier.find("scale").text)
            function = multiplier.find("function")
            for child in list(function):
                function.remove(child)
            ET.SubElement(ET.SubElement(function, "Constant"), "value").text = repr(value / scale)
            axis.find("coordinates").text = ""
    tree.write(out, xml_declaration=True, encoding="UTF-8")
    return out


def _errors(ours: Storage, theirs: Storage, coordinates):
    """Per coordinate: max |ours - OpenSim| / max |OpenSim| (fraction of the peak)."""
    out = {}
    for name in coordinates:
        label = f"{name}_{'force' if name in ('pelvis_tx', 'pelvis_ty') else 'moment'}"
        np.testing.assert_allclose(ours.time, theirs.time, atol=1e-7)
        ref = theirs.column(label)
        out[name] = float(np.abs(ours.column(label) - ref).max() / np.abs(ref).max())
    return out


def _table(errors):
    return ", ".join(f"{k} {100 * v:.2g} %" for k, v in errors.items())


def _animuscle(model_file, motion_file, walk):
    imp = sagittal_model_from_osim(read_osim(model_file))
    loads = read_external_loads(walk / "ExperimentalData" / "subject01_walk_grf.xml")
    return imp, inverse_dynamics_of_motion(imp, read_storage(motion_file), loads)


def test_exact_on_a_model_the_skeleton_can_carry(walk, tmp_path):
    model = _knee_translations_constant(walk, tmp_path / "subject01_fixed_knee.osim")
    motion = walk / "IK" / "subject01_walk_IK.mot"
    imp, ours = _animuscle(model, motion, walk)
    assert imp.held == ("lumbar_extension",) and imp.moving_joints == ()
    theirs = _run_id_tool(model, motion, walk, tmp_path, "id_moving_lumbar.sto")
    errors = _errors(ours, theirs, LEG)
    assert max(errors.values()) < 1e-6, _table(errors)

    # lumbar held at the pose's 0 in the motion too: a rigid HAT on both sides
    raw = read_storage(motion)
    data = raw.data.copy()
    data[:, raw.labels.index("lumbar_extension")] = 0.0
    rigid = write_storage(tmp_path / "walk_rigid_torso.mot",
                          Storage(raw.time, raw.labels, data, raw.in_degrees, raw.name, raw.header))
    _, ours = _animuscle(model, rigid, walk)
    theirs = _run_id_tool(model, rigid, walk, tmp_path, "id_rigid_torso.sto")
    errors = _errors(ours, theirs, LEG + PELVIS)
    assert max(errors.values()) < 1e-6, _table(errors)


def _filtered_as_the_setup_file(walk, tmp_path):
    storage = opensim.Storage(str(walk / "IK" / "subject01_walk_IK.mot"))
    storage.pad(storage.getSize() // 2)
    storage.lowpassIIR(6.0)
    storage.crop(0.0, 2.5)
    storage.printResult(storage, "walk_ik_6hz", str(tmp_path), -1.0, ".mot")
    return tmp_path / "walk_ik_6hz.mot"


def test_within_one_percent_of_peak_on_the_original_model(walk, tmp_path):
    motion = _filtered_as_the_setup_file(walk, tmp_path)
    imp, ours = _animuscle(walk / "subject01.osim", motion, walk)
    assert imp.moving_joints == ("knee_r", "knee_l")
    theirs = _run_id_tool(walk / "subject01.osim", motion, walk, tmp_path, "id.sto")
    errors = _errors(ours, theirs, LEG)
    print("animuscle against OpenSim's ID tool, max |error| / peak:", _table(errors))
    assert max(errors.values()) <= 0.01, _table(errors)
    assert max(errors.values()) < 1e-6, _table(errors)
    # negative control: the same model with its knees held at knee angle 0 misses the goal
    frozen = replace(imp, model=replace(imp.model, moving_joints=()), moving_joints=())
    loads = read_external_loads(walk / "ExperimentalData" / "subject01_walk_grf.xml")
    errors = _errors(inverse_dynamics_of_motion(frozen, read_storage(motion), loads), theirs, LEG)
    print("knees frozen at knee angle 0:", _table(errors))
    assert errors["hip_flexion_r"] > 0.1 and errors["knee_angle_r"] > 0.05, _table(errors)
