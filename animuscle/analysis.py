"""One trial end to end: kinematics, bottom-up and top-down inverse dynamics, tables, plots.

Bottom-up: the measured ground reactions (low-pass filtered at the kinematic cut-off, as
inverse dynamics needs) act on the feet at their measured centres of pressure; the joint
moments follow, and what is left on the pelvis, tau[:, :3], is the residual: a
dynamically consistent trial leaves little. It is computed only on frames where every
foot on the ground stands on a plate (NaN elsewhere).

Top-down: the reactions predicted from the kinematics alone
(:func:`animuscle.skeleton.contact.predict_ground_reactions`) act at each foot's assumed
centre of pressure; there is no residual by construction.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .filtering import lowpass
from .output import atomic_path, save_figure
from .skeleton import COORDINATES, Wrench, inverse_dynamics
from .skeleton.contact import (ContactPhases, GroundReactions, detect_contacts,
                               measured_foot_reactions, predict_ground_reactions)
from .skeleton.anthropometry import DEFAULT_TABLE
from .skeleton.kinematics import Kinematics, build_model, kinematics
from .skeleton.model import SagittalModel, segment_kinematics

__all__ = ["TrialAnalysis", "analyze_trial", "write_analysis", "write_muscles"]
FOOT_NAMES = ("foot_r", "foot_l")


@dataclass(frozen=True)
class TrialAnalysis:
    """Results for one trial, all arrays over the usable frames ``kin.frames``.

    measured_force, measured_cop : (n, 2, 2) filtered plate loads per foot [frame, side, xy].
    bottom_up : (n, 9) generalised forces with the measured loads (NaN off the plates).
    top_down : (n, 9) generalised forces with the predicted loads.
    valid : (n,) bool, frames where every foot on the ground stands on a plate.
    """

    path: str
    mass: float
    model: SagittalModel
    kin: Kinematics
    phases: ContactPhases
    predicted: GroundReactions
    measured_force: np.ndarray
    measured_cop: np.ndarray
    valid: np.ndarray
    bottom_up: np.ndarray
    top_down: np.ndarray

    @property
    def residual(self) -> np.ndarray:
        """(n, 3) force x, y (N) and moment about the mid-hip point (N·m) left on the HAT."""
        return self.bottom_up[:, :3]


def _loads(force, cop) -> dict:
    cop = np.nan_to_num(cop)
    return {name: Wrench(force[:, k], cop[:, k]) for k, name in enumerate(FOOT_NAMES)}


def analyze_trial(trial, mass: float | None = None, table: str = DEFAULT_TABLE,
                  cutoff: float = 6.0, rule: str = "smooth") -> TrialAnalysis:
    """Kinematics, measured and predicted reactions and both inverse dynamics of a trial."""
    path = str(trial.path)
    mass = trial.mass if mass is None else mass
    kin = kinematics(trial, cutoff, table)
    model = build_model(kin.points, mass, trial.height, table, path)
    sk = segment_kinematics(model, kin.q, kin.qd, kin.qdd)
    phases = detect_contacts(model, sk, kin.q, trial.rate)
    predicted = predict_ground_reactions(model, kin.q, kin.qd, kin.qdd, phases, rule,
                                         hat_com=kin.points.hat_com, rate=trial.rate)
    top_down = inverse_dynamics(model, kin.q, kin.qd, kin.qdd,
                                _loads(predicted.force, predicted.foot_cop))
    n = kin.q.shape[0]
    if trial.plates:
        force, cop, on_plate = measured_foot_reactions(trial.plates, kin.frames, kin.points.heel3d,
                                                       kin.points.toe3d)
        # Filter forces and the moments F_y·cop so the centre of pressure stays consistent.
        f = lowpass(force.reshape(n, -1), trial.rate, cutoff).reshape(n, 2, 2)
        m = lowpass(np.nan_to_num(force[..., 1:] * cop).reshape(n, -1), trial.rate, cutoff).reshape(n, 2, 2)
        loaded = f[..., 1] > 20.0
        cop_f = np.where(loaded[..., None], m / np.where(loaded, f[..., 1], 1.0)[..., None], np.nan)
        f = np.where(loaded[..., None], f, 0.0)
        valid = phases.contact.any(1) & np.all(~phases.contact | on_plate, axis=1)
        bottom_up = inverse_dynamics(model, kin.q, kin.qd, kin.qdd, _loads(f, cop_f))
        bottom_up[~valid] = np.nan
    else:
        f = np.full((n, 2, 2), np.nan)
        cop_f = f.copy()
        valid = np.zeros(n, dtype=bool)
        bottom_up = np.full((n, 9), np.nan)
    return TrialAnalysis(path, float(mass), model, kin, phases, predicted, f, cop_f, valid,
                         bottom_up, top_down)


MOMENT_HEADERS = {
    3: "hip_flexion_moment_r", 4: "knee_flexion_moment_r", 5: "ankle_dorsiflexion_moment_r",
    6: "hip_flexion_moment_l", 7: "knee_flexion_moment_l", 8: "ankle_dorsiflexion_moment_l",
}


def _write_csv(path: Path, comment: str, header, columns, decimals: int, force: bool) -> None:
    """One commented CSV, written atomically: ``# animuscle analyze: <comment>``, the
    header row, then the columns side by side rounded to ``decimals``."""
    with atomic_path(path, force=force) as tmp, open(tmp, "w", newline="") as fh:
        fh.write(f"# animuscle analyze: {comment}\n")
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(np.column_stack(columns).round(decimals).tolist())


def write_analysis(a: TrialAnalysis, out_dir: Path, *, plots: bool = True,
                   force: bool = False) -> list[Path]:
    """Write ``<stem>_analysis.csv`` (and PNG plots) into out_dir; returns the paths.

    Columns: time (s); q (m, rad); internal joint moments, bottom-up and top-down, in N·m
    and N·m/kg, positive = flexor / dorsiflexor (extensor and plantarflexor moments are
    negative); measured and predicted GRF per foot (N, x forward, y up, acting on the
    body); the bottom-up residual on the HAT (N, N·m).
    """
    out_dir = Path(out_dir)
    stem = Path(a.path).stem
    header = ["time_s"] + [f"{c}_{'m' if k < 2 else 'rad'}" for k, c in enumerate(COORDINATES)]
    columns = [a.kin.time] + [a.kin.q[:, k] for k in range(9)]
    for label, tau in (("bottom_up", a.bottom_up), ("top_down", a.top_down)):
        for k, name in MOMENT_HEADERS.items():
            header += [f"{name}_{label}_Nm", f"{name}_{label}_Nm_per_kg"]
            columns += [tau[:, k], tau[:, k] / a.mass]
    for k, side in enumerate(("r", "l")):
        for j, axis in enumerate(("x", "y")):
            header += [f"grf_measured_{axis}_{side}_N", f"grf_predicted_{axis}_{side}_N"]
            columns += [a.measured_force[:, k, j], a.predicted.force[:, k, j]]
    header += ["residual_force_x_N", "residual_force_y_N", "residual_moment_Nm"]
    columns += [a.residual[:, 0], a.residual[:, 1], a.residual[:, 2]]
    csv_path = out_dir / f"{stem}_analysis.csv"
    _write_csv(csv_path, "internal joint moments, + = flexor/dorsiflexor, - = extensor/plantarflexor; "
               f"GRF on the body, x forward, y up; mass {a.mass:.2f} kg; table {a.model.table}",
               header, columns, 6, force)
    written = [csv_path]
    if plots:
        written.append(_plot(a, out_dir / f"{stem}_analysis.png", force))
    return written


def _plot(a: TrialAnalysis, path: Path, force: bool) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = a.kin.time
    fig, axes = plt.subplots(3, 3, figsize=(13, 9), sharex=True)
    names = ("hip flexion", "knee flexion", "ankle dorsiflexion")
    for j in range(3):
        for k, (side, colour) in enumerate((("right", "tab:red"), ("left", "tab:blue"))):
            axes[0, j].plot(t, np.degrees(a.kin.q[:, 3 + 3 * k + j]), color=colour, label=side)
            axes[1, j].plot(t, a.bottom_up[:, 3 + 3 * k + j] / a.mass, color=colour, label=f"{side} bottom-up")
            axes[1, j].plot(t, a.top_down[:, 3 + 3 * k + j] / a.mass, color=colour, ls=":", label=f"{side} top-down")
        axes[0, j].set_title(f"{names[j]} angle (deg)")
        axes[1, j].set_title(f"{names[j]} moment (N·m/kg, + flexor)")
    bw = a.mass * a.model.gravity
    for j, (axis, title) in enumerate(((1, "vertical GRF (BW)"), (0, "anterior-posterior GRF (BW)"))):
        for k, colour in ((0, "tab:red"), (1, "tab:blue")):
            axes[2, j].plot(t, a.measured_force[:, k, axis] / bw, color=colour, label="measured" if k == 0 else None)
            axes[2, j].plot(t, a.predicted.force[:, k, axis] / bw, color=colour, ls="--",
                            label="predicted" if k == 0 else None)
        axes[2, j].set_title(title)
    axes[2, 2].plot(t, a.residual[:, 0] / bw, label="x")
    axes[2, 2].plot(t, a.residual[:, 1] / bw, label="y")
    axes[2, 2].set_title("bottom-up residual force on HAT (BW)")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    for ax in axes[2]:
        ax.set_xlabel("time (s)")
    fig.suptitle(Path(a.path).name)
    fig.tight_layout()
    return save_figure(fig, path, force=force)


# ------------------------------------------------------------------ gastrocnemius outputs

def write_muscles(a: TrialAnalysis, out_dir: Path, *, plots: bool = True, meshes: bool = False,
                  force: bool = False, mesh_resolution=(8, 8, 24)) -> list[Path]:
    """The gastrocnemius over the trial: ``<stem>_muscles.csv`` (and PNG, and meshes).

    The four heads (:mod:`animuscle.spline_solid.gastrocnemius`) are built from the
    trial's model and deformed by its coordinates. Columns per head: fibre length (m,
    mean over fibres of their belly part), fibre stretch (deformed / rest), volume (cm^3,
    tendon included) and origin-insertion length (m). With ``meshes``, also
    ``<stem>_muscle_meshes.npz``: ``time_s`` (n,), ``heads``, and per head
    ``<head>_vertices`` (n, n_vertices, 3) m and ``<head>_faces`` (n_faces, 3).
    """
    from .spline_solid.gastrocnemius import (HEADS, analyze_gastrocnemius,
                                             deformed_meshes)

    out_dir = Path(out_dir)
    stem = Path(a.path).stem
    m = analyze_gastrocnemius(a.model, a.kin.q)
    header, columns = ["time_s"], [a.kin.time]
    for k, head in enumerate(HEADS):
        header += [f"{head}_fibre_length_m", f"{head}_stretch", f"{head}_volume_cm3",
                   f"{head}_mtu_length_m"]
        columns += [m.measures.fibre_length[:, k], m.measures.stretch[:, k],
                    m.measures.volume[:, k] * 1e6, m.motion.length[:, k]]
    csv_path = out_dir / f"{stem}_muscles.csv"
    rest = ", ".join(f"{h} {v * 1e6:.1f} cm3 / {g * 1e3:.1f} g"
                     for h, v, g in zip(HEADS, m.muscle.rest_volume, m.muscle.mass))
    _write_csv(csv_path, "gastrocnemius heads as B-spline fibre solids; fibre length = mean belly "
               "fibre arc length, stretch = deformed / rest belly fibre length, volume incl. "
               f"tendon; rest volume / mass: {rest}", header, columns, 7, force)
    written = [csv_path]
    if plots:
        written.append(_plot_muscles(a, m, out_dir / f"{stem}_muscles.png", force))
    if meshes:
        path = out_dir / f"{stem}_muscle_meshes.npz"
        arrays = {"time_s": a.kin.time, "heads": np.array(HEADS)}
        for head, (vertices, faces) in deformed_meshes(m.muscle, a.model, m.motion,
                                                       mesh_resolution).items():
            arrays[f"{head}_vertices"], arrays[f"{head}_faces"] = vertices, faces
        with atomic_path(path, force=force) as tmp, open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)
        written.append(path)
    return written


def _plot_muscles(a: TrialAnalysis, m, path: Path, force: bool) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .spline_solid.gastrocnemius import HEADS

    t = a.kin.time
    style = {"medial_r": ("tab:red", "-"), "lateral_r": ("tab:red", "--"),
             "medial_l": ("tab:blue", "-"), "lateral_l": ("tab:blue", "--")}
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8), sharex=True)
    for k, head in enumerate(HEADS):
        colour, ls = style[head]
        axes[0].plot(t, 100 * m.measures.fibre_length[:, k], color=colour, ls=ls, label=head)
        axes[1].plot(t, m.measures.stretch[:, k], color=colour, ls=ls, label=head)
        axes[2].plot(t, 100 * (m.measures.volume[:, k] / m.muscle.rest_volume[k] - 1),
                     color=colour, ls=ls, label=head)
    axes[0].set_title("belly fibre length (cm)")
    axes[1].set_title("fibre stretch (deformed / rest)")
    axes[2].set_title("volume change from rest (%)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        ax.set_xlabel("time (s)")
    fig.suptitle(f"{Path(a.path).name}: gastrocnemius")
    fig.tight_layout()
    return save_figure(fig, path, force=force)
