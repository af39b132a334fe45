"""The sagittal importer's bookkeeping and its bad input (the dynamics are checked against OpenSim
in tests/test_opensim_id.py).

Oracles: the .osim file's own numbers (total mass, joint offsets), and OpenSim 4.6's joint
positions and velocities at a pose with every angle non-zero (``Frame.getPositionInGround``,
``getVelocityInGround``), for the joint points the SagittalModel places, the knees moving with
their angles.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import replace

import numpy as np
import pytest

from animuscle.errors import OsimError, StorageError
from animuscle.io.opensim_storage import (
    Storage,
    read_external_loads,
    read_storage,
    write_storage,
)
from animuscle.io.osim import read_osim
from animuscle.io.osim_skeleton import (
    external_wrenches,
    motion_coordinates,
    sagittal_model_from_osim,
)
from animuscle.skeleton.model import segment_kinematics

pytestmark = pytest.mark.realdata


@pytest.fixture(scope="module")
def walk(data_dir):
    return data_dir / "opensim_models" / "Gait10dof18musc"


@pytest.fixture(scope="module")
def imported(walk):
    return sagittal_model_from_osim(read_osim(walk / "subject01.osim"))


def test_mapping_and_mass(imported, walk):
    imp = imported
    assert imp.osim_coordinates == ("pelvis_tx", "pelvis_ty", "pelvis_tilt", "hip_flexion_r", "knee_angle_r",
                                    "ankle_angle_r", "hip_flexion_l", "knee_angle_l", "ankle_angle_l")
    np.testing.assert_array_equal(imp.sign, [1, 1, 1, 1, -1, 1, 1, -1, 1])
    assert imp.segment_bodies[0] == ("pelvis", "torso")
    assert imp.segment_bodies[3] == ("talus_r", "calcn_r", "toes_r")
    assert imp.held == ("lumbar_extension",) and imp.moving_joints == ("knee_r", "knee_l")
    assert [(m.segment, m.coordinate, m.scale) for m in imp.model.moving_joints] == [
        ("shank_r", "knee_flexion_r", -1.0), ("shank_l", "knee_flexion_l", -1.0)]
    root = ET.parse(walk / "subject01.osim").getroot()
    total = sum(float(b.find("mass").text) for b in root.iter("Body"))
    assert imp.model.body_mass == pytest.approx(total, rel=1e-14)
    assert imp.model.gravity == pytest.approx(9.80665)


def test_joint_points_where_opensim_puts_them(imported, walk):
    """At a pose with every angle non-zero, the hip, knee and ankle centres in ground and their
    velocities agree with OpenSim's, the knees translating with their angles (moving joints)."""
    import opensim
    opensim.Logger.removeFileSink()
    opensim.Logger.setLevelString("warn")
    model = opensim.Model(str(walk / "subject01.osim"))
    state = model.initSystem()
    pose = {"pelvis_tx": 0.3, "pelvis_ty": 0.9, "pelvis_tilt": 0.2, "hip_flexion_r": 0.5,
            "knee_angle_r": -1.1, "ankle_angle_r": 0.25, "hip_flexion_l": -0.3, "knee_angle_l": -0.4,
            "ankle_angle_l": -0.2}
    speed = {"pelvis_tx": 1.2, "pelvis_ty": -0.1, "pelvis_tilt": 0.4, "hip_flexion_r": -2.0,
             "knee_angle_r": 5.0, "ankle_angle_r": 1.5, "hip_flexion_l": 1.0, "knee_angle_l": -4.0,
             "ankle_angle_l": 0.7}
    for name, value in pose.items():
        model.getCoordinateSet().get(name).setValue(state, value)
        model.getCoordinateSet().get(name).setSpeedValue(state, speed[name])
    model.realizeVelocity(state)
    q = np.array([pose[n] for n in imported.osim_coordinates]) * imported.sign
    qd = np.array([speed[n] for n in imported.osim_coordinates]) * imported.sign
    kin = segment_kinematics(imported.model, q, qd)
    joints = ("hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l")
    for seg, joint in enumerate(joints, start=1):
        frame = model.getJointSet().get(joint).getChildFrame()
        where = frame.getPositionInGround(state).to_numpy()
        np.testing.assert_allclose(kin.origin[0, seg], where[:2], atol=1e-12, err_msg=joint)
        velocity = frame.getVelocityInGround(state).get(1).to_numpy()
        np.testing.assert_allclose(kin.origin_vel[0, seg], velocity[:2], atol=1e-12, err_msg=joint)


def _edited(walk, tmp_path, edit):
    tree = ET.parse(walk / "subject01.osim")
    edit(tree.getroot())
    out = tmp_path / "edited.osim"
    tree.write(out, xml_declaration=True, encoding="UTF-8")
    return out


def _frame(root, joint, frame):
    j = next(e for e in root.iter() if e.get("name") == joint and e.tag.endswith("Joint"))
    return next(f for f in j.iter("PhysicalOffsetFrame") if f.get("name") == frame)


def test_non_sagittal_models_are_refused(walk, tmp_path, data_dir):
    def tilt_hip(root):
        _frame(root, "hip_r", "pelvis_offset").find("orientation").text = "0.3 0 0"

    with pytest.raises(OsimError, match=r"edited\.osim: joint 'hip_r' parent frame is rotated out of the "
                                        r"sagittal plane"):
        sagittal_model_from_osim(read_osim(_edited(walk, tmp_path, tilt_hip)))

    gait2392 = data_dir / "opensim_models" / "Gait2392_Simbody" / "subject01_simbody.osim"
    with pytest.raises(OsimError, match=r"subject01_simbody\.osim: joint 'ground_pelvis', axis 'rotation2': "
                                        r"coordinate 'pelvis_list' turns about \[1\.0, 0\.0, 0\.0\]"):
        sagittal_model_from_osim(read_osim(gait2392))


def test_rotated_leg_joint_frames_are_refused(walk, tmp_path):
    def turn_knee(root):
        _frame(root, "knee_l", "femur_l_offset").find("orientation").text = "0 0 0.1"

    with pytest.raises(OsimError, match=r"joint 'knee_l': its frames are rotated about z"):
        sagittal_model_from_osim(read_osim(_edited(walk, tmp_path, turn_knee)))


def test_leg_translation_driven_by_another_coordinate_is_refused(walk):
    """The reader refuses an axis driven by a coordinate its joint does not own; a model built in
    code may still couple the knee's translation to the hip, which the importer refuses."""
    osim = read_osim(walk / "subject01.osim")
    joints = []
    for joint in osim.joints:
        if joint.name == "knee_r":
            joint = replace(joint, transform=tuple(
                replace(a, coordinate="hip_flexion_r") if a.name == "translation1" else a
                for a in joint.transform))
        joints.append(joint)
    with pytest.raises(OsimError, match=r"subject01\.osim: joint 'knee_r': a translation driven by "
                                        r"hip_flexion_r; a leg joint's translations may follow its "
                                        r"own coordinate 'knee_angle_r' only"):
        sagittal_model_from_osim(replace(osim, joints=tuple(joints)))


def test_pose_names_checked(walk):
    with pytest.raises(OsimError, match=r"subject01\.osim: pose names coordinates the model lacks: lumbar"):
        sagittal_model_from_osim(read_osim(walk / "subject01.osim"), pose={"lumbar": 0.1})


def test_motion_missing_a_coordinate(imported, walk, tmp_path):
    raw = read_storage(walk / "IK" / "subject01_walk_IK.mot")
    keep = [k for k, n in enumerate(raw.labels) if n != "knee_angle_l"]
    path = write_storage(tmp_path / "short.mot", Storage(raw.time, [raw.labels[k] for k in keep],
                                                         raw.data[:, keep], raw.in_degrees))
    with pytest.raises(StorageError,
                       match=r"short\.mot: missing column 'knee_angle_l' \(needed by the model\)"):
        motion_coordinates(imported, read_storage(path))


def test_motion_in_degrees_labelled_radians(imported, walk, tmp_path):
    raw = read_storage(walk / "IK" / "subject01_walk_IK.mot")
    path = write_storage(tmp_path / "wrong_unit.mot",
                         Storage(raw.time, raw.labels, raw.data, in_degrees=False))
    with pytest.raises(StorageError, match=r"wrong_unit\.mot: column 'pelvis_tilt' reaches .* the header "
                                           r"says radians"):
        motion_coordinates(imported, read_storage(path))
    corrected = motion_coordinates(imported, read_storage(path), correct_degrees=True)
    np.testing.assert_array_equal(corrected, motion_coordinates(imported, raw))


def test_loads_on_unknown_body_or_frame(imported, walk):
    (right, left) = read_external_loads(walk / "ExperimentalData" / "subject01_walk_grf.xml")
    time = np.linspace(0.1, 1.0, 5)
    moved = type(right)(**{**right.__dict__, "body": "hand_r"})
    with pytest.raises(StorageError,
                       match=r"ExternalForce 'right': applied to 'hand_r', which the model lacks"):
        external_wrenches(imported, [moved], time)
    local = type(left)(**{**left.__dict__, "force_expressed_in": "calcn_l"})
    with pytest.raises(StorageError,
                       match=r"ExternalForce 'left': force and point must be expressed in ground"):
        external_wrenches(imported, [local], time)
    with pytest.raises(StorageError,
                       match=r"ExternalForce 'right': data cover 0-2\.5 s, the motion 0\.1-9 s"):
        external_wrenches(imported, [right], np.array([0.1, 9.0]))


def test_two_loads_on_one_foot_sum_to_one_wrench(imported, walk):
    """Two halves of the right foot's load give the same generalised forces as the whole one."""
    from animuscle.skeleton.dynamics import inverse_dynamics

    (right, _) = read_external_loads(walk / "ExperimentalData" / "subject01_walk_grf.xml")
    half = type(right)(**{**right.__dict__, "force": right.force / 2, "torque": right.torque / 2})
    shifted = type(right)(**{**half.__dict__, "name": "other", "body": "toes_r"})
    time = np.linspace(0.2, 2.2, 40)
    one = external_wrenches(imported, [right], time)
    two = external_wrenches(imported, [half, shifted], time)
    rng = np.random.default_rng(5)
    q, qd, qdd = (rng.normal(scale=0.3, size=(40, 9)) for _ in range(3))
    np.testing.assert_allclose(inverse_dynamics(imported.model, q, qd, qdd, two),
                               inverse_dynamics(imported.model, q, qd, qdd, one), rtol=1e-12, atol=1e-9)
