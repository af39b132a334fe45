"""``animuscle muscles``: the files it writes, their layout as OpenSim reads it, the JSON
summary, the moment balance, and one-line errors (exit 2) for the bad inputs issue 13 lists."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from animuscle.cli import main
from animuscle.io.opensim_storage import Storage, read_storage, write_storage

pytestmark = pytest.mark.realdata

WALK = ("opensim_models", "Gait10dof18musc")


@pytest.fixture(scope="module")
def walk(data_dir):
    return data_dir.joinpath(*WALK)


def _opensim_args(walk, out, model=None, motion=None):
    return ["muscles", "--osim", str(model or walk / "subject01.osim"),
            "--motion", str(motion or walk / "IK" / "subject01_walk_IK.mot"),
            "--external-loads", str(walk / "ExperimentalData" / "subject01_walk_grf.xml"),
            "-o", str(out)]


def _strict(text):
    def refuse(name):
        raise AssertionError(f"not strict JSON: {name}")
    return json.loads(text, parse_constant=refuse)


def _read_csv(path):
    with open(path, newline="") as fh:
        lines = fh.read().splitlines()
    comments = [line for line in lines if line.startswith("#")]
    rows = list(csv.reader(line for line in lines if not line.startswith("#")))
    return comments, rows[0], np.array(rows[1:], dtype=float)


def test_opensim_inputs_files_layout_and_json(walk, tmp_path, capsys):
    from opensim_walk import opensim  # with its log file sink removed (no opensim.log here)

    out = tmp_path / "out"
    assert main(_opensim_args(walk, out) + ["--json", "--cutoff", "6"]) == 0
    summary = _strict(capsys.readouterr().out)
    stem = "subject01_walk_IK"
    names = [f"{stem}_activations.sto", f"{stem}_forces.sto", f"{stem}_static_optimization.csv",
             f"{stem}_activation_r.png", f"{stem}_activation_l.png"]
    assert sorted(p.name for p in out.iterdir()) == sorted(names)

    muscles = ["hamstrings_r", "bifemsh_r", "glut_max_r", "iliopsoas_r", "rect_fem_r", "vasti_r",
               "gastroc_r", "soleus_r", "tib_ant_r"]
    muscles += [m[:-1] + "l" for m in muscles]
    legs = ["hip_flexion_r", "knee_angle_r", "ankle_angle_r", "hip_flexion_l", "knee_angle_l",
            "ankle_angle_l"]
    assert summary["muscles"] == muscles and summary["criterion"] == "activation"
    assert summary["frames"] == 151 and summary["ms_per_frame"] > 0
    assert set(summary["peak_activation"]) == set(muscles)
    assert all(0.0 <= v <= 1.0 for v in summary["peak_activation"].values())
    assert list(summary["reserve_max_nm"]) == legs
    assert summary["emg"] == {}                      # OpenSim inputs carry no EMG
    assert summary["outputs"] == [str(out / n) for n in names]

    # OpenSim's own readers take both tables: time, then one column per muscle.
    for name in names[:2]:
        table = opensim.TimeSeriesTable(str(out / name))
        assert list(table.getColumnLabels()) == muscles and table.getNumRows() == 151
        storage = opensim.Storage(str(out / name))
        assert storage.getSize() == 151 and storage.getColumnLabels().get(0) == "time"
        ours = read_storage(out / name)
        np.testing.assert_array_equal(table.getMatrix().to_numpy(), ours.data)
    act = read_storage(out / names[0]).data
    assert np.all((act >= 0.01 - 1e-12) & (act <= 1 + 1e-12))   # the muscles' minimum_activation
    assert np.isclose(act.max(axis=0), [summary["peak_activation"][m] for m in muscles]).all()

    # The CSV: units in its header; the moment balance re-done from the written files:
    # Σ_m r_mc f_m + reserve_c = τ_c (F_p is out of OpenSim's problem, so f = a F_a).
    comments, header, data = _read_csv(out / names[2])
    assert comments[0].startswith("# animuscle muscles:") and any("N*m" in c for c in comments)
    forces = read_storage(out / names[1]).data
    col = {h: k for k, h in enumerate(header)}
    for c in legs:
        moment = data[:, col[f"moment_{c}_Nm"]]
        reserve = data[:, col[f"reserve_{c}_Nm"]]
        muscle = sum(data[:, col[f"moment_arm_{m}_{c}_m"]] * forces[:, k]
                     for k, m in enumerate(muscles) if f"moment_arm_{m}_{c}_m" in col)
        scale = max(1.0, np.abs(moment).max())
        assert np.abs(muscle + reserve - moment).max() <= 1e-6 * scale, c
    assert "moment_arm_soleus_r_ankle_angle_r_m" in col and "moment_arm_soleus_r_hip_flexion_r_m" not in col


def test_moments_reproduced_and_optimal(walk):
    """The library result behind the command: Σ r f + ρ = τ to 1e-6 N·m; KKT residuals ≤ 1e-8."""
    from animuscle.muscle_analysis import analyze_opensim_muscles

    seen = []

    def progress(stages):
        seen.append(list(stages))
        for stage in stages:
            seen.append(stage)
            yield stage

    r = analyze_opensim_muscles(walk / "subject01.osim", walk / "IK" / "subject01_walk_IK.mot",
                                walk / "ExperimentalData" / "subject01_walk_grf.xml", cutoff=6.0,
                                progress=progress)
    assert seen[0] == seen[1:] and len(seen[0]) >= 3          # every stage reported, in order
    muscle_moment = np.einsum("fmc,fm->fc", r.geometry.moment_arm, r.so.force)
    np.testing.assert_allclose(muscle_moment + r.so.reserve_torque, r.moments, rtol=0, atol=1e-6)
    # 1 N·m reserves: the muscles carry the walk; a reserve priced like one fully active
    # muscle is never exactly idle (it takes λ/2), but it supplies at most a tenth of a N·m.
    assert not r.so.needs_reserve.any()
    assert np.abs(muscle_moment - r.moments).max() <= 0.1
    assert r.so.kkt.worst.max() <= 1e-8 and r.so.converged.all()


@pytest.mark.parametrize("criterion", ["stress", "endurance"])
def test_other_criteria_and_compliant_tendon(walk, tmp_path, capsys, criterion):
    out = tmp_path / "out"
    assert main(_opensim_args(walk, out) + ["--json", "--no-plots", "--cutoff", "6",
                                           "--criterion", criterion, "--tendon", "compliant"]) == 0
    summary = _strict(capsys.readouterr().out)
    assert summary["criterion"] == criterion and summary["tendon"] == "compliant"
    assert summary["compliant_change"] <= 1e-6 and summary["kkt_worst"] <= 1e-8


def test_help_has_examples(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["muscles", "--help"])
    assert exit_.value.code == 0
    text = capsys.readouterr().out
    assert "examples:" in text and "--external-loads" in text and "--criterion" in text


# ------------------------------------------------------------------------------ bad input

def _error(capsys, argv):
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert err.startswith("animuscle: error: ") and "\n" not in err and "Traceback" not in err
    return err


def _edited(walk, tmp_path, name, edit):
    text = (walk / "subject01.osim").read_text()
    path = tmp_path / name
    path.write_text(edit(text))
    return path


def _swap(text, start, end, replacement):
    i = text.index(start)
    j = text.index(end, i) + len(end)
    return text[:i] + replacement(text[i:j]) + text[j:]


def test_unsupported_joint(walk, tmp_path, capsys):
    model = _edited(walk, tmp_path, "ball.osim", lambda t: _swap(
        t, '<PinJoint name="hip_r">', "</PinJoint>",
        lambda s: s.replace("<PinJoint", "<BallJoint").replace("</PinJoint>", "</BallJoint>")))
    err = _error(capsys, _opensim_args(walk, tmp_path / "out", model=model))
    assert "ball.osim" in err and "BallJoint" in err and "hip_r" in err


def test_motion_missing_a_column(walk, tmp_path, capsys):
    raw = read_storage(walk / "IK" / "subject01_walk_IK.mot")
    keep = [k for k, label in enumerate(raw.labels) if label != "knee_angle_r"]
    motion = write_storage(tmp_path / "no_knee.mot", Storage(
        raw.time, [raw.labels[k] for k in keep], raw.data[:, keep], raw.in_degrees, raw.name))
    err = _error(capsys, _opensim_args(walk, tmp_path / "out", motion=motion))
    assert "no_knee.mot" in err and "knee_angle_r" in err


@pytest.mark.parametrize("wrong", ["radians_stated", "degrees_stated"])
def test_degrees_radians_confusion(walk, tmp_path, capsys, wrong):
    raw = read_storage(walk / "IK" / "subject01_walk_IK.mot")          # inDegrees=yes, degrees
    data = raw.data.copy()
    if wrong == "radians_stated":          # degrees written, header says radians
        flag = False
    else:                                  # radians written, header says degrees
        flag = True
        angles = [k for k, label in enumerate(raw.labels) if label not in ("pelvis_tx", "pelvis_ty")]
        data[:, angles] = np.deg2rad(data[:, angles])
    motion = write_storage(tmp_path / f"{wrong}.mot",
                           Storage(raw.time, raw.labels, data, flag, raw.name))
    err = _error(capsys, _opensim_args(walk, tmp_path / "out", motion=motion))
    assert f"{wrong}.mot" in err and "inDegrees" in err
    assert any(f"'{c}'" in err for c in raw.labels)                        # the column
    # and --correct-degrees reads them in the unit their range shows: OpenSim's answer again
    assert main(_opensim_args(walk, tmp_path / "fixed", motion=motion)
                + ["--correct-degrees", "--quiet", "--no-plots"]) == 0
    assert main(_opensim_args(walk, tmp_path / "given") + ["--quiet", "--no-plots"]) == 0
    fixed = read_storage(tmp_path / "fixed" / f"{wrong}_activations.sto").data
    given = read_storage(tmp_path / "given" / "subject01_walk_IK_activations.sto").data
    np.testing.assert_allclose(fixed, given, atol=1e-9)


def test_muscle_insertion_on_a_missing_body(walk, tmp_path, capsys):
    model = _edited(walk, tmp_path, "reach.osim", lambda t: _swap(
        t, '<PathPoint name="soleus_r-P2">', "</PathPoint>",
        lambda s: s.replace("/bodyset/calcn_r", "/bodyset/calcn_x")))
    err = _error(capsys, _opensim_args(walk, tmp_path / "out", model=model))
    assert "reach.osim" in err and "soleus_r" in err and "calcn_x" in err


def test_muscle_insertion_not_always_present(walk, tmp_path, capsys):
    """An insertion that exists only over part of the ankle's range: at the other poses the
    muscle has no insertion to reach."""
    model = _edited(walk, tmp_path, "conditional.osim", lambda t: _swap(
        t, '<PathPoint name="soleus_r-P2">', "</PathPoint>",
        lambda s: s.replace("<PathPoint", "<ConditionalPathPoint").replace(
            "</PathPoint>", "<socket_coordinate>/jointset/ankle_r/ankle_angle_r</socket_coordinate>"
                            "<range>-0.2 0.2</range></ConditionalPathPoint>")))
    err = _error(capsys, _opensim_args(walk, tmp_path / "out", model=model))
    assert "conditional.osim" in err and "soleus_r" in err and "insertion" in err


def test_refusals(walk, tmp_path, capsys, data_dir):
    out = tmp_path / "out"
    err = _error(capsys, ["muscles", "-o", str(out)])
    assert "--osim" in err
    args = _opensim_args(walk, out)
    err = _error(capsys, args[:3] + args[5:])                              # no --motion
    assert "--motion" in err
    trial = next((data_dir / "schreiber_moissenet_2019").rglob("*.c3d"))
    err = _error(capsys, ["muscles", str(trial), "-o", str(out), "--muscles",
                          str(walk / "subject01.osim")])
    assert "--muscles" in err and "OpenSim inputs" in err
    err = _error(capsys, ["muscles", str(trial)] + args[1:])
    assert "not both" in err
    assert main(args + ["--quiet", "--no-plots"]) == 0
    err = _error(capsys, args + ["--quiet"])                               # exists, no --force
    assert "exists" in err and "--force" in err
    assert main(args + ["--quiet", "--force"]) == 0


# ------------------------------------------------------------------------------ C3D trial

TRIAL = ("schreiber_moissenet_2019", "2014001", "dynamic", "2014001_C4_05.c3d")


def test_c3d_trial_files_moments_and_emg(data_dir, tmp_path, capsys):
    """A Schreiber-Moissenet trial on our pipeline: the files, the EMG columns, and the
    moments: on the frames with both feet accounted for they are the trial's bottom-up
    moments (:func:`animuscle.analysis.analyze_trial`, run here on its own), and the muscles
    and reserves meet them, |Σ r f + ρ − τ| ≤ 1e-6 N·m on every frame."""
    from animuscle.analysis import analyze_trial
    from animuscle.muscle_analysis import analyze_trial_muscles
    from animuscle.muscles.emg import DEFAULT_MUSCLES
    from animuscle.trial import load_trial

    trial = data_dir.joinpath(*TRIAL)
    out = tmp_path / "out"
    assert main(["muscles", str(trial), "-o", str(out), "--json"]) == 0
    summary = _strict(capsys.readouterr().out)
    stem = trial.stem
    names = [f"{stem}_activations.sto", f"{stem}_forces.sto", f"{stem}_static_optimization.csv",
             f"{stem}_activation_r.png", f"{stem}_activation_l.png"]
    assert sorted(p.name for p in out.iterdir()) == sorted(names)
    muscles = [f"{m}_{s}" for s in "rl" for m in DEFAULT_MUSCLES]
    assert summary["muscles"] == muscles and summary["route"] == "c3d"
    assert list(summary["reserve_max_nm"]) == [
        "hip_flexion_r", "knee_flexion_r", "ankle_dorsiflexion_r",
        "hip_flexion_l", "knee_flexion_l", "ankle_dorsiflexion_l"]
    # seven of the eight right-leg electrodes stand for a muscle of the set (gluteus medius none)
    assert set(summary["emg"]) == {"tibialis_anterior_r", "soleus_r", "gastrocnemius_r", "vasti_r",
                                   "rectus_femoris_r", "hamstrings_r", "gluteus_maximus_r"}
    assert summary["emg"]["soleus_r"]["channel"] == "R_soleus"
    assert all(-1 <= e["r"] <= 1 and abs(e["lag_ms"]) <= 100 for e in summary["emg"].values())
    _, header, data = _read_csv(out / names[2])
    for label in ("R_tibialis_anterior", "R_soleus", "R_gastrocnemius_medialis", "R_vastus_medialis",
                  "R_rectus_femoris", "R_semitendinosus", "R_gluteus_maximus", "R_gluteus_medius"):
        assert f"emg_{label}_V" in header and f"emg_{label}_normalised" in header
    norm = data[:, header.index("emg_R_soleus_normalised")]
    assert norm.max() == pytest.approx(1.0, abs=1e-9) and read_storage(out / names[0]).time.size == len(data)

    r = analyze_trial_muscles(trial)
    a = analyze_trial(load_trial(trial))
    on = a.valid                               # both feet accounted for: analyze_trial's own frames
    assert on.sum() > 50 and r.measured_moments[on].all()
    np.testing.assert_allclose(r.moments[on], a.bottom_up[on][:, 3:9], rtol=0, atol=1e-9)
    muscle_moment = np.einsum("fmc,fm->fc", r.geometry.moment_arm, r.so.force)
    np.testing.assert_allclose(muscle_moment + r.so.reserve_torque, r.moments, rtol=0, atol=1e-6)
    # A 1 N·m reserve priced like one fully active muscle is never exactly idle: it takes
    # its share λ/2 of the marginal cost (a few mN·m here). On the frames where no reserve
    # supplies more than 1 N·m the muscles carry all but a tenth of a N·m of moments of
    # up to 125 N·m.
    calm = ~r.so.needs_reserve
    assert calm.sum() > 130
    assert np.abs(muscle_moment - r.moments)[calm].max() <= 0.1
    assert r.so.kkt.worst.max() <= 1e-8


def test_muscles_of_another_model(walk, tmp_path, capsys):
    """``--muscles MODEL.osim``: the generic gait10dof18musc's muscles (unscaled parameters)
    on subject01.osim's bodies: the same names, other F_max / l_opt, so other activations."""
    from animuscle.io.osim import read_osim

    generic = walk / "gait10dof18musc.osim"
    mine, theirs = tmp_path / "own", tmp_path / "generic"
    assert main(_opensim_args(walk, mine) + ["--quiet", "--no-plots", "--cutoff", "6"]) == 0
    assert main(_opensim_args(walk, theirs) + ["--quiet", "--no-plots", "--cutoff", "6",
                                              "--muscles", str(generic)]) == 0
    own = read_storage(mine / "subject01_walk_IK_activations.sto")
    other = read_storage(theirs / "subject01_walk_IK_activations.sto")
    assert other.labels == tuple(m.name for m in read_osim(generic).muscles) == own.labels
    assert np.abs(other.data - own.data).max() > 1e-3


def test_muscle_crossing_lumbar_is_refused(walk, tmp_path, capsys):
    """The HAT is rigid: a muscle pulling on the torso would need the lumbar moment, which the
    sagittal skeleton does not compute."""
    model = _edited(walk, tmp_path, "trunk.osim", lambda t: _swap(
        t, '<PathPoint name="psoas_r-P1">', "</PathPoint>",
        lambda s: s.replace("/bodyset/pelvis", "/bodyset/torso")))
    err = _error(capsys, _opensim_args(walk, tmp_path / "out", model=model))
    assert "trunk.osim" in err and "iliopsoas_r" in err and "lumbar_extension" in err
