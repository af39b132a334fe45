"""The muscles' lines of action in the USD export (issue 13): a fixed topology, the lines
moving with the file's own skeleton, the activations written as they were given, the
colour map, USD's validators and Blender's importer."""

import json
import subprocess
import sys
import tempfile

import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdSkel
from test_usd_export import blender_python, run_in_blender, validation_errors

from animuscle.analysis import analyze_trial
from animuscle.demo import demo_clip_path
from animuscle.errors import ModelError
from animuscle.muscles import (
    default_muscle_set,
    muscle_set_force,
    path_geometry,
    path_points,
    sagittal_body_kinematics,
    static_optimization,
)
from animuscle.scene import build_scene, muscle_lines_of_action
from animuscle.skeleton.model import COORDINATES
from animuscle.trial import load_trial
from exporters.usd import activation_colour, write_usd

# The scene's skeleton (DESIGN 4.9, animuscle.scene): the pelvis joint carries the HAT, a hip
# its thigh, a knee its shank, an ankle its foot.
SEGMENT_JOINT = {"hat": "pelvis", "thigh_r": "hip_r", "shank_r": "knee_r", "foot_r": "ankle_r",
                 "thigh_l": "hip_l", "shank_l": "knee_l", "foot_l": "ankle_l"}
SEGMENT_MESH = {"hat": "hat", **{s: s for s in SEGMENT_JOINT if s != "hat"}}
BLUE, RED = (0.1, 0.2, 0.9), (0.9, 0.05, 0.05)  # the documented colours at activation 0 and 1


@pytest.fixture(scope="module")
def demo():
    return analyze_trial(load_trial(demo_clip_path()))


@pytest.fixture(scope="module")
def muscles(demo):
    return default_muscle_set(demo.model)


def static_optimization_of(analysis):
    """The default muscle set on the analysis's skeleton and its static optimisation (Σ a²,
    rigid tendon) on the top-down moments of the six leg coordinates."""
    muscle_set = default_muscle_set(analysis.model)
    kin = sagittal_body_kinematics(analysis.model, analysis.kin.q)
    geo = path_geometry(muscle_set, kin, analysis.kin.qd)
    force = muscle_set_force(muscle_set, geo)
    result = static_optimization(geo.moment_arm[:, :, 3:], analysis.top_down[:, 3:],
                                 force.active_force_per_activation, force.passive_force)
    return muscle_set, result.activation


@pytest.fixture(scope="module")
def so(demo):
    return static_optimization_of(demo)[1]


def export(demo, muscle_set, activation, path, *, meshes=False, **options):
    """The demo's scene with the lines of ``muscle_set`` carrying ``activation`` (and the
    gastrocnemius meshes if ``meshes``), written by the exporter."""
    mpu = options.pop("meters_per_unit", 1.0)
    scene = build_scene(demo, muscles=meshes, muscle_lines=(muscle_set, activation), **options)
    return write_usd(scene, path, meters_per_unit=mpu)


def curves(stage):
    scope = stage.GetDefaultPrim().GetChild("MuscleLines")
    return {p.GetName(): UsdGeom.BasisCurves(p) for p in scope.GetChildren()}


def file_points(curve, code, mpu=1.0) -> np.ndarray:
    return np.array(curve.GetPointsAttr().Get(Usd.TimeCode(code)), dtype=float) * mpu


def to_animuscle(p) -> np.ndarray:
    """Z-up stage axes (X forward, Y left, Z up) back to animuscle's (x forward, y up, z right)."""
    return np.stack([p[..., 0], p[..., 2], -p[..., 1]], -1)


def test_structure_and_fixed_topology(demo, muscles, so, tmp_path):
    """One linear curve per muscle, its vertex count fixed (not time-sampled) and that of
    its path; where a conditional point is out of range its vertex lies on the straight
    line between its active neighbours, so that the drawn polyline's length is the
    musculotendon length of the path module (computed in its compiled kernel)."""
    out = tmp_path / "walk.usdc"
    info = export(demo, muscles, so, out)
    assert info["muscle_lines"] == list(muscles.names)
    stage = Usd.Stage.Open(str(out))
    lines = curves(stage)
    assert list(lines) == list(muscles.names)
    n = demo.kin.q.shape[0]
    kin = sagittal_body_kinematics(demo.model, demo.kin.q)
    _, active, start = path_points(muscles, kin)
    length = path_geometry(muscles, kin).length
    inactive_seen = 0
    for k, (name, curve) in enumerate(lines.items()):
        count = len(muscles.paths[k].points)
        assert curve.GetTypeAttr().Get() == UsdGeom.Tokens.linear
        assert curve.GetCurveVertexCountsAttr().GetNumTimeSamples() == 0
        assert list(curve.GetCurveVertexCountsAttr().Get()) == [count]
        assert curve.GetWidthsInterpolation() == UsdGeom.Tokens.constant
        assert curve.GetPointsAttr().GetNumTimeSamples() == n
        pts = np.array([file_points(curve, c) for c in range(n)])  # (n, count, 3)
        assert pts.shape == (n, count, 3)
        drawn = np.linalg.norm(np.diff(pts, axis=1), axis=2).sum(1)
        np.testing.assert_allclose(drawn, length[:, k], rtol=0, atol=2e-6, err_msg=name)
        on = active[:, start[k]:start[k] + count]
        for f, i in zip(*np.nonzero(~on), strict=True):
            inactive_seen += 1
            a = pts[f, max(j for j in range(i) if on[f, j])]
            b = pts[f, min(j for j in range(i + 1, count) if on[f, j])]
            t = np.dot(pts[f, i] - a, b - a) / np.dot(b - a, b - a)
            assert -1e-6 <= t <= 1 + 1e-6
            np.testing.assert_allclose(pts[f, i], a + t * (b - a), atol=1e-6)
        lo, hi = np.array(curve.GetExtentAttr().Get(Usd.TimeCode(n // 2)))
        assert np.all(lo <= pts[n // 2].min(0)) and np.all(hi >= pts[n // 2].max(0))
    assert inactive_seen > 50  # the demo walk does take conditional points out of range


def _joint_world(stage, code) -> dict:
    """{joint name: (4, 4) column-vector world transform}, from UsdSkel and the file."""
    cache = UsdSkel.Cache()
    skel_root = UsdSkel.Root(stage.GetDefaultPrim().GetChild("Skel"))
    cache.Populate(skel_root, Usd.PrimDefaultPredicate)
    query = cache.GetSkelQuery(UsdSkel.Skeleton(skel_root.GetPrim().GetChild("Skeleton")))
    names = [j.rsplit("/", 1)[-1] for j in query.GetJointOrder()]
    world = query.ComputeJointWorldTransforms(UsdGeom.XformCache(Usd.TimeCode(code)))
    return {nm: np.array(w).T for nm, w in zip(names, world, strict=True)}


def test_origin_and_insertion_move_with_their_segments(demo, muscles, so, tmp_path):
    """Each muscle's origin and insertion, read from the file, are where the file's own
    skeleton (UsdSkel's joint world transforms) carries the point's location in its segment
    (a fixed location, or a moving point's functions of the knee angle at that frame), plus
    its leg plane's offset on the pelvis (whose joint stands between the legs)."""
    out = tmp_path / "walk.usdc"
    export(demo, muscles, so, out)
    stage = Usd.Stage.Open(str(out))
    lines = curves(stage)
    q = demo.kin.q
    n = q.shape[0]
    for code in (0, n // 3, n // 2, n - 1):
        joints = _joint_world(stage, code)
        for k, name in enumerate(muscles.names):
            pts = to_animuscle(file_points(lines[name], code))
            # the leg plane: the z of that leg's hip joint in the file
            plane = to_animuscle(joints["hip_" + name[-1]][:3, 3])[2]
            for end, p in ((0, muscles.paths[k].points[0]), (-1, muscles.paths[k].points[-1])):
                if p.moving is None:
                    local = np.array(p.location, dtype=float)
                else:
                    x = q[code, [COORDINATES.index(c) for c in p.moving.coordinates]]
                    local = np.array([float(f.value(np.array(v)))
                                      for f, v in zip(p.moving.functions, x, strict=True)])
                if p.segment == "hat":
                    local = local + [0.0, 0.0, plane]
                t = joints[SEGMENT_JOINT[p.segment]]
                m = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # animuscle -> stage (Z up)
                want = to_animuscle(t[:3, :3] @ (m @ local) + t[:3, 3])
                np.testing.assert_allclose(pts[end], want, rtol=0, atol=2e-6,
                                           err_msg=f"{name} {'origin' if end == 0 else 'insertion'} "
                                                   f"at {code}")
    # and the plane is not zero: the lines are drawn apart with the legs
    assert abs(plane) > 0.05


def test_lines_sit_on_the_drawn_segments(demo, muscles, so, tmp_path):
    """Every path point's side-to-side position (z, unchanged by the sagittal motion) lies
    within the drawn box of its segment in the file."""
    out = tmp_path / "walk.usda"
    export(demo, muscles, so, out)
    stage = Usd.Stage.Open(str(out))
    lines = curves(stage)
    skel = stage.GetDefaultPrim().GetChild("Skel")
    for k, name in enumerate(muscles.names):
        pts = to_animuscle(file_points(lines[name], 0))
        for i, p in enumerate(muscles.paths[k].points):
            box = to_animuscle(np.array(UsdGeom.Mesh(skel.GetChild(SEGMENT_MESH[p.segment]))
                                        .GetPointsAttr().Get(), dtype=float))
            assert box[:, 2].min() <= pts[i, 2] <= box[:, 2].max(), f"{name} point {i} ({p.segment})"


def test_activation_primvar_and_colours(demo, muscles, so, tmp_path):
    """primvars:activation holds static optimisation's activations frame by frame (float32),
    uniform (one per curve); displayColor is (1 − a) blue + a red."""
    out = tmp_path / "walk.usdc"
    export(demo, muscles, so, out, frames=(20, 180))
    stage = Usd.Stage.Open(str(out))
    codes = np.arange(20, 181)
    got = np.empty((codes.size, len(muscles.names)))
    colour = np.empty(got.shape + (3,))
    for k, curve in enumerate(curves(stage).values()):
        pv = UsdGeom.PrimvarsAPI(curve).GetPrimvar("activation")
        assert pv.GetInterpolation() == UsdGeom.Tokens.uniform
        assert pv.GetAttr().GetNumTimeSamples() == codes.size
        dc = curve.GetDisplayColorPrimvar()
        assert dc.GetInterpolation() == UsdGeom.Tokens.uniform
        for i, c in enumerate(codes):
            (got[i, k],) = pv.Get(Usd.TimeCode(float(c)))
            (colour[i, k],) = dc.Get(Usd.TimeCode(float(c)))
    np.testing.assert_allclose(got, so[20:181], rtol=0, atol=6e-8)
    a = got[..., None]
    np.testing.assert_allclose(colour, (1 - a) * np.array(BLUE) + a * np.array(RED), atol=1e-6)
    assert (got < 1e-6).any() and (got > 0.999).any()  # both ends of the map are exercised


def test_colour_map_endpoints():
    np.testing.assert_allclose(activation_colour(0.0), BLUE, atol=1e-7)
    np.testing.assert_allclose(activation_colour(1.0), RED, atol=1e-7)
    np.testing.assert_allclose(activation_colour(0.5), np.add(BLUE, RED) / 2, atol=1e-7)
    np.testing.assert_allclose(activation_colour([-0.2, 1.3]), [BLUE, RED], atol=1e-7)
    assert activation_colour(np.zeros((4, 3))).shape == (4, 3, 3)


@pytest.mark.parametrize("suffix", [".usda", ".usdc", ".usdz"])
def test_validators_report_no_error(demo, muscles, so, tmp_path, suffix):
    out = tmp_path / f"walk{suffix}"
    export(demo, muscles, so, out, meshes=True, grf=True, blendshapes=2, meters_per_unit=0.01)
    stage = Usd.Stage.Open(str(out))
    assert len(curves(stage)) == 18
    assert validation_errors(stage) == []


def test_without_lines_the_scene_is_unchanged(demo, tmp_path):
    out = tmp_path / "walk.usda"
    info = write_usd(build_scene(demo, muscles=False), out)
    assert info["muscle_lines"] == []
    assert not Usd.Stage.Open(str(out)).GetDefaultPrim().GetChild("MuscleLines")


def test_lines_given_whole_are_cut_to_the_frames(demo, muscles, so):
    """build_scene takes the lines over all the analysis's frames, either as made or as
    (muscle set, activations), and keeps the exported frames of either alike."""
    whole = muscle_lines_of_action(demo.model, muscles, demo.kin.q, so)
    a = build_scene(demo, muscles=False, frames=(20, 60), muscle_lines=whole).muscle_lines
    b = build_scene(demo, muscles=False, frames=(20, 60), muscle_lines=(muscles, so)).muscle_lines
    assert a.names == b.names == muscles.names
    np.testing.assert_array_equal(a.vertex_counts, b.vertex_counts)
    np.testing.assert_allclose(a.points, b.points, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(a.activation, so[20:61])
    np.testing.assert_array_equal(b.activation, so[20:61])
    with pytest.raises(ModelError, match=r"demo_walk\.c3d: muscle lines have 40 frames, the analysis 229"):
        build_scene(demo, muscles=False, muscle_lines=whole.select(slice(0, 40)))


def test_bad_activations_are_clear_errors(demo, muscles, so, tmp_path):
    bad = so.copy()
    bad[7, 3] = 1.5
    with pytest.raises(ModelError, match=r"demo_walk\.c3d: activation of muscle 'rectus_femoris_r' "
                                         r"at frame 7 must lie in \[0, 1\], got 1\.5"):
        build_scene(demo, muscles=False, muscle_lines=(muscles, bad))
    with pytest.raises(ModelError, match=r"demo_walk\.c3d: muscle activations must have one row"):
        build_scene(demo, muscles=False, muscle_lines=(muscles, so[1:]))
    with pytest.raises(ModelError, match=r"shape \(n_frames, n_muscles\)"):
        build_scene(demo, muscles=False, muscle_lines=(muscles, so[:, 1:]))


@pytest.mark.realdata
def test_a_schreiber_trial_exports_its_lines_without_validator_errors(data_dir, tmp_path):
    a = analyze_trial(load_trial(data_dir / "schreiber_moissenet_2019/2014019/dynamic/2014019_C5_03.c3d"))
    muscle_set, activation = static_optimization_of(a)
    out = tmp_path / "trial.usdc"
    export(a, muscle_set, activation, out, meshes=True, grf=True, meters_per_unit=0.01)
    stage = Usd.Stage.Open(str(out))
    assert validation_errors(stage) == []
    assert list(curves(stage)) == list(muscle_set.names)


# ---------------------------------------------------------------- Blender as a real importer

BLENDER_SCRIPT = r"""
import json, sys
import bpy

path, frames = sys.argv[-2], json.loads(sys.argv[-1])
bpy.ops.wm.read_factory_settings(use_empty=True)
assert bpy.ops.wm.usd_import(filepath=path) == {"FINISHED"}
scene = bpy.context.scene
out = {"objects": {}, "frames": {}}
lines = [o for o in scene.objects if o.parent is not None and o.parent.name == "MuscleLines"]
for o in lines:
    out["objects"][o.name] = {"type": o.type, "modifiers": [m.type for m in o.modifiers]}
for f in frames:
    scene.frame_set(f)
    dg = bpy.context.evaluated_depsgraph_get()
    out["frames"][f] = {}
    for o in lines:
        ev = o.evaluated_get(dg)
        d = ev.data
        out["frames"][f][o.name] = {
            "points": [list(ev.matrix_world @ p.position) for p in d.points],
            "curves": [c.points_length for c in d.curves],
            "activation": [v.value for v in d.attributes["activation"].data]}
print("ANIMUSCLE_JSON " + json.dumps(out))
"""


@pytest.mark.parametrize("mpu", [1.0, 0.01], ids=["blender-m", "unreal-cm"])
def test_blender_imports_the_lines(demo, muscles, so, tmp_path, mpu):
    """Blender (bpy 5.0.1) brings each line in as a curves object animated by a
    MeshSequenceCache; its points in the world at a few frames are usd-core's from the same
    file (in metres, Blender converts the stage unit), and its activation attribute the
    primvar's."""
    blender_python()  # skip (or fail in CI) before the export when Blender is not there
    out = tmp_path / "walk.usdc"
    export(demo, muscles, so, out, meters_per_unit=mpu, frames=(30, 150))
    probe = [30, 91, 150]
    got = run_in_blender(BLENDER_SCRIPT, out, probe, tmp_path)
    assert sorted(got["objects"]) == sorted(muscles.names)
    for name, o in got["objects"].items():
        assert o["type"] == "CURVES" and "MESH_SEQUENCE_CACHE" in o["modifiers"], name
    stage = Usd.Stage.Open(str(out))
    lines = curves(stage)
    # measured with bpy 5.0.1 on every 7th frame: equal in metres, at most 2.9e-7 m apart from
    # a centimetre stage (Blender scales the float32 points to metres)
    for f in probe:
        for name, curve in lines.items():
            b = got["frames"][str(f)][name]
            want = file_points(curve, f, mpu)
            assert b["curves"] == [len(want)]
            np.testing.assert_allclose(b["points"], want, rtol=0, atol=1e-6, err_msg=f"{name} at {f}")
            pv = UsdGeom.PrimvarsAPI(curve).GetPrimvar("activation").Get(Usd.TimeCode(f))
            np.testing.assert_allclose(b["activation"], list(pv), rtol=0, atol=1e-7)


# ---------------------------------------------------------------- the command

def _run(*args):
    with tempfile.TemporaryDirectory() as cwd:
        return subprocess.run([sys.executable, "-m", "animuscle", *map(str, args)],
                              capture_output=True, text=True, cwd=cwd, timeout=600, check=False)


def test_cli_export_draws_the_lines_by_default(tmp_path):
    """``animuscle export`` writes the lines with the activations of the muscles pipeline
    (what ``animuscle muscles`` computes on the same trial), frame by frame."""
    from animuscle.muscle_analysis import analyze_trial_muscles

    out, bare = tmp_path / "walk.usdc", tmp_path / "bare.usda"
    proc = _run("export", demo_clip_path(), "-o", out, "--frames", "10:49", "--no-muscles", "--json")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    stage = Usd.Stage.Open(str(out))
    assert validation_errors(stage) == []
    names = summary["muscle_lines"]
    assert len(names) == 18 and list(curves(stage)) == names
    got = np.array([[UsdGeom.PrimvarsAPI(c).GetPrimvar("activation").Get(Usd.TimeCode(f))[0]
                     for c in curves(stage).values()] for f in range(10, 50)])
    ma = analyze_trial_muscles(demo_clip_path())
    assert list(ma.muscles) == names
    np.testing.assert_allclose(got, ma.so.activation[10:50], rtol=0, atol=6e-8)
    assert got.max() > 0.1
    proc = _run("export", demo_clip_path(), "-o", bare, "--no-muscles", "--no-muscle-lines", "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["muscle_lines"] == []
    assert not Usd.Stage.Open(str(bare)).GetDefaultPrim().GetChild("MuscleLines")
