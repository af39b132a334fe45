"""Regenerate the default sagittal muscle set, ``animuscle/assets/muscles.toml``.

    python scripts/make_default_muscles.py [GAIT10DOF18MUSC.osim] [-o OUTPUT]

(default model: ``$ANIMUSCLE_DATA/opensim_models/Gait10dof18musc/gait10dof18musc.osim``).

The nine muscles per leg of DESIGN §4.4 are the nine of OpenSim's gait10dof18musc (Seth's planar
reduction of gait2392; Delp et al. 1990 paths and parameters, muscles lumped by Anderson). This
script takes the right leg's parameters and paths from that file and re-expresses every path point
in the 7-segment model's segment frames at the reference (unscaled) proportions:

- pelvis points relative to the right hip joint centre (the HAT frame has its origin at the hip);
- femur points in the thigh frame (origin at the hip), tibia points in the shank frame with its
  origin at the knee joint centre at knee angle 0, talus/calcaneus/toes points in the foot frame
  (origin at the ankle). At the default pose every gait10dof18musc frame is parallel to ground, as
  are the 7-segment frames at q = 0, so this is a translation per segment.
- The knee. gait10dof18musc's tibia translates with the knee angle (Yamaguchi & Zajac 1989):
  a tibia point p sits at t(θ) + Rz(θ) p in the femur, θ = OpenSim's knee angle = minus our knee
  flexion, t(θ) two SimmSplines. The 7-segment knee is a pin at k0 = t(0). So that every
  muscle's length is gait10dof18musc's at every knee angle, the points on one side of the knee
  of each knee-crossing muscle become moving points (functions of knee flexion): femur points
  x' = x − (t(θ) − k0) when all its points above the knee are on the femur (vasti, biceps femoris
  short head, gastrocnemius), else tibia points p' = p + Rz(−θ)(t(θ) − k0) (hamstrings, rectus
  femoris). They are tabulated on a knee-flexion grid and read back as SimmSplines.

The output names its source per value; the loader (:func:`animuscle.muscles.default_muscle_set`)
scales it to a subject.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

from animuscle.io.osim import read_osim
from animuscle.muscles import KinematicChain, crossed_coordinates, muscle_set_from_osim
from animuscle.muscles.emg import DEFAULT_MUSCLES

ASSET = Path(__file__).resolve().parent.parent / "animuscle" / "assets" / "muscles.toml"

# default-set name -> gait10dof18musc right-leg muscle
OPENSIM_NAME = {
    "iliopsoas": "iliopsoas_r", "gluteus_maximus": "glut_max_r", "hamstrings": "hamstrings_r",
    "rectus_femoris": "rect_fem_r", "vasti": "vasti_r", "biceps_femoris_short_head": "bifemsh_r",
    "gastrocnemius": "gastroc_r", "soleus": "soleus_r", "tibialis_anterior": "tib_ant_r",
}
SEGMENT = {"pelvis": "hat", "femur_r": "thigh", "tibia_r": "shank", "talus_r": "foot", "calcn_r": "foot",
           "toes_r": "foot"}
# knee flexion grid of the tabulated points, rad: gait10dof18musc's knee range (-120° to 10° of
# OpenSim's knee angle) every 1°, joined by the knots of the source's knee functions (the patella
# points' splines have knots 0.01° apart at 0: a near-kink a uniform grid would smooth away)
UNIFORM_GRID = np.deg2rad(np.arange(-10.0, 120.0 + 0.5, 1.0))
SOURCE = ("gait10dof18musc.osim (OpenSim models, A. Seth; Delp et al. 1990, IEEE TBME 37:757; "
          "lumped by F. C. Anderson; CC BY 3.0)")


def _fmt(x) -> str:
    return repr(round(float(x), 12))


def _array(a) -> str:
    return "[" + ", ".join(_fmt(x) for x in np.ravel(a)) + "]"


def _knee(model):
    """The right knee's translation t(θ) (2 SimmSplines, x and y) of OpenSim's knee angle θ."""
    joint = next(j for j in model.joints if j.name == "knee_r")
    tx, ty = (next(ax.function for ax in joint.transform
                   if ax.kind == "translation" and ax.coordinate and ax.axis[i] == 1.0) for i in (0, 1))
    return lambda theta: np.stack([tx.value(theta), ty.value(theta), np.zeros_like(theta)], -1)


def _knee_grid(model, muscles) -> np.ndarray:
    """UNIFORM_GRID joined by every knot (as knee flexion) of the functions of the right knee angle
    that move the knee or a muscle point, inside the grid's range; knots closer than 1e-9 rad
    merge."""
    knots = [UNIFORM_GRID]
    joint = next(j for j in model.joints if j.name == "knee_r")
    functions = [ax.function for ax in joint.transform if ax.coordinate == "knee_angle_r"]
    functions += [f for path in muscles.paths for p in path.points if p.moving is not None
                  for f in p.moving.functions]
    knots += [-np.asarray(f.x) for f in functions if hasattr(f, "x")]
    grid = np.unique(np.concatenate(knots))
    grid = grid[(grid >= UNIFORM_GRID[0]) & (grid <= UNIFORM_GRID[-1])]
    return grid[np.concatenate([[True], np.diff(grid) > 1e-9])]


def _origins(model) -> dict[str, np.ndarray]:
    """Each right-leg body's origin (3,) in ground at the default pose (every frame unrotated)."""
    by_child = {j.child_body: j for j in model.joints}
    out = {"ground": np.zeros(3)}

    def origin(body):
        if body not in out:
            j = by_child[body]
            t = np.zeros(3)
            for ax in j.transform:
                if ax.kind == "translation":
                    t = t + ax.axis * float(ax.function.value(np.zeros(())))
            out[body] = origin(j.parent_body) + j.parent_frame.translation + t - j.child_frame.translation
        return out[body]

    for b in ("pelvis", "femur_r", "tibia_r", "talus_r", "calcn_r", "toes_r"):
        origin(b)
    return out


def default_set_toml(osim_file: Path) -> str:
    model = read_osim(osim_file)
    chain = KinematicChain.from_osim(model)
    muscles = muscle_set_from_osim(model, muscles=[OPENSIM_NAME[m] for m in DEFAULT_MUSCLES])
    crossed = dict(zip(muscles.names, crossed_coordinates(muscles, chain), strict=True))
    org = _origins(model)
    hip, knee0, ankle = org["femur_r"], org["tibia_r"], org["talus_r"]
    frame_origin = {"hat": hip, "thigh": hip, "shank": knee0, "foot": ankle}
    t = _knee(model)
    grid = _knee_grid(model, muscles)
    theta = -grid
    shift = t(theta) - t(np.zeros(()))                               # (n_grid, 3), in the femur
    c, s = np.cos(theta), np.sin(theta)
    # Rz(-θ) shift: the shift seen in the tibia frame
    shift_tibia = np.stack([c * shift[:, 0] + s * shift[:, 1], -s * shift[:, 0] + c * shift[:, 1],
                            shift[:, 2]], -1)
    masses = {b.name: b.mass for b in model.bodies}
    body_mass = sum(masses.values())
    heel = org["calcn_r"] - ankle
    toe = org["toes_r"] - ankle
    lines = [
        "# The default sagittal muscle set: nine muscles per leg (DESIGN §4.4). GENERATED by",
        "# `python scripts/make_default_muscles.py` from " + SOURCE + ";",
        "# regenerate rather than editing this file.",
        "#",
        "# Right-leg values, SI units (m, N, rad); the left leg mirrors them (z -> -z). Points are in",
        "# the 7-segment model's segment frames (x forward, y up, z right at q = 0) at the reference",
        "# proportions below: hat from the hip joint centre, thigh from the hip, shank from the knee",
        "# (at knee angle 0), foot from the ankle. A tabulated point's location is a natural-spline",
        "# (SimmSpline) function of knee flexion on `knee_grid_rad` (see the script's docstring:",
        "# the Yamaguchi-Zajac knee translation of the source model moved onto the muscle points).",
        "",
        "[reference]",
        f'source = "{SOURCE}"',
        f"body_mass_kg = {_fmt(body_mass)}  # sum of the model's body masses",
        f"knee_in_thigh_m = {_array((knee0 - hip)[:2])}  # knee joint centre at knee angle 0",
        f"ankle_in_shank_m = {_array((ankle - knee0)[:2])}",
        f"heel_in_foot_m = {_array(heel[:2])}  # calcaneus origin",
        f"toe_in_foot_m = {_array(toe[:2])}  # metatarsophalangeal joint",
        f"knee_grid_rad = {_array(grid)}",
        "",
    ]
    for name, m in zip(DEFAULT_MUSCLES, range(muscles.n_muscles), strict=True):
        osim_name = muscles.names[m]
        mu = next(x for x in model.muscles if x.name == osim_name)
        crosses_knee = "knee_angle_r" in crossed[osim_name]
        points = muscles.paths[m].points
        above = [p for p in points if SEGMENT[p.segment] in ("hat", "thigh")]
        moved_side = ("thigh" if all(SEGMENT[p.segment] == "thigh" for p in above) else "shank") \
            if crosses_knee else None
        params = {**mu.curves}
        lines += [
            "[[muscle]]",
            f'name = "{name}"',
            f'opensim_name = "{osim_name}"',
            f'source = "{SOURCE}"',
            f"max_isometric_force_n = {_fmt(mu.max_isometric_force)}",
            f"optimal_fibre_length_m = {_fmt(mu.optimal_fiber_length)}",
            f"tendon_slack_length_m = {_fmt(mu.tendon_slack_length)}",
            f"pennation_at_optimum_rad = {_fmt(mu.pennation_angle_at_optimal)}",
            f"max_contraction_velocity = {_fmt(mu.max_contraction_velocity)}  # optimal fibre lengths/s",
            f"minimum_activation = {_fmt(mu.properties.get('minimum_activation', 0.0))}",
            f'curve_family = "{muscles.curve_family}"',
        ]
        for curve, values in params.items():
            if values:
                lines.append(f"curves.{curve} = {{ " + ", ".join(
                    f"{k} = {_fmt(v)}" for k, v in values.items()) + " }")
        for p in points:
            seg = SEGMENT[p.segment]
            where = org[p.segment] - frame_origin[seg]
            lines += ["", "[[muscle.point]]", f'name = "{p.name.replace("_r-", "-")}"', f'segment = "{seg}"']
            if p.conditional is not None:
                cond = p.conditional
                coord = cond.coordinate
                lo, hi = (-cond.upper, -cond.lower) if coord == "knee_angle_r" else (cond.lower, cond.upper)
                lines.append(f'conditional = {{ coordinate = "{_ours(coord)}", lower = {_fmt(lo)}, '
                             f"upper = {_fmt(hi)} }}")
            if p.moving is not None:
                if set(p.moving.coordinates) != {"knee_angle_r"}:
                    sys.exit(f"{osim_file}: point {p.name} moves with {p.moving.coordinates}")
                local = np.stack([f.value(theta) for f in p.moving.functions], -1)
            else:
                local = np.broadcast_to(p.location, (theta.size, 3))
            table = local + where
            if moved_side == seg == "thigh":
                table = table - shift
            elif moved_side == seg == "shank":
                table = table + shift_tibia
            elif p.moving is None:
                lines.append(f"location_m = {_array(table[0])}")
                continue
            for axis, col in zip("xyz", table.T, strict=True):
                lines.append(f"{axis}_of_knee_flexion_m = {_array(col)}")
        lines.append("")
    return "\n".join(lines)


def _ours(coordinate: str) -> str:
    return {"knee_angle_r": "knee_flexion", "hip_flexion_r": "hip_flexion",
            "ankle_angle_r": "ankle_dorsiflexion"}[coordinate]


def main(argv=None) -> int:
    data = Path(os.environ.get("ANIMUSCLE_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
    default = data / "opensim_models" / "Gait10dof18musc" / "gait10dof18musc.osim"
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("model", nargs="?", type=Path, default=default)
    p.add_argument("-o", "--output", type=Path, default=ASSET)
    args = p.parse_args(argv)
    text = default_set_toml(args.model)
    tmp = args.output.with_suffix(".tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(args.output)
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
