"""The ezc3d adapter: what a :class:`~animuscle.trial.Trial` needs from a C3D file, in SI units.

:func:`read_c3d` opens a file with ezc3d (after :func:`~animuscle.io.c3d_structure.inspect_c3d`
has checked it, so that ezc3d cannot crash on it) and turns its exceptions into
:class:`~animuscle.errors.C3DError`. The other functions read that ezc3d object:

- :func:`marker_points`: the 3D points that are positions, in m, NaN where missing;
- :func:`plate_samples`: each force plate's analog-rate samples, N, N·m, m (types 2 and 4
  computed from the analog channels, others through ezc3d's extraction);
- :func:`subject_mass_height`: the subject's mass (kg) and height (m) where the file has them;
- :func:`parameter`, :func:`strings`, :func:`numbers`: parameter values by group and name.

Everything stays in the laboratory frame; rotating to the animuscle frame is
:mod:`animuscle.trial`'s job.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..errors import C3DError, ForcePlateError, GapError, MarkerSetError
from ..skeleton.anthropometry import BODY_MASS_RANGE

__all__ = ["COMPUTED_PLATE_TYPES", "marker_points", "numbers", "parameter", "plate_samples",
           "plate_types", "read_c3d", "strings", "subject_mass_height"]

_LENGTH_UNITS = {"mm": 1e-3, "cm": 1e-2, "dm": 1e-1, "m": 1.0, "in": 0.0254, "inch": 0.0254}
_FORCE_UNITS = {"n": 1.0, "kn": 1e3}
#: m: a marker coordinate farther than this from the laboratory origin is a damaged sample (or a
#: wrong POINT:UNITS), not a position; the shared recordings stay within 5 m.
MAX_COORDINATE = 1e3
#: N and N·m: a plate force or moment (about the plate's centre) beyond these is a damaged sample
#: or calibration, not a measurement (plates are rated for tens of kN; the shared recordings stay
#: within 1.1 kN and 280 N·m).
MAX_PLATE_FORCE = 1e5
MAX_PLATE_MOMENT = 1e5
#: POINT parameters listing the labels of points that are model outputs, not positions.
_OUTPUT_TYPES = ("ANGLES", "FORCES", "MOMENTS", "POWERS", "SCALARS", "REACTIONS")


def read_c3d(path: Path, with_plates: bool):
    """ezc3d's object for ``path``; ``with_plates``: let it extract the force platforms."""
    try:
        import ezc3d
    except ImportError as exc:  # pragma: no cover - a dependency
        raise C3DError(f"{path}: ezc3d is not installed ({exc})") from None
    try:
        return ezc3d.c3d(str(path), extract_forceplat_data=with_plates)
    except Exception as exc:
        msg = " ".join(str(exc).split()) or type(exc).__name__
        raise C3DError(f"{path}: corrupted C3D file, ezc3d cannot read it: {msg}") from None


def parameter(params: Mapping, group: str, name: str):
    """ezc3d parameter value, groups and names matched case-insensitively; None if absent."""
    for g, entries in params.items():
        if g.upper() != group:
            continue
        for n, entry in entries.items():
            if n.upper() == name and isinstance(entry, dict) and "value" in entry:
                return entry["value"]
    return None


def strings(value) -> list[str]:
    """A parameter value as a list of str ([] for None)."""
    if value is None:
        return []
    if isinstance(value, str):
        return [value]
    return [str(v) for v in value]


def numbers(value) -> np.ndarray | None:
    """A numeric parameter value as a flat float64 array; None for text, absent or empty."""
    if value is None or isinstance(value, (list, str)):
        return None
    arr = np.asarray(value, dtype=np.float64).reshape(-1)
    return arr if arr.size else None


def _point_labels(params, n_points: int) -> list[str]:
    """POINT:LABELS (continued in LABELS2, LABELS3, ...), prefixes dropped, repeats numbered."""
    labels = strings(parameter(params, "POINT", "LABELS"))
    k = 2
    while len(labels) < n_points:
        more = parameter(params, "POINT", f"LABELS{k}")
        if more is None:
            break
        labels += strings(more)
        k += 1
    labels = labels[:n_points]
    labels += [f"POINT{i + 1}" for i in range(len(labels), n_points)]
    out, seen = [], {}
    for i, lab in enumerate(labels):
        name = lab.split(":")[-1].strip() or f"POINT{i + 1}"
        seen[name] = seen.get(name, 0) + 1
        out.append(name if seen[name] == 1 else f"{name}#{seen[name]}")
    return out


def marker_points(c, where: str) -> tuple[list[str], np.ndarray, np.ndarray]:
    """The 3D points of ezc3d's object ``c`` that are marker positions, in m, lab frame.

    Points the POINT group lists as model outputs (ANGLES, FORCES, MOMENTS, POWERS,
    SCALARS, REACTIONS) are left out. A frame of a marker is missing where a coordinate
    is not finite, all three are exactly 0, or its residual is negative. The length unit
    is POINT:UNITS, or, where that is absent or unknown, mm if the 99th percentile of the
    valid coordinates' magnitudes exceeds 20, else m. A coordinate beyond
    :data:`MAX_COORDINATE` raises C3DError naming the marker and the frame.

    Returns the labels (without subject prefix, ``"#2"`` appended to a repeated one),
    the positions (n_frames, n_markers, 3) with NaN where missing, and the validity
    mask (n_frames, n_markers).
    """
    params = c["parameters"]
    raw = np.asarray(c["data"]["points"], dtype=np.float64)
    if raw.ndim != 3 or raw.shape[1] == 0:
        raise MarkerSetError(f"{where}: the file has no 3D points")
    n_frames, n_points = raw.shape[2], raw.shape[1]
    if n_frames == 0:
        raise C3DError(f"{where}: the file has no frames")

    labels = _point_labels(params, n_points)
    outputs = set()
    for kind in _OUTPUT_TYPES:
        outputs.update(s.split(":")[-1].strip() for s in strings(parameter(params, "POINT", kind)))
    keep = [j for j, lab in enumerate(labels) if lab.split("#")[0] not in outputs]
    if not keep:
        raise MarkerSetError(f"{where}: the file's 3D points are all model outputs "
                             "(angles, forces, moments, powers), no marker")
    labels = [labels[j] for j in keep]

    units = strings(parameter(params, "POINT", "UNITS"))
    factor = _LENGTH_UNITS.get(units[0].strip().lower()) if units else None
    pts = np.ascontiguousarray(raw[:3, keep, :].transpose(2, 1, 0))  # (n_frames, n_markers, 3)
    resid = c["data"]["meta_points"]["residuals"]
    resid = np.asarray(resid, dtype=np.float64)[0, keep, :].T if np.size(resid) else None
    valid = np.isfinite(pts).all(axis=2) & ~(pts == 0.0).all(axis=2)
    if resid is not None and resid.shape == valid.shape:
        valid &= ~(resid < 0)
    if not valid.any():
        raise GapError(f"{where}: no marker has a single valid frame "
                       f"({len(labels)} markers, {n_frames} frames, all missing)")
    if factor is None:  # no or unknown units: judge from the size of the numbers
        factor = 1e-3 if np.percentile(np.abs(pts[valid]), 99) > 20.0 else 1.0
    pts[~valid] = np.nan
    pts *= factor
    far = np.abs(pts) > MAX_COORDINATE  # NaN compares False
    if far.any():
        f, j, k = np.argwhere(far)[0]
        raise C3DError(f"{where}: marker {labels[j]!r} at frame {f}: {'xyz'[k]} = {pts[f, j, k]:.3g} m, "
                       f"farther than {MAX_COORDINATE:g} m from the laboratory origin (a damaged "
                       f"sample, or POINT:UNITS {units[0].strip() if units else '(absent)'!r} wrong)")
    return labels, pts, valid


#: Plate types whose wrenches :func:`plate_samples` computes from the analog channels itself
#: (six channels Fx, Fy, Fz, Mx, My, Mz; type 4 through its calibration matrix); files with
#: another type are read with ezc3d's own extraction.
COMPUTED_PLATE_TYPES = (2, 4)


def _plate_parameters(where: str, params, i: int) -> dict:
    """Plate i's type, 0-based channels, corners (4, 3), origin (3,) and calibration matrix."""
    def values(name, shape):
        v = parameter(params, "FORCE_PLATFORM", name)
        a = np.asarray(v if v is not None else [], dtype=np.float64)
        if a.ndim != len(shape) + 1 or a.shape[-1] <= i or any(
                a.shape[d] < n for d, n in enumerate(shape)):
            raise ForcePlateError(f"{where}: force plate {i}: FORCE_PLATFORM:{name} is missing or "
                                  f"too short (shape {a.shape})")
        return a[(*(slice(0, n) for n in shape), i)]
    kind = int(np.ravel(parameter(params, "FORCE_PLATFORM", "TYPE"))[i])
    channel = values("CHANNEL", (6,)).astype(np.int64) - 1
    # CORNERS[j, c, i]: component j of corner c; ORIGIN[j, i]; CAL_MATRIX[r, c, i] (C3D's
    # first-index-fastest layout as ezc3d returns it)
    corners = values("CORNERS", (3, 4)).T
    origin = values("ORIGIN", (3,)).copy()
    if origin[2] > 0.0:  # the C3D convention puts the transducer below the surface: z <= 0
        origin = -origin
    cal = values("CAL_MATRIX", (6, 6)) if kind == 4 else np.eye(6)
    return {"type": kind, "channel": channel, "corners": corners, "origin": origin, "cal": cal}


def _plate_frame(where: str, i: int, corners: np.ndarray) -> np.ndarray:
    """The plate's axes in the lab (3, 3), columns x, y, z: x from corner 2 to corner 1, y towards
    corner 1 from corner 4 made orthogonal, z = x × y (the C3D corner order). Raises
    ForcePlateError when the corners span no plane (coincident or collinear)."""
    x = corners[0] - corners[1]
    y = corners[0] - corners[3]
    with np.errstate(all="ignore"):
        z = np.cross(x, y)
        y = np.cross(z, x)
        axes = [v / np.linalg.norm(v) for v in (x, y, z)]
    if not np.isfinite(axes).all():
        raise ForcePlateError(f"{where}: force plate {i}: FORCE_PLATFORM:CORNERS span no plane "
                              f"(corners {corners.tolist()})")
    return np.stack(axes, axis=1)


def _computed_wrenches(where: str, params, analogs: np.ndarray, i: int, *,
                       per_frame: int | None = None) -> dict:
    """Plate i's force, moment about its centre, centre of pressure and free moment, all
    (n_samples, 3) in the file's units and the lab frame, from its analog channels
    ``analogs`` (n_channels, n_samples), as the C3D force-plate description defines them for
    types 2 and 4: (F, M_o) = C · channels (C = I for type 2), M = M_o + F × o (o the
    transducer origin from the plate's centre, plate frame), CoP = (−M_y / F_z, M_x / F_z, 0),
    free moment T = M + F × CoP, each turned into the lab by the plate's axes R and the centre
    of pressure moved to the corners' mean. A non-finite analog sample raises ForcePlateError
    naming the channel and the sample (and the point frame, given ``per_frame``, the analog
    samples per point frame)."""
    p = _plate_parameters(where, params, i)
    if np.any((p["channel"] < 0) | (p["channel"] >= analogs.shape[0])):
        raise ForcePlateError(f"{where}: force plate {i}: FORCE_PLATFORM:CHANNEL names channels "
                              f"{(p['channel'] + 1).tolist()}, the file has {analogs.shape[0]}")
    channels = analogs[p["channel"]]
    bad = ~np.isfinite(channels)
    if bad.any():  # a damaged sample: name it rather than let NaN run through the matrix product
        row, sample = np.argwhere(bad)[0]
        c = int(p["channel"][row])
        labels = strings(parameter(params, "ANALOG", "LABELS"))
        label = f" ({labels[c].strip()!r})" if c < len(labels) else ""
        frame = f" (point frame {sample // per_frame})" if per_frame else ""
        raise ForcePlateError(f"{where}: force plate {i}: analog channel {c + 1}{label} is "
                              f"{channels[row, sample]} at analog sample {sample}{frame}")
    R = _plate_frame(where, i, p["corners"])
    # Overflow (absurd calibration or samples) leaves inf, which plate_samples refuses by name;
    # F_z = 0 leaves the centre of pressure undefined, as in ezc3d.
    with np.errstate(all="ignore"):
        data = p["cal"] @ channels                                            # (6, n)
        force, moment = data[:3], data[3:] + np.cross(data[:3], p["origin"], axis=0)
        cop = np.stack([-moment[1] / force[2], moment[0] / force[2], np.zeros(force.shape[1])])
        free = moment + np.cross(force, cop, axis=0)
        return {"force": (R @ force).T, "moment": (R @ moment).T,
                "center_of_pressure": (R @ cop).T + p["corners"].mean(axis=0), "Tz": (R @ free).T,
                "corners": p["corners"]}


def plate_types(params) -> tuple[int, ...]:
    """The FORCE_PLATFORM:TYPE of each used plate (empty when the file has none)."""
    used = numbers(parameter(params, "FORCE_PLATFORM", "USED"))
    kinds = numbers(parameter(params, "FORCE_PLATFORM", "TYPE"))
    if used is None or used[0] <= 0 or kinds is None:
        return ()
    return tuple(int(t) for t in kinds[: int(used[0])])


def plate_samples(where: str, c, n_frames: int) -> list[dict]:
    """Every plate's analog-rate samples, in SI units and in the lab frame.

    ``c``: the ezc3d object. Plates of :data:`COMPUTED_PLATE_TYPES` are computed from its
    analog channels (:func:`_computed_wrenches`, equal to ezc3d's extraction to round-off and
    much faster); any other type needs ``c`` read with ezc3d's force-platform extraction.
    n_frames : the point frames to keep. Returns dicts of force (N), moment (N·m, about the
    plate's centre), cop (m) and free_moment (N·m), each (n_frames * k, 3), corners (4, 3)
    m, k, the number of analog samples per point frame (from the header's frame count),
    and index, the 0-based plate number. The force is the one the plate measures, not yet
    signed as the force on the body. Non-finite forces, moments or corners, and forces or
    moments beyond :data:`MAX_PLATE_FORCE` / :data:`MAX_PLATE_MOMENT`, raise ForcePlateError.
    """
    params = c["parameters"]
    points = c["header"]["points"]
    n_header_frames = int(points["last_frame"]) - int(points["first_frame"]) + 1
    kinds = plate_types(params)
    extracted = c["data"].get("platform", [])
    if any(t not in COMPUTED_PLATE_TYPES for t in kinds) and len(extracted) < len(kinds):
        raise ForcePlateError(f"{where}: force plate types {list(kinds)} need ezc3d's extraction")
    analogs = None
    out = []
    for i, kind in enumerate(kinds):
        if kind in COMPUTED_PLATE_TYPES:
            if analogs is None:
                analogs = np.asarray(c["data"]["analogs"], dtype=np.float64)[0]
            per_frame = max(analogs.shape[1] // max(n_header_frames, 1), 1)
            fp = _computed_wrenches(where, params, analogs, i, per_frame=per_frame)
            pos_unit, force_unit = _point_units(params), _plate_force_units(params)
        else:
            fp = extracted[i]
            pos_unit, force_unit = str(fp["unit_position"]), str(fp["unit_force"])
            fp = {k: np.asarray(fp[k], dtype=np.float64).T for k in
                  ("force", "moment", "center_of_pressure", "Tz", "corners")}
        pos_f = _LENGTH_UNITS.get(pos_unit.strip().lower())
        force_f = _FORCE_UNITS.get(force_unit.strip().lower())
        if pos_f is None or force_f is None:
            raise ForcePlateError(f"{where}: force plate {i}: unknown units {force_unit!r} / {pos_unit!r}")
        F = fp["force"] * force_f
        k = F.shape[0] // max(n_header_frames, 1)
        if k < 1:
            raise ForcePlateError(f"{where}: force plate {i} has no analog samples")
        m = n_frames * k
        sample = {
            "force": F[:m],
            "moment": fp["moment"][:m] * (force_f * pos_f),  # e.g. N·mm -> N·m
            "cop": fp["center_of_pressure"][:m] * pos_f,
            "free_moment": fp["Tz"][:m] * (force_f * pos_f),
            "corners": fp["corners"] * pos_f,
            "k": k, "index": i}
        if not (np.isfinite(sample["force"]).all() and np.isfinite(sample["moment"]).all()
                and np.isfinite(sample["corners"]).all()):
            raise ForcePlateError(f"{where}: force plate {i} has non-finite force, moment or corners")
        for key, limit, unit in (("force", MAX_PLATE_FORCE, "N"), ("moment", MAX_PLATE_MOMENT, "N·m")):
            beyond = np.abs(sample[key]) > limit
            if beyond.any():
                s, axis = np.argwhere(beyond)[0]
                raise ForcePlateError(
                    f"{where}: force plate {i}: {key} {'xyz'[axis]} = {sample[key][s, axis]:.3g} {unit} at "
                    f"analog sample {s} (point frame {s // k}), beyond {limit:g} {unit}: a damaged "
                    "sample or calibration (ANALOG:SCALE, FORCE_PLATFORM:CAL_MATRIX, units)")
        out.append(sample)
    return out


def _point_units(params) -> str:
    """POINT:UNITS (ezc3d's rule for plate positions: metres when absent)."""
    units = strings(parameter(params, "POINT", "UNITS"))
    return units[0] if units else "m"


def _plate_force_units(params) -> str:
    """FORCE_PLATFORM:UNITS (newtons when absent)."""
    units = strings(parameter(params, "FORCE_PLATFORM", "UNITS"))
    return units[0] if units else "N"


def subject_mass_height(params) -> tuple[float | None, float | None]:
    """Mass (kg) and height (m) from PROCESSING, SUBJECT or SUBJECTS, where present."""
    mass = height = None
    groups = {g.upper(): g for g in params}
    for gname in ("PROCESSING", "SUBJECT", "SUBJECTS"):
        if gname not in groups:
            continue
        entries = {n.upper(): e for n, e in params[groups[gname]].items()
                   if isinstance(e, dict) and "value" in e}
        values = {}
        for key in ("BODYMASS", "BODY_MASS", "MASS", "WEIGHT", "HEIGHT", "BODYHEIGHT", "BODY_HEIGHT"):
            v = numbers(entries[key]["value"]) if key in entries else None
            if v is not None:
                values[key] = float(v[0])
        # a LABELS / VALUES table (Schreiber & Moissenet: SUBJECT:LABELS = weight, height, ...)
        if "LABELS" in entries and "VALUES" in entries:
            labs = [s.strip().upper() for s in strings(entries["LABELS"]["value"])]
            vals = numbers(entries["VALUES"]["value"])
            if vals is not None:
                # A file may hold more labels than values, or fewer: pair what is there.
                for lab, v in zip(labs, vals, strict=False):
                    values.setdefault(lab, float(v))
        for key in ("BODYMASS", "BODY_MASS", "MASS", "WEIGHT"):
            v = values.get(key)
            if mass is None and v is not None and BODY_MASS_RANGE[0] <= v <= BODY_MASS_RANGE[1]:
                mass = v
        for key in ("HEIGHT", "BODYHEIGHT", "BODY_HEIGHT"):
            v = values.get(key)
            if height is None and v is not None and math.isfinite(v) and v > 0.0:
                if v > 300.0:
                    v *= 1e-3  # mm
                elif v > 3.0:
                    v *= 1e-2  # cm
                if 0.3 <= v <= 3.0:
                    height = v
    return mass, height
