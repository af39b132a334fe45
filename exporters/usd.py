"""A trial's analysis as OpenUSD, for Unreal Engine 5, Omniverse and Blender (DESIGN 4.9).

The stage (``/<Trial>`` is the default prim, an untransformed Xform)::

    /<Trial>                      Xform
        Skel                      SkelRoot
            Skeleton              Skeleton, SkelBindingAPI (skel:animationSource)
            Animation             SkelAnimation, time samples for every exported frame
            hat, thigh_r, ...     Mesh, a box per segment, rigidly skinned (SkelBindingAPI)
        Muscles                   Scope
            medial_r, ...         Mesh, time-sampled points, normals and extent
        GRF                       Scope (with ``grf=True``)
            predicted_r, ...      BasisCurves, one segment per frame from the centre of
                                  pressure along the force (1 mm per N by default)

:func:`export_animations` writes several animations of one skeleton (``animuscle blend``:
one per method) to one stage, one SkelRoot each, ``/<Clip>/<method>``, its prims named
``<method>_skeleton``, ``<method>_animation``, ``<method>_hat``, ... (no muscles).

Joints (paths, parents first, one root): ``pelvis``, ``pelvis/neck`` (the HAT's top, hip to
shoulders), ``pelvis/hip_r``, ``pelvis/hip_r/knee_r``, ``.../ankle_r``, ``.../toe_r``
and the same on the left. Every last path element is unique (Blender names bones by it).
Each joint's frame is its segment's frame (origin at the proximal joint, rotated by the
segment's absolute angle): the pelvis carries the HAT, hip the thigh, knee the shank,
ankle the foot; neck and toe are fixed end points. The legs lie in planes
``LEG_PLANE_Z * shank / REFERENCE_SHANK`` either side of the mid-hip point, as the
gastrocnemius meshes do. Bind and rest pose: every angle 0 (HAT up, legs straight down,
foot's heel-toe line forward) with the heels on the floor, the pelvis above the origin.

Axes and units. animuscle's frame is x forward, y up, z to the subject's right, metres.
``up_axis="Y"`` keeps it (USD X forward, Y up, Z right); ``up_axis="Z"`` maps it by a
rotation of +90 degrees about x: USD X forward, Y to the subject's left, Z up (Unreal's and
Blender's Z-up world with the subject walking along +X). Lengths are divided by
``meters_per_unit`` (0.01 for Unreal's centimetres). Time code = the trial's frame index;
``timeCodesPerSecond`` and ``framesPerSecond`` = the capture rate.

Nothing is half-written: the stage is exported to a temporary file with the target's
extension in the target folder and renamed into place; an existing file is replaced only
with ``force=True``.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from animuscle import __version__
from animuscle.errors import AnimuscleError, OutputError
from animuscle.output import atomic_path
from animuscle.skeleton.model import segment_kinematics

__all__ = [
    "JOINTS",
    "SUFFIXES",
    "ExportError",
    "FrameRangeError",
    "UnknownFormatError",
    "axis_matrix",
    "check_output",
    "export_animations",
    "export_usd",
    "joint_world_positions",
    "parse_frames",
]

SUFFIXES = (".usda", ".usdc", ".usdz", ".usd")
GRF_SCALE = 0.001  # m per N for the force arrows


class ExportError(AnimuscleError):
    """An export cannot be made as asked."""


class UnknownFormatError(ExportError):
    """The output's extension is not a USD one."""


class FrameRangeError(ExportError):
    """The frame range selects no frame of the trial (or is malformed)."""


@dataclass(frozen=True)
class Joint:
    path: str
    segment: int  # SEGMENTS index whose frame the joint carries
    side: int  # +1 right leg plane, -1 left, 0 mid-sagittal
    point: str  # "origin", "top" (HAT length along +y), "toe" (the model's toe point)


JOINTS = (
    Joint("pelvis", 0, 0, "origin"),
    Joint("pelvis/neck", 0, 0, "top"),
    Joint("pelvis/hip_r", 1, 1, "origin"),
    Joint("pelvis/hip_r/knee_r", 2, 1, "origin"),
    Joint("pelvis/hip_r/knee_r/ankle_r", 3, 1, "origin"),
    Joint("pelvis/hip_r/knee_r/ankle_r/toe_r", 3, 1, "toe"),
    Joint("pelvis/hip_l", 4, -1, "origin"),
    Joint("pelvis/hip_l/knee_l", 5, -1, "origin"),
    Joint("pelvis/hip_l/knee_l/ankle_l", 6, -1, "origin"),
    Joint("pelvis/hip_l/knee_l/ankle_l/toe_l", 6, -1, "toe"),
)
_PARENT = np.array([-1 if "/" not in j.path else
                    [k.path for k in JOINTS].index(j.path.rsplit("/", 1)[0]) for j in JOINTS])
# the segment box each mesh is, and the joint it is skinned to
_SEGMENT_JOINT = {"hat": 0, "thigh_r": 2, "shank_r": 3, "foot_r": 4,
                  "thigh_l": 6, "shank_l": 7, "foot_l": 8}


def axis_matrix(up_axis: str) -> np.ndarray:
    """(3, 3) rotation taking animuscle's axes (x forward, y up, z right) to the stage's."""
    if up_axis == "Y":
        return np.eye(3)
    if up_axis == "Z":
        return np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    raise ExportError(f"up axis must be 'Y' or 'Z', got {up_axis!r}")


def leg_planes(model) -> np.ndarray:
    """(2,) m, distance of the right and left leg planes from the mid-hip plane."""
    from animuscle.spline_solid.gastrocnemius import LEG_PLANE_Z, REFERENCE_SHANK

    shank = np.linalg.norm(model.joint[[3, 6]], axis=1)
    return LEG_PLANE_Z * shank / REFERENCE_SHANK


def _joint_world(model, q) -> tuple[np.ndarray, np.ndarray]:
    """Joint angles (n, J) rad and world positions (n, J, 3) m in animuscle's frame."""
    sk = segment_kinematics(model, q)
    n = sk.angle.shape[0]
    planes = leg_planes(model)
    angle = np.empty((n, len(JOINTS)))
    pos = np.empty((n, len(JOINTS), 3))
    for k, j in enumerate(JOINTS):  # ten joints, not frames
        local = {"origin": np.zeros(2), "top": np.array([0.0, model.length[0]]),
                 "toe": model.toe[0 if j.segment == 3 else 1]}[j.point]
        angle[:, k] = sk.angle[:, j.segment]
        pos[:, k, :2] = sk.origin[:, j.segment] + np.einsum("nij,j->ni", sk.rotation[:, j.segment], local)
        pos[:, k, 2] = 0.0 if j.side == 0 else j.side * planes[0 if j.side > 0 else 1]
    return angle, pos


def joint_world_positions(model, q) -> np.ndarray:
    """(n, J, 3) m, animuscle's own joint centres in its frame (x forward, y up, z right)."""
    return _joint_world(model, q)[1]


def rest_pose(model) -> np.ndarray:
    """(9,) q of the bind/rest pose: all angles 0, heels on the floor (y = 0)."""
    q = np.zeros(9)
    q[1] = -(model.joint[2, 1] + model.joint[3, 1] + model.heel[0, 1])
    return q


def _rz(phi) -> np.ndarray:
    c, s = np.cos(phi), np.sin(phi)
    z, o = np.zeros_like(phi), np.ones_like(phi)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


def _local_transforms(angle, pos, m, scale):
    """Joint-local translations (n, J, 3), quaternions (n, J, 4) as (x, y, z, w), stage axes,
    and the angles relative to the parents (n, J)."""
    pa = np.where(_PARENT[None] >= 0, angle[:, np.maximum(_PARENT, 0)], 0.0)
    pp = np.where((_PARENT >= 0)[None, :, None], pos[:, np.maximum(_PARENT, 0)], 0.0)
    rel = np.einsum("njik,njk->nji", _rz(-pa), pos - pp)  # R_parent^T (p - p_parent)
    translation = scale * rel @ m.T
    half = 0.5 * (angle - pa)
    axis = m @ np.array([0.0, 0.0, 1.0])
    quat = np.concatenate([np.sin(half)[..., None] * axis, np.cos(half)[..., None]], -1)
    return translation, quat, angle - pa


def _world_matrices(angle, pos, m, scale) -> np.ndarray:
    """(J, 4, 4) row-vector (Gf) world matrices of one pose, stage axes."""
    rot = m @ _rz(angle) @ m.T
    out = np.zeros(angle.shape + (4, 4))
    out[..., :3, :3] = np.swapaxes(rot, -1, -2)
    out[..., 3, :3] = scale * pos @ m.T
    out[..., 3, 3] = 1.0
    return out


def _box(lo, hi):
    """8 corners and 6 outward quads of an axis-aligned box."""
    x = np.array([[lo[0], lo[1], lo[2]], [hi[0], lo[1], lo[2]], [hi[0], hi[1], lo[2]],
                  [lo[0], hi[1], lo[2]], [lo[0], lo[1], hi[2]], [hi[0], lo[1], hi[2]],
                  [hi[0], hi[1], hi[2]], [lo[0], hi[1], hi[2]]])
    faces = np.array([[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [2, 3, 7, 6],
                      [1, 2, 6, 5], [0, 4, 7, 3]])
    return x, faces


def _segment_boxes(model, rest_pos) -> dict:
    """{segment: (8, 3) corners m in the world at the rest pose, (6, 4) quads}."""
    out = {}
    L = model.length
    hip_z = leg_planes(model)
    width = 2.0 * hip_z.mean() + 0.12 * L[0]
    out["hat"] = _box([-0.2 * L[0], 0.0, -0.5 * width], [0.2 * L[0], L[0], 0.5 * width])
    for side, (t, s, f) in enumerate(((1, 2, 3), (4, 5, 6))):
        suffix = "_r" if side == 0 else "_l"
        for seg, name, r in ((t, "thigh", 0.17), (s, "shank", 0.12)):
            out[name + suffix] = _box([-r * L[seg], -L[seg], -r * L[seg]], [r * L[seg], 0.0, r * L[seg]])
        heel, toe = model.heel[side], model.toe[side]
        half = 0.22 * L[f]
        out["foot" + suffix] = _box([heel[0], heel[1], -half], [toe[0], 0.25 * L[f], half])
    placed = {}
    for name, (x, faces) in out.items():
        joint = _SEGMENT_JOINT[name]
        placed[name] = (x + rest_pos[joint], faces)  # every angle is 0 at rest
    return placed


def _vertex_normals(vertices, faces, block: int = 128) -> np.ndarray:
    """(n, V, 3) float32 area-weighted unit vertex normals of triangles faces (F, 3).

    Vertex-major blocks of frames: gathers of whole rows, one sparse product per block.
    """
    from scipy.sparse import csr_matrix

    n, nv, _ = vertices.shape
    nf = faces.shape[0]
    inc = csr_matrix((np.ones(3 * nf, dtype=np.float32), (faces.ravel(), np.repeat(np.arange(nf), 3))),
                     shape=(nv, nf))
    out = np.empty((n, nv, 3), dtype=np.float32)
    for start in range(0, n, block):  # blocks of frames bound the memory, not a per-frame loop
        vt = np.ascontiguousarray(vertices[start:start + block].transpose(1, 0, 2), dtype=np.float32)
        p0 = vt[faces[:, 0]]
        e1, e2 = vt[faces[:, 1]] - p0, vt[faces[:, 2]] - p0  # (F, b, 3)
        fn = np.empty_like(e1)
        fn[..., 0] = e1[..., 1] * e2[..., 2] - e1[..., 2] * e2[..., 1]
        fn[..., 1] = e1[..., 2] * e2[..., 0] - e1[..., 0] * e2[..., 2]
        fn[..., 2] = e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0]
        vn = (inc @ fn.reshape(nf, -1)).reshape(nv, -1, 3)
        length = np.sqrt(vn[..., 0] ** 2 + vn[..., 1] ** 2 + vn[..., 2] ** 2)  # faster than norm
        vn /= np.maximum(length, 1e-30)[..., None]
        out[start:start + block] = vn.transpose(1, 0, 2)
    return out


def _frame_mask(frames, trial_frames) -> np.ndarray:
    if frames is None:
        return np.ones(trial_frames.shape, dtype=bool)
    if isinstance(frames, str):
        frames = parse_frames(frames)
    try:
        a, b = frames
    except (TypeError, ValueError):
        raise FrameRangeError(f"frames must be (first, last), got {frames!r}") from None
    first, last = int(trial_frames[0]), int(trial_frames[-1])
    a = first if a is None else int(a)
    b = last if b is None else int(b)
    mask = (trial_frames >= a) & (trial_frames <= b)
    if not mask.any():
        raise FrameRangeError(f"frames {a}:{b} select no frame; the trial has frames {first}:{last}")
    return mask


def parse_frames(text: str) -> tuple:
    """'A:B' -> (A, B), first and last frame inclusive; either may be empty."""
    parts = text.split(":")
    if len(parts) != 2:
        raise FrameRangeError(f"frames must look like A:B (first and last frame), got {text!r}")
    try:
        return tuple(int(p) if p.strip() else None for p in parts)
    except ValueError:
        raise FrameRangeError(f"frames must be integers A:B, got {text!r}") from None


def _suffix(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise UnknownFormatError(f"{path}: unknown USD extension {path.suffix or '(none)'!r}; "
                                 f"use one of {', '.join(SUFFIXES)}")
    return suffix


def check_output(path, *, force: bool = False) -> str:
    """Check an output path before any work: USD extension (returned, lower case), folder
    present, no existing file unless ``force``."""
    path = Path(path)
    suffix = _suffix(path)
    if path.exists() and not force:
        raise OutputError(f"{path}: exists; use --force to replace it")
    if not path.parent.is_dir():
        raise OutputError(f"{path.parent}: output folder does not exist")
    return suffix


def _prim_name(stem: str) -> str:
    import re

    name = re.sub(r"[^A-Za-z0-9_]", "_", stem)
    return name if name and not name[0].isdigit() else f"Trial_{name}"


def export_usd(analysis, path, *, up_axis: str = "Z", meters_per_unit: float = 1.0,
               frames=None, muscles: bool = True, blendshapes: int = 0, grf: bool = False,
               force: bool = False, mesh_resolution=(8, 8, 24)) -> dict:
    """Write ``analysis`` (an :class:`animuscle.analysis.TrialAnalysis`) to ``path``.

    path : .usda, .usdc, .usdz (or .usd, crate) by extension.
    up_axis : "Z" or "Y"; meters_per_unit : stage unit in metres (0.01 for Unreal).
    frames : None for all, or (first, last) trial frame indices, inclusive (either None),
        or the string "A:B".
    muscles : the four gastrocnemius heads as time-sampled meshes.
    blendshapes : K > 0 also writes, per head, a mesh ``<head>_morph`` under the SkelRoot,
        rigidly skinned to its knee joint (the shank's frame), with K blend shapes: the
        principal components of its vertices in the shank frame over the exported frames,
        their weights animated in the SkelAnimation (what engines import as morph
        targets). The fit error (max and RMS over vertices and frames, mm) is returned.
    grf : predicted and measured ground reactions as time-sampled line segments.
    mesh_resolution : tessellation of each head (see ``BSplineSolid.tessellate``).

    Returns a summary dict (path, frames, time codes, joints, meshes, vertices).
    """
    from pxr import Usd, UsdGeom, Vt

    path = Path(path)
    suffix = check_output(path, force=force)
    m, scale = _stage_axes(up_axis, meters_per_unit)
    if int(blendshapes) != blendshapes or blendshapes < 0:
        raise ExportError(f"the number of blend shapes must be an integer >= 0, got {blendshapes!r}")
    kin, model = analysis.kin, analysis.model
    try:
        mask = _frame_mask(frames, np.asarray(kin.frames))
    except FrameRangeError as exc:
        raise FrameRangeError(f"{Path(analysis.path).name}: {exc}") from None
    q = kin.q[mask]
    codes = np.asarray(kin.frames)[mask].astype(float)
    rate = float(round(kin.rate, 6)) if len(kin.time) > 1 else 100.0  # a single frame: any rate

    stage = _new_stage(Path(analysis.path).stem, up_axis, meters_per_unit, rate, codes, {
        "source": Path(analysis.path).name, "version": __version__, "rate_hz": rate,
        "frames": Vt.IntArray([int(codes[0]), int(codes[-1])]),
        "axes": f"animuscle x forward, y up, z right -> {up_axis} up",
        "table": model.table, "mass_kg": float(analysis.mass)})
    rp = stage.GetDefaultPrim().GetPath()
    skel_root, skeleton, anim, angle, pos, rest_pos = _write_skeleton(
        stage, rp.AppendChild("Skel"), model, q, codes, m, scale)

    n_vertices, fits = {}, {}
    shape_names, shape_weights = [], []
    if muscles or blendshapes:
        scope = UsdGeom.Scope.Define(stage, rp.AppendChild("Muscles")) if muscles else None
        for name, vertices, faces in _muscle_meshes(model, q, mesh_resolution):
            n_vertices[name] = int(vertices.shape[1])
            if muscles:
                _write_cache(stage, scope.GetPath().AppendChild(name), vertices, faces, codes, m, scale)
            if blendshapes:
                knee = 3 if name.endswith("_r") else 7
                fit = _fit_blendshapes(vertices, angle[:, knee], pos[:, knee], int(blendshapes))
                fits[name] = {"shapes": int(fit["shapes"].shape[0]),
                              "max_error_mm": 1e3 * fit["max_error"],
                              "rms_error_mm": 1e3 * fit["rms_error"]}
                names = _write_morph(stage, skel_root.GetPath().AppendChild(f"{name}_morph"), name,
                                     fit, faces, rest_pos[0, knee], knee, skeleton.GetPath(), m, scale)
                shape_names += names
                shape_weights.append(fit["weights"])
    if blendshapes:
        anim.CreateBlendShapesAttr(Vt.TokenArray(shape_names))
        weights = np.concatenate(shape_weights, 1).astype(np.float32)
        w_attr = anim.CreateBlendShapeWeightsAttr()
        for i, c in enumerate(codes):
            w_attr.Set(Vt.FloatArray.FromNumpy(weights[i]), Usd.TimeCode(c))

    if grf:
        _write_grf(stage, rp.AppendChild("GRF"), analysis, mask, pos, codes, m, scale)

    _export(stage, path, suffix, force)
    return {"path": str(path), "frames": int(codes.size), "start_time_code": int(codes[0]),
            "end_time_code": int(codes[-1]), "time_codes_per_second": rate, "up_axis": up_axis,
            "meters_per_unit": meters_per_unit, "joints": [j.path.rsplit("/", 1)[-1] for j in JOINTS],
            "muscle_vertices": n_vertices if muscles else {}, "blendshapes": fits, "grf": bool(grf)}


def _stage_axes(up_axis: str, meters_per_unit: float) -> tuple[np.ndarray, float]:
    """The axis matrix and the length scale (stage units per metre), checked."""
    m = axis_matrix(up_axis)
    if not (np.isfinite(meters_per_unit) and meters_per_unit > 0):
        raise ExportError(f"meters per unit must be positive, got {meters_per_unit!r}")
    return m, 1.0 / meters_per_unit


def _new_stage(name: str, up_axis: str, meters_per_unit: float, rate: float, codes,
               layer_data: dict):
    """An in-memory stage with its metadata (``layer_data`` as the root layer's
    ``customLayerData["animuscle"]``) and the default prim ``/<name>``, an Xform (``name``
    made a valid prim name)."""
    from pxr import Sdf, Usd, UsdGeom

    # a crate-backed anonymous layer takes time samples several times faster than a text one
    stage = Usd.Stage.Open(Sdf.Layer.CreateAnonymous("animuscle.usdc"))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z if up_axis == "Z" else UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, meters_per_unit)
    stage.SetTimeCodesPerSecond(rate)
    stage.SetFramesPerSecond(rate)
    stage.SetStartTimeCode(float(codes[0]))
    stage.SetEndTimeCode(float(codes[-1]))
    stage.GetRootLayer().customLayerData = {"animuscle": layer_data}
    root = UsdGeom.Xform.Define(stage, f"/{_prim_name(name)}")
    stage.SetDefaultPrim(root.GetPrim())
    return stage


def _write_skeleton(stage, skel_root_path, model, q, codes, m, scale, *, skeleton_name="Skeleton",
                    animation_name="Animation", mesh_prefix=""):
    """A SkelRoot at ``skel_root_path`` holding a Skeleton, a SkelAnimation (q (n, 9) at
    the time codes (n,)) and the rigidly skinned segment boxes (``<mesh_prefix><segment>``).

    Returns (skel_root, skeleton, animation, joint angles (n, J), joint world positions
    (n, J, 3) m, rest positions (1, J, 3) m), the last three in animuscle's frame.
    """
    from pxr import Gf, Usd, UsdGeom, UsdSkel, Vt

    skel_root = UsdSkel.Root.Define(stage, skel_root_path)
    skeleton = UsdSkel.Skeleton.Define(stage, skel_root_path.AppendChild(skeleton_name))
    anim = UsdSkel.Animation.Define(stage, skel_root_path.AppendChild(animation_name))
    joints = Vt.TokenArray([j.path for j in JOINTS])
    skeleton.CreateJointsAttr(joints)
    skeleton.CreateJointNamesAttr(Vt.TokenArray([j.path.rsplit("/", 1)[-1] for j in JOINTS]))
    rest_angle, rest_pos = _joint_world(model, rest_pose(model)[None])
    bind = _world_matrices(rest_angle[0], rest_pos[0], m, scale)
    skeleton.CreateBindTransformsAttr(Vt.Matrix4dArray.FromNumpy(bind))
    rt, _, rel = _local_transforms(rest_angle, rest_pos, m, scale)
    rest_local = _world_matrices(rel[0], rt[0] @ m / scale, m, scale)  # translation back to animuscle axes
    skeleton.CreateRestTransformsAttr(Vt.Matrix4dArray.FromNumpy(rest_local))
    UsdSkel.BindingAPI.Apply(skeleton.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])

    angle, pos = _joint_world(model, q)
    translation, quat, _ = _local_transforms(angle, pos, m, scale)
    translation, quat = translation.astype(np.float32), quat.astype(np.float32)
    anim.CreateJointsAttr(joints)
    t_attr, r_attr = anim.CreateTranslationsAttr(), anim.CreateRotationsAttr()
    s_attr = anim.CreateScalesAttr()
    ones = Vt.Vec3hArray([Gf.Vec3h(1, 1, 1)] * len(JOINTS))
    for i, c in enumerate(codes):
        tc = Usd.TimeCode(float(c))
        t_attr.Set(Vt.Vec3fArray.FromNumpy(translation[i]), tc)
        r_attr.Set(Vt.QuatfArray.FromNumpy(quat[i]), tc)
        s_attr.Set(ones, tc)

    for name, (corners, quads) in _segment_boxes(model, rest_pos[0]).items():
        mesh = UsdGeom.Mesh.Define(stage, skel_root_path.AppendChild(mesh_prefix + name))
        pts = scale * corners @ m.T
        mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(pts.astype(np.float32)))
        mesh.CreateFaceVertexCountsAttr(Vt.IntArray([4] * len(quads)))
        mesh.CreateFaceVertexIndicesAttr(Vt.IntArray(quads.ravel().tolist()))
        mesh.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(np.stack([pts.min(0), pts.max(0)]).astype(np.float32)))
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
        binding.CreateSkeletonRel().SetTargets([skeleton.GetPath()])
        binding.CreateJointIndicesPrimvar(True, 1).Set(Vt.IntArray([_SEGMENT_JOINT[name]]))
        binding.CreateJointWeightsPrimvar(True, 1).Set(Vt.FloatArray([1.0]))
        binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1.0))
    return skel_root, skeleton, anim, angle, pos, rest_pos


def export_animations(model, animations: dict, time_codes, path, *, name: str, rate: float,
                      up_axis: str = "Z", meters_per_unit: float = 1.0, metadata=None,
                      prim_data=None, force: bool = False) -> dict:
    """Several animations of one skeleton in one stage, a SkelRoot each (``animuscle blend``).

    The stage (``/<name>`` is the default prim, an untransformed Xform)::

        /<name>                         Xform
            <a>                         SkelRoot, one per key a of ``animations`` (e.g. spline)
                <a>_skeleton            Skeleton, the joints, bind and rest pose of export_usd
                <a>_animation           SkelAnimation, time samples at ``time_codes``
                <a>_hat, <a>_thigh_r, . Mesh, a box per segment, rigidly skinned

    Every prim's name carries its animation's, so that importers, which name objects by
    the last path element, give each its own: Blender an armature ``<a>_skeleton`` with
    the action ``<a>_animation`` per animation, Unreal a skeletal mesh and animation
    sequence each. The SkelRoots play in place, one over the other (no offset).

    model : the :class:`animuscle.skeleton.model.SagittalModel` whose skeleton is animated.
    animations : {name: (n, 9) q} (m, rad), the names valid prim names, at least one.
    time_codes : (n,) strictly increasing integers; rate : time codes per second (Hz).
    name : the default prim's name (made a valid prim name).
    metadata : extra entries for the root layer's ``customLayerData["animuscle"]``.
    prim_data : {animation: dict} set as that SkelRoot's ``customData["animuscle"]``.
    In both, None values are left out, nested dicts kept, number arrays (n,) or (n, 2)
    written as double[] or double2[].
    Axes, units, atomic writing and ``force`` as in :func:`export_usd`.

    Returns a summary dict (path, frames, time codes, joints, skeletons).
    """
    from pxr import Vt

    path = Path(path)
    suffix = check_output(path, force=force)
    m, scale = _stage_axes(up_axis, meters_per_unit)
    codes = np.asarray(time_codes)
    if codes.ndim != 1 or codes.size == 0 or not np.all(np.isfinite(codes)) \
            or np.any(codes != np.round(codes)) or np.any(np.diff(codes) <= 0):
        raise ExportError(f"{path}: time codes must be strictly increasing integers (n,), "
                          f"got shape {codes.shape}")
    codes = codes.astype(float)
    if not animations:
        raise ExportError(f"{path}: no animation to write")
    for key, q in animations.items():
        if _prim_name(key) != key:
            raise ExportError(f"{path}: animation name {key!r} is not a valid prim name")
        q = np.asarray(q)
        if q.shape != (codes.size, 9) or not np.all(np.isfinite(q)):
            raise ExportError(f"{path}: animation {key!r} must be ({codes.size}, 9) finite q, "
                              f"got shape {q.shape}")
    if not (np.isfinite(rate) and rate > 0):
        raise ExportError(f"{path}: rate must be positive, got {rate!r}")
    rate = float(round(rate, 6))

    stage = _new_stage(name, up_axis, meters_per_unit, rate, codes, {
        **_usd_dict(metadata or {}), "version": __version__, "rate_hz": rate,
        "frames": Vt.IntArray([int(codes[0]), int(codes[-1])]),
        "axes": f"animuscle x forward, y up, z right -> {up_axis} up", "table": model.table,
        "animations": Vt.StringArray(list(animations))})
    rp = stage.GetDefaultPrim().GetPath()
    skeletons = []
    for key, q in animations.items():
        skel_root = _write_skeleton(stage, rp.AppendChild(key), model, np.asarray(q, dtype=np.float64),
                                    codes, m, scale, skeleton_name=f"{key}_skeleton",
                                    animation_name=f"{key}_animation", mesh_prefix=f"{key}_")[0]
        data = _usd_dict((prim_data or {}).get(key) or {})
        if data:
            skel_root.GetPrim().SetCustomDataByKey("animuscle", data)
        skeletons.append(str(skel_root.GetPath()))

    _export(stage, path, suffix, force)
    return {"path": str(path), "frames": int(codes.size), "start_time_code": int(codes[0]),
            "end_time_code": int(codes[-1]), "time_codes_per_second": rate, "up_axis": up_axis,
            "meters_per_unit": meters_per_unit, "joints": [j.path.rsplit("/", 1)[-1] for j in JOINTS],
            "skeletons": skeletons}


def _usd_dict(data: dict) -> dict:
    """A dict of plain values as USD dictionary values (see :func:`export_animations`)."""
    from pxr import Vt

    out = {}
    for key, value in data.items():
        if value is None:
            continue
        if isinstance(value, dict):
            value = _usd_dict(value)
        elif isinstance(value, (list, tuple, np.ndarray)):
            array = np.asarray(value, dtype=np.float64)
            value = Vt.Vec2dArray.FromNumpy(array) if array.ndim == 2 and array.shape[1] == 2 \
                else Vt.DoubleArray.FromNumpy(array.reshape(-1))
        out[key] = value
    return out


def _write_cache(stage, path, vertices, faces, codes, m, scale, block: int = 128):
    """A mesh with time-sampled points, vertex normals and extent (a geometry cache),
    converted in blocks of frames."""
    from pxr import Usd, UsdGeom, Vt

    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray([3] * len(faces)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(faces.astype(np.int32).ravel()))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    p_attr, n_attr, e_attr = mesh.CreatePointsAttr(), mesh.CreateNormalsAttr(), mesh.CreateExtentAttr()
    rot = m.T.astype(np.float32)
    for start in range(0, len(codes), block):
        chunk = vertices[start:start + block]
        pts = (chunk @ (scale * m.T)).astype(np.float32)
        nrm = _vertex_normals(chunk, faces, block) @ rot
        # per component: numpy's min over the middle axis of (b, V, 3) is ~15x slower
        extent = np.stack([np.stack([f(pts[..., k], 1) for k in range(3)], -1)
                           for f in (np.min, np.max)], 1)
        for i in range(pts.shape[0]):
            tc = Usd.TimeCode(codes[start + i])
            p_attr.Set(Vt.Vec3fArray.FromNumpy(pts[i]), tc)
            n_attr.Set(Vt.Vec3fArray.FromNumpy(nrm[i]), tc)
            e_attr.Set(Vt.Vec3fArray.FromNumpy(extent[i]), tc)


def _fit_blendshapes(vertices, knee_angle, knee_pos, k: int) -> dict:
    """PCA of a head's vertices (n, V, 3) in its shank frame: mean (V, 3), K shapes
    (K, V, 3) scaled so that the weights (n, K) stay within [-1, 1], and the fit error (m)."""
    n, nv, _ = vertices.shape
    local = np.einsum("nji,nvj->nvi", _rz(knee_angle), vertices - knee_pos[:, None])  # R^T (x - p)
    mean = local.mean(0)
    d = (local - mean).reshape(n, -1)
    u, sv, vt = np.linalg.svd(d, full_matrices=False)
    k = min(k, int(np.sum(sv > 1e-12 * max(sv[0], 1e-300))) if sv.size else 0)
    weights = u[:, :k] * sv[:k]
    shapes = vt[:k].reshape(k, nv, 3)
    err = np.linalg.norm((d - weights @ vt[:k]).reshape(n, nv, 3), axis=-1)
    peak = np.maximum(np.abs(weights).max(0), 1e-300) if k else np.ones(0)
    return {"mean": mean, "shapes": shapes * peak[:, None, None], "weights": weights / peak,
            "max_error": float(err.max()), "rms_error": float(np.sqrt(np.mean(err**2)))}


def _write_morph(stage, path, head, fit, faces, knee_rest, knee, skeleton_path, m, scale) -> list:
    """The head's mean shape skinned to its knee joint, with the fitted blend shapes."""
    from pxr import Gf, UsdGeom, UsdSkel, Vt

    pts = scale * (fit["mean"] + knee_rest) @ m.T  # the knee's rest rotation is the identity
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(pts.astype(np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray([3] * len(faces)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(faces.astype(np.int32).ravel()))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    reach = scale * np.abs(fit["shapes"]).max() if fit["shapes"].size else 0.0
    mesh.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(
        np.stack([pts.min(0) - reach, pts.max(0) + reach]).astype(np.float32)))
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skeleton_path])
    binding.CreateJointIndicesPrimvar(True, 1).Set(Vt.IntArray([knee]))
    binding.CreateJointWeightsPrimvar(True, 1).Set(Vt.FloatArray([1.0]))
    binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1.0))
    names, targets = [], []
    for j, shape in enumerate(fit["shapes"]):
        names.append(f"{head}_pc{j}")
        target = UsdSkel.BlendShape.Define(stage, path.AppendChild(f"pc{j}"))
        target.CreateOffsetsAttr(Vt.Vec3fArray.FromNumpy((scale * shape @ m.T).astype(np.float32)))
        targets.append(target.GetPath())
    binding.CreateBlendShapesAttr(Vt.TokenArray(names))
    binding.CreateBlendShapeTargetsRel().SetTargets(targets)
    return names


def _muscle_meshes(model, q, resolution):
    """Yield (head, vertices (n, V, 3) m, faces (F, 3)) one head at a time (bounded memory)."""
    from animuscle.spline_solid.gastrocnemius import (
        build_gastrocnemius,
        deform_gastrocnemius,
        iter_deformed_meshes,
    )

    g = build_gastrocnemius(model)
    yield from iter_deformed_meshes(g, model, deform_gastrocnemius(g, model, q), resolution)


def _write_grf(stage, scope_path, analysis, mask, pos, codes, m, scale):
    """Predicted and measured GRF per foot as a 2-point linear curve per frame."""
    from pxr import Usd, UsdGeom, Vt

    UsdGeom.Scope.Define(stage, scope_path)
    ankle = pos[:, [4, 8]]  # (n, 2, 3) fallback anchor where there is no centre of pressure
    sets = {"predicted": (analysis.predicted.force[mask], analysis.predicted.foot_cop[mask]),
            "measured": (analysis.measured_force[mask], analysis.measured_cop[mask])}
    for kind, (force, cop) in sets.items():
        for k, side in enumerate(("r", "l")):
            valid = np.all(np.isfinite(force[:, k]), 1) & np.all(np.isfinite(cop[:, k]), 1) \
                & (np.linalg.norm(np.nan_to_num(force[:, k]), axis=1) > 0)
            start = ankle[:, k].copy()
            start[valid, :2] = cop[valid, k]
            end = start.copy()
            end[valid, :2] += GRF_SCALE * force[valid, k]
            pts = (scale * np.stack([start, end], 1) @ m.T).astype(np.float32)
            curve = UsdGeom.BasisCurves.Define(stage, scope_path.AppendChild(f"{kind}_{side}"))
            curve.CreateTypeAttr(UsdGeom.Tokens.linear)
            curve.CreateCurveVertexCountsAttr(Vt.IntArray([2]))
            curve.CreateWidthsAttr(Vt.FloatArray([0.01 * scale]))
            curve.SetWidthsInterpolation(UsdGeom.Tokens.constant)
            p_attr, e_attr = curve.CreatePointsAttr(), curve.CreateExtentAttr()
            vis = curve.CreateVisibilityAttr()
            pad = 0.005 * scale
            for i, c in enumerate(codes):
                tc = Usd.TimeCode(c)
                p_attr.Set(Vt.Vec3fArray.FromNumpy(pts[i]), tc)
                e_attr.Set(Vt.Vec3fArray.FromNumpy(np.stack([pts[i].min(0) - pad, pts[i].max(0) + pad])), tc)
                vis.Set(UsdGeom.Tokens.inherited if valid[i] else UsdGeom.Tokens.invisible, tc)


def _export(stage, path: Path, suffix: str, force: bool) -> None:
    """Export to a temporary file with the right extension beside path, then rename."""
    from pxr import UsdUtils

    with atomic_path(path, force=force, suffix=suffix) as tmp:
        if suffix == ".usdz":
            with tempfile.TemporaryDirectory(dir=path.parent, prefix=f".{path.stem}.") as work:
                inner = Path(work) / f"{path.stem}.usdc"
                if not stage.GetRootLayer().Export(str(inner)):
                    raise OutputError(f"{path}: USD could not write the layer")
                os.unlink(tmp)
                if not UsdUtils.CreateNewUsdzPackage(str(inner), str(tmp)):
                    raise OutputError(f"{path}: USD could not write the package")
        elif not stage.GetRootLayer().Export(str(tmp), args={"format": "usdc"} if suffix == ".usd" else {}):
            raise OutputError(f"{path}: USD could not write the file")
