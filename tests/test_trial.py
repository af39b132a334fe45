"""animuscle.trial (C3D -> Trial) and animuscle.filtering.

Synthetic files written with ezc3d check the frame, units, gaps and events against
known truths; the real recordings (``realdata``) check every file of the data
README and the force plates independently of the loader's own logic.
"""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path

import ezc3d
import numpy as np
import pytest
from conftest import table_params

from animuscle import Event, ForcePlate, Trial, load_trial
from animuscle.errors import GapError, MarkerSetError, ModelError
from animuscle.filtering import design_cutoff, lowpass
from animuscle.markers import marker_table, normalise_label
from animuscle.trial import require_landmarks

# --------------------------------------------------------------------------------------
# Synthetic trials
# --------------------------------------------------------------------------------------

AXES = {"+X": (1, 0, 0), "-X": (-1, 0, 0), "+Y": (0, 1, 0), "-Y": (0, -1, 0),
        "+Z": (0, 0, 1), "-Z": (0, 0, -1)}

# model-frame positions (m): x forward, y up, z right
BODY = {
    "RASI": (0.10, 0.95, 0.12), "LASI": (0.10, 0.95, -0.12),
    "RPSI": (-0.08, 0.97, 0.05), "LPSI": (-0.08, 0.97, -0.05),
    "RKNE": (0.05, 0.50, 0.10), "LKNE": (0.05, 0.50, -0.10),
    "RANK": (0.00, 0.08, 0.09), "LANK": (0.00, 0.08, -0.09),
    "RHEE": (-0.05, 0.05, 0.09), "LHEE": (-0.05, 0.05, -0.09),
    "RTOE": (0.15, 0.03, 0.08), "LTOE": (0.15, 0.03, -0.08),
    "C7": (-0.05, 1.45, 0.0), "CLAV": (0.08, 1.40, 0.0),
}


def rotation(up: str, forward: str) -> np.ndarray:
    f, u = np.array(AXES[forward], float), np.array(AXES[up], float)
    return np.stack([f, u, np.cross(f, u)])


def model_positions(n: int, rate: float, speed: float, body=BODY) -> dict[str, np.ndarray]:
    """Smooth model-frame trajectories (n, 3) in m: the body translates along x.

    Each marker also sways by a centimetre, two periods over the trial, so that the
    displacement from the first to the last frame is exactly along x.
    """
    t = np.arange(n) / rate
    out = {}
    for k, (label, p) in enumerate(body.items()):
        wobble = 0.01 * np.sin(2 * np.pi * 2 * np.arange(n) / (n - 1) + k)
        out[label] = np.stack([p[0] + speed * t + wobble, p[1] + 0.5 * wobble,
                               np.full(n, p[2]) + 0.3 * wobble], axis=1)
    return out


def write_c3d(path: Path, positions: dict[str, np.ndarray], R: np.ndarray, rate: float = 100.0, *,
              missing: dict[str, slice] | None = None, events=(), extra_params=(),
              prefix: str = "") -> Path:
    """Write model-frame positions (m) as a C3D in the lab frame R^T p, in mm."""
    labels = list(positions)
    n = next(iter(positions.values())).shape[0]
    pts = np.ones((4, len(labels), n))
    res = np.zeros((1, len(labels), n))
    for j, lab in enumerate(labels):
        pts[:3, j, :] = (positions[lab] @ R).T * 1000.0  # p_lab = R^T p_model
    for lab, frames in (missing or {}).items():
        res[0, labels.index(lab), frames] = -1.0
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [rate]
    c["parameters"]["POINT"]["LABELS"]["value"] = tuple(prefix + lab for lab in labels)
    c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    c["data"]["points"] = pts
    c["data"]["meta_points"]["residuals"] = res
    for time, context, label in events:
        c.add_event([0, time], context, label)
    for group, name, value in extra_params:
        c.add_parameter(group, name, value)
    c.write(str(path))
    return path


@pytest.mark.parametrize("up,forward", [("+Z", "-X"), ("+Z", "+Y"), ("+Y", "+X"), ("+Y", "-Z")])
def test_synthetic_frame_and_units(tmp_path, up, forward):
    R = rotation(up, forward)
    truth = model_positions(150, 100.0, 1.3)
    trial = load_trial(write_c3d(tmp_path / "walk.c3d", truth, R))
    assert isinstance(trial, Trial)
    assert trial.vertical_axis == up and trial.progression_axis == forward
    np.testing.assert_allclose(trial.lab_to_model, R, atol=1e-6)
    for label, x in truth.items():
        np.testing.assert_allclose(trial.markers[label], x, atol=1e-6)  # float32 mm in the file
    assert trial.n_frames == 150 and trial.rate == 100.0
    np.testing.assert_allclose(trial.time, np.arange(150) / 100.0)
    assert trial.gaps == {}
    assert trial.landmarks["asis_r"] is trial.markers["RASI"]
    assert trial.landmark_sources["heel_l"] == "LHEE"
    assert trial.plates == () and trial.events == () and trial.mass is None


def test_synthetic_arrays_are_read_only(tmp_path):
    trial = load_trial(write_c3d(tmp_path / "w.c3d", model_positions(60, 100.0, 1.0), rotation("+Z", "+X")))
    with pytest.raises(ValueError):
        trial.markers["RASI"][0, 0] = 1.0
    with pytest.raises(TypeError):
        trial.markers["new"] = np.zeros((60, 3))
    with pytest.raises(AttributeError):
        trial.mass = 3.0


def test_short_gap_is_filled_by_a_spline_and_long_gaps_are_reported(tmp_path):
    rate = 100.0
    truth = model_positions(200, rate, 1.2)
    missing = {"RASI": slice(50, 58),    # 8 frames = 0.08 s: filled
               "LTOE": slice(80, 100),   # 20 frames = 0.2 s: left NaN
               "C7": slice(0, 5),        # touches the first frame: left NaN
               "CLAV": slice(195, 200)}  # touches the last frame
    trial = load_trial(write_c3d(tmp_path / "gaps.c3d", truth, rotation("+Z", "+X"), rate,
                                 missing=missing))
    np.testing.assert_allclose(trial.markers["RASI"][50:58], truth["RASI"][50:58], atol=2e-4)
    assert np.isfinite(trial.markers["RASI"]).all()
    assert trial.gaps == {"LTOE": ((80, 99),), "C7": ((0, 4),), "CLAV": ((195, 199),)}
    assert np.isnan(trial.markers["LTOE"][80:100]).all()
    assert np.isfinite(np.delete(trial.markers["LTOE"], np.s_[80:100], axis=0)).all()
    # a longer max_gap fills the 0.2 s gap too; max_gap=0 fills nothing
    longer = load_trial(tmp_path / "gaps.c3d", max_gap=0.25)
    assert "LTOE" not in longer.gaps and np.isfinite(longer.markers["LTOE"]).all()
    none = load_trial(tmp_path / "gaps.c3d", max_gap=0.0)
    assert none.gaps["RASI"] == ((50, 57),)


def test_gap_duration_counts_missing_frames(tmp_path):
    """At 100 Hz and max_gap = 0.1 s, 10 missing frames are filled, 11 are not."""
    truth = model_positions(100, 100.0, 1.2)
    path = write_c3d(tmp_path / "g.c3d", truth, rotation("+Z", "+X"),
                     missing={"RKNE": slice(20, 30), "LKNE": slice(40, 51)})
    trial = load_trial(path)
    assert "RKNE" not in trial.gaps and trial.gaps["LKNE"] == ((40, 50),)


def test_events_are_relative_to_the_first_frame_and_normalised(tmp_path):
    rate = 100.0
    events = [(0.56, "Left", "Foot Strike1"), (0.21, "Right", "Foot Off"), (0.88, "", "RHS"),
              (0.31, "General", "Pause")]
    trial = load_trial(write_c3d(tmp_path / "e.c3d", model_positions(100, rate, 1.1),
                                 rotation("+Z", "+X"), rate, events=events))
    # ezc3d writes the first frame as 1: event times are absolute, frame f is captured at
    # (f - 1) / rate, so the first frame is at 0 s
    assert [(e.label, e.context, e.frame) for e in trial.events] == [
        ("Foot Off", "Right", 21), ("Pause", "General", 31), ("Foot Strike", "Left", 56),
        ("Foot Strike", "Right", 88)]
    assert all(isinstance(e, Event) for e in trial.events)
    assert trial.events[0].time == pytest.approx(0.21, abs=1e-6)
    assert trial.first_frame == 1


def test_mass_and_height_from_the_file_and_the_argument(tmp_path):
    params = [("PROCESSING", "Bodymass", 71.5), ("PROCESSING", "Height", 1780.0)]
    path = write_c3d(tmp_path / "m.c3d", model_positions(60, 100.0, 1.0), rotation("+Z", "+X"),
                     extra_params=params)
    trial = load_trial(path)
    assert trial.mass == pytest.approx(71.5) and trial.height == pytest.approx(1.78)
    assert load_trial(path, mass=80).mass == 80.0


def test_subject_table_of_labels_and_values(tmp_path):
    """Schreiber & Moissenet store SUBJECT:LABELS / VALUES; height in m."""
    params = [("SUBJECT", "LABELS", ["age", "weight", "height"]),
              ("SUBJECT", "VALUES", np.array([30.0, 64.0, 1.7]))]
    trial = load_trial(write_c3d(tmp_path / "s.c3d", model_positions(60, 100.0, 1.0),
                                 rotation("+Z", "+X"), extra_params=params))
    assert trial.mass == pytest.approx(64.0) and trial.height == pytest.approx(1.7)


def test_treadmill_forward_comes_from_the_feet(tmp_path):
    R = rotation("+Z", "-Y")
    trial = load_trial(write_c3d(tmp_path / "t.c3d", model_positions(300, 100.0, 0.0), R))
    assert trial.progression_axis == "-Y"
    np.testing.assert_allclose(trial.lab_to_model, R, atol=1e-3)


def test_prefixes_duplicates_and_model_outputs(tmp_path):
    pos = model_positions(80, 100.0, 1.2)
    pos["LHipAngles"] = np.full((80, 3), 0.01)  # a model output stored as a point
    path = write_c3d(tmp_path / "p.c3d", pos, rotation("+Z", "+X"), prefix="Sub1:",
                     extra_params=[("POINT", "ANGLES", ["Sub1:LHipAngles"])])
    trial = load_trial(path)
    assert "LHipAngles" not in trial.markers
    assert set(trial.markers) == set(BODY)
    # duplicated labels: the second occurrence gets "#2"
    body = dict(BODY)
    pos2 = model_positions(80, 100.0, 1.2, body)
    c = ezc3d.c3d(str(path))
    labels = list(c["parameters"]["POINT"]["LABELS"]["value"])
    labels[labels.index("Sub1:RASI")] = "Sub1:LASI"
    c["parameters"]["POINT"]["LABELS"]["value"] = tuple(labels)
    c.write(str(tmp_path / "dup.c3d"))
    dup = load_trial(tmp_path / "dup.c3d")
    assert "LASI#2" in dup.markers and "RASI" not in dup.markers
    np.testing.assert_allclose(dup.markers["LASI"], pos2["RASI"], atol=1e-6)


def test_toe_is_the_midpoint_of_the_metatarsal_heads_when_missing(tmp_path):
    body = {k: v for k, v in BODY.items() if not k.endswith("TOE")}
    body |= {"R_FM1": (0.16, 0.02, 0.05), "R_FM5": (0.12, 0.02, 0.12),
             "L_FM1": (0.16, 0.02, -0.05), "L_FM5": (0.12, 0.02, -0.12)}
    pos = model_positions(60, 100.0, 1.0, body)
    trial = load_trial(write_c3d(tmp_path / "cast.c3d", pos, rotation("+Z", "+X")))
    np.testing.assert_allclose(trial.landmarks["toe_r"], 0.5 * (pos["R_FM1"] + pos["R_FM5"]), atol=1e-6)
    assert trial.landmark_sources["toe_r"] == "midpoint(R_FM1, R_FM5)"
    assert trial.landmark_sources["mt5_l"] == "L_FM5"
    assert "sacrum" in trial.landmarks and trial.landmark_sources["sacrum"] == "midpoint(RPSI, LPSI)"


def test_require_landmarks_names_what_is_missing(tmp_path):
    body = {k: v for k, v in BODY.items() if "HEE" not in k}
    trial = load_trial(write_c3d(tmp_path / "noheel.c3d", model_positions(60, 100.0, 1.0, body),
                                 rotation("+Z", "+X")))
    require_landmarks(trial, ["asis_r", "toe_l"])
    with pytest.raises(MarkerSetError) as err:
        require_landmarks(trial, ["asis_r", "heel_r", "heel_l"])
    msg = str(err.value)
    assert "noheel.c3d" in msg and "heel_r" in msg and "heel_l" in msg and "RHEE" in msg
    assert "\n" not in msg


# --------------------------------------------------------------------------------------
# The marker-set table
# --------------------------------------------------------------------------------------

CANONICAL_SIDED = ("asis", "psis", "knee_lat", "knee_med", "ankle_lat", "ankle_med", "heel", "toe",
                   "mt1", "mt5", "hip_centre", "knee_centre", "ankle_centre", "shoulder",
                   "head_front", "head_back", "elbow", "wrist")
CANONICAL_UNSIDED = ("sacrum", "c7", "t10", "clavicle", "sternum")


def test_marker_table_lists_every_canonical_landmark():
    table = marker_table()
    names = {f"{n}_{s}" for n in CANONICAL_SIDED for s in "rl"} | set(CANONICAL_UNSIDED)
    assert set(table.candidates) == names
    for name, (a, b) in table.midpoints.items():
        assert name in names and a in names and b in names


def test_marker_table_candidates_are_unambiguous():
    """No label can stand for two landmarks."""
    owner: dict[str, str] = {}
    for name, cands in marker_table().candidates.items():
        for c in cands:
            assert c == normalise_label(c)
            assert owner.setdefault(c, name) == name, f"{c} maps to {owner[c]} and {name}"


@pytest.mark.parametrize("label,norm", [("A22:RASI", "rasi"), ("R_IAS", "rias"), ("r asis", "rasis"),
                                        ("RASIS", "rasis"), ("Matt:L_FM1", "lfm1"), ("r knee 1", "rknee1")])
def test_label_normalisation(label, norm):
    assert normalise_label(label) == norm


@pytest.mark.parametrize("labels", [
    ["RASI", "RPSI", "SACR", "RKNE", "RANK", "RHEE", "RTOE", "RSHO", "RFHD", "RBHD", "C7", "T10", "CLAV",
     "STRN", "RELB", "RWRA"],                                          # Plug-in Gait
    ["R_IAS", "R_IPS", "R_FLE", "R_FME", "R_FAL", "R_TAM", "R_FCC", "R_FM1", "R_FM2", "R_FM5", "CV7",
     "TV10", "SJN", "SXS", "R_SAE", "R_HLE", "R_RSP", "R_HDF", "R_HDB"],  # CAST
    ["RASIS", "RPSIS", "RLEK", "RMEK", "RLM", "RMM", "RHEE", "RMT2", "RMT5", "XIPH", "JN"],  # treadmill
    ["RLFC", "RMFC", "RLMAL", "RMMAL", "RCAL", "RMT1", "RMT2", "RHJC", "RKJC", "RAJC"],   # OpenSim
    ["r asis", "sacrum", "r knee 1", "r heel", "r met", "c7", "r should"],              # BTS
])
def test_marker_table_covers_the_lab_conventions(labels):
    known = {c for cands in marker_table().candidates.values() for c in cands}
    assert [lab for lab in labels if normalise_label(lab) not in known] == []


# --------------------------------------------------------------------------------------
# Filtering
# --------------------------------------------------------------------------------------

def test_lowpass_is_at_minus_3_db_at_the_cutoff_and_has_no_lag():
    rate, fc = 100.0, 6.0
    t = np.arange(4000) / rate
    x = np.stack([np.sin(2 * np.pi * fc * t), np.sin(2 * np.pi * 1.0 * t), np.full_like(t, 3.0)], 1)
    y = lowpass(x, rate, fc)
    mid = slice(500, -500)
    gain = np.sqrt(np.mean(y[mid, 0] ** 2) / np.mean(x[mid, 0] ** 2))
    assert gain == pytest.approx(1 / math.sqrt(2), rel=2e-3)
    # zero lag: the filtered sine stays in phase with the input
    assert np.corrcoef(y[mid, 0], x[mid, 0])[0, 1] > 0.9999
    np.testing.assert_allclose(y[mid, 1], x[mid, 1], atol=3e-3)  # 1 Hz passes
    np.testing.assert_allclose(y[:, 2], 3.0, atol=1e-9)          # DC passes


def test_lowpass_winter_correction_and_axes():
    assert design_cutoff(6.0, 100.0) == pytest.approx(7.43, abs=0.01)
    rng = np.random.default_rng(0)
    x = rng.normal(size=(3, 200))
    np.testing.assert_allclose(lowpass(x, 100.0, axis=1), lowpass(x.T, 100.0).T)
    np.testing.assert_allclose(lowpass(x, 100.0, axis=-1), lowpass(x, 100.0, axis=1))


def test_lowpass_refuses_nan_and_short_or_invalid_input():
    x = np.zeros((100, 3))
    x[40, 1] = np.nan
    with pytest.raises(GapError, match=r"missing or infinite.*index \(40, 1\)"):
        lowpass(x, 100.0)
    with pytest.raises(ModelError, match="too short"):
        lowpass(np.zeros(9), 100.0)
    lowpass(np.zeros(10), 100.0)
    for kwargs in ({"order": 3}, {"order": 0}, {"cutoff": 60.0}, {"cutoff": -1.0}, {"axis": 2}):
        with pytest.raises(ModelError):
            lowpass(np.zeros((50, 3)), 100.0, **kwargs)
    with pytest.raises(ModelError):
        lowpass(np.zeros(50), 0.0)


# --------------------------------------------------------------------------------------
# Real recordings
# --------------------------------------------------------------------------------------

@cache
def _load(path: Path) -> Trial:
    return load_trial(path)


def _trial(data_dir: Path, row) -> Trial:
    return _load(data_dir / row["file"])


def _median_height(trial: Trial, names) -> float:
    ys = [trial.landmarks[n][:, 1] for n in names if n in trial.landmarks]
    return float(np.nanmedian(np.concatenate(ys))) if ys else math.nan


with_plates = table_params(lambda r: r["plates"] > 0)
SINGLE_PLATE_FRAMES = "frames where this plate alone is loaded"


@pytest.mark.realdata
@pytest.mark.parametrize("row", with_plates)
def test_every_file_with_plates_loads_with_its_axes(data_dir, row):
    trial = _trial(data_dir, row)
    assert trial.n_frames == row["frames"] and trial.rate == row["rate"]
    assert trial.analog_rate == pytest.approx(row["analog_rate"])
    assert len(trial.plates) == row["plates"] and all(isinstance(p, ForcePlate) for p in trial.plates)
    assert trial.vertical_axis == ("+Y" if row["file"].endswith("BTS.c3d") else "+Z")
    # the README's axis comes from the pelvis speed: meaningless for a static trial
    # (0.01 m/s); the treadmill's is the belt direction
    if (row["speed"] or 0.0) >= 0.2 or "treadmill" in row["file"]:
        assert trial.progression_axis[1] == row["axis"]
    if row["file"].endswith("PiG_Motion3_FF.c3d"):
        assert trial.progression_axis == "+Y"
    R = trial.lab_to_model
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    assert len(trial.events) == row["events"]
    assert trial.mass == (pytest.approx(row["mass"]) if row["mass"] is not None else None)


@pytest.mark.realdata
@pytest.mark.parametrize("row", table_params())
def test_markers_are_in_metres_and_on_the_right_side(data_dir, row):
    trial = _trial(data_dir, row)
    if not trial.landmarks:  # cluster-only markers (sample02): metres all the same
        heights = np.array([np.nanmedian(m[:, 1]) for m in trial.markers.values()
                            if np.isfinite(m[:, 1]).any()])
        assert heights.size > 10 and 0.0 < heights.min() and heights.max() < 2.0
        assert heights.max() - heights.min() > 0.8  # from the feet to the shoulders
        return
    pelvis = _median_height(trial, ("asis_r", "asis_l", "psis_r", "psis_l", "sacrum"))
    feet = _median_height(trial, ("heel_r", "heel_l", "toe_r", "toe_l", "mt5_r", "mt5_l"))
    assert 0.7 <= pelvis <= 1.2
    if not math.isnan(feet):
        assert 0.0 < feet < 0.15
    # z is the subject's right; toes lie ahead of heels
    for name in ("asis", "knee_lat", "ankle_lat", "heel", "toe", "shoulder"):
        right, left = trial.landmarks.get(f"{name}_r"), trial.landmarks.get(f"{name}_l")
        if right is not None and left is not None:
            assert np.nanmedian(right[:, 2] - left[:, 2]) > 0.05, name
    for s in "rl":
        heel, toe = trial.landmarks.get(f"heel_{s}"), trial.landmarks.get(f"toe_{s}")
        if heel is not None and toe is not None:
            assert np.nanmedian(toe[:, 0] - heel[:, 0]) > 0.08


@pytest.mark.realdata
@pytest.mark.parametrize("row", table_params())
def test_gaps_are_reported_and_everything_else_is_filled(data_dir, row):
    trial = _trial(data_dir, row)
    max_len = int(0.1 * trial.rate + 1e-9)
    for label, x in trial.markers.items():
        nan = np.isnan(x).any(axis=1)
        reported = np.zeros(trial.n_frames, bool)
        for first, last in trial.gaps.get(label, ()):
            reported[first:last + 1] = True
            assert last - first + 1 > max_len or first == 0 or last == trial.n_frames - 1
        np.testing.assert_array_equal(nan, reported, err_msg=label)


@pytest.mark.realdata
@pytest.mark.parametrize("row", with_plates)
def test_plate_wrenches_equal_ezc3ds_extraction(data_dir, row):
    """Our type-2/4 plate computation from the analog channels against ezc3d's own force-platform
    extraction (extract_forceplat_data=True), every plate of every file with plates: force,
    moment, centre of pressure and free moment to 1e-9 of each quantity's largest value, NaN
    (F_z = 0) in the same samples."""
    from animuscle.io.c3d import COMPUTED_PLATE_TYPES, _computed_wrenches, plate_types

    c = ezc3d.c3d(str(data_dir / row["file"]), extract_forceplat_data=True)
    kinds = plate_types(c["parameters"])
    assert kinds and set(kinds) <= set(COMPUTED_PLATE_TYPES)
    analogs = np.asarray(c["data"]["analogs"], dtype=float)[0]
    for i, theirs in enumerate(c["data"]["platform"]):
        ours = _computed_wrenches(row["file"], c["parameters"], analogs, i)
        for key in ("force", "moment", "center_of_pressure", "Tz"):
            a, b = ours[key], np.asarray(theirs[key]).T
            assert np.array_equal(np.isfinite(a), np.isfinite(b)), (i, key)
            ok = np.isfinite(b)
            assert np.abs(a[ok] - b[ok]).max(initial=0.0) <= 1e-9 * max(np.abs(b[ok]).max(initial=0.0), 1.0)
        np.testing.assert_array_equal(ours["corners"], np.asarray(theirs["corners"]).T)


@pytest.mark.realdata
def test_markers_match_ezc3d_rotated_and_in_metres(data_dir):
    path = data_dir / "ezc3d_testfiles" / "BTS.c3d"
    trial = _load(path)
    c = ezc3d.c3d(str(path))
    labels = list(c["parameters"]["POINT"]["LABELS"]["value"])
    raw = c["data"]["points"][:3, labels.index("r heel"), :].T / 1000.0
    ok = np.isfinite(raw).all(axis=1)
    np.testing.assert_allclose(trial.markers["r heel"][ok], raw[ok] @ trial.lab_to_model.T, atol=1e-9)
    assert trial.vertical_axis == "+Y"
    np.testing.assert_allclose(trial.lab_to_model[1], [0, 1, 0])


@pytest.mark.realdata
@pytest.mark.parametrize("row", with_plates)
def test_plate_vertical_force_is_positive_and_of_body_weight_order(data_dir, row):
    trial = _trial(data_dir, row)
    mass = trial.mass
    vertical = np.stack([p.force[:, 1] for p in trial.plates], axis=1)
    for p in trial.plates:
        loaded = np.abs(p.force[:, 1]) > 50.0  # beyond the unloaded offsets (up to 20 N)
        if not loaded.any():
            continue  # an unused plate (BTS has six)
        assert np.mean(p.force[loaded, 1] > 0) > 0.99
        assert np.isnan(p.cop[p.force[:, 1] < 10.0]).all()
        assert np.isfinite(p.cop[p.force[:, 1] >= 10.0]).all()
        assert 150.0 < p.force[:, 1].max() < 2000.0  # static trials: half the weight per plate
        alone = (p.force[:, 1] > 20.0) & ((vertical > 20.0).sum(axis=1) == 1)
        if mass is not None and alone.sum() > 5:
            ratio = p.force[alone, 1].mean() / (mass * 9.81)
            assert 0.6 < ratio < 1.3, f"plate {p.index}: mean over {SINGLE_PLATE_FRAMES} {ratio:.2f} BW"


@pytest.mark.realdata
@pytest.mark.parametrize("row", table_params(lambda r: r["events"] > 0))
def test_event_times_lie_within_the_trial(data_dir, row):
    trial = _trial(data_dir, row)
    half = 0.5 / trial.rate
    for e in trial.events:
        assert -half <= e.time <= trial.time[-1] + half
        assert 0 <= e.frame < trial.n_frames and abs(e.frame / trial.rate - e.time) <= half + 1e-9
        assert e.context in ("Left", "Right", "General")
    labels = {e.label for e in trial.events}
    assert labels <= {"Foot Strike", "Foot Off", "Event", "General Event"}, labels
    assert [e.time for e in trial.events] == sorted(e.time for e in trial.events)


schreiber_dynamic = table_params(lambda r: r["file"].startswith("schreiber") and "/dynamic/" in r["file"])
SCHREIBER_LANDMARKS = ("asis_r", "asis_l", "psis_r", "psis_l", "knee_lat_r", "knee_lat_l", "ankle_lat_r",
                       "ankle_lat_l", "heel_r", "heel_l", "toe_r", "toe_l", "c7")


@pytest.mark.realdata
@pytest.mark.parametrize("row", schreiber_dynamic)
def test_schreiber_moissenet_trials_map_the_lower_limb_landmarks(data_dir, row):
    trial = _trial(data_dir, row)
    require_landmarks(trial, SCHREIBER_LANDMARKS)
    assert trial.landmark_sources["heel_r"] == "R_FCC" and trial.landmark_sources["toe_l"] == "L_FM2"


@pytest.mark.realdata
@pytest.mark.parametrize("row", schreiber_dynamic)
def test_schreiber_moissenet_events_follow_the_plates(data_dir, row):
    """Each foot strike on a plate is within a few frames of that plate's loading."""
    trial = _trial(data_dir, row)
    onsets = [int(np.flatnonzero(p.force[:, 1] > 20.0)[0]) for p in trial.plates]
    strikes = [e.frame for e in trial.events if e.label == "Foot Strike"]
    for onset in onsets:
        assert min(abs(onset - s) for s in strikes) <= 4


def _inside(points: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Points (n, 2) inside the convex quadrilateral corners (4, 2), either orientation."""
    signs = []
    for i in range(4):
        a, b = corners[i], corners[(i + 1) % 4]
        signs.append((b[0] - a[0]) * (points[:, 1] - a[1]) - (b[1] - a[1]) * (points[:, 0] - a[0]))
    signs = np.stack(signs, axis=1)
    return np.all(signs >= -1e-9, axis=1) | np.all(signs <= 1e-9, axis=1)


def _distance_to_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, axis=1) / np.sum(ab * ab, axis=1), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


@pytest.mark.realdata
@pytest.mark.parametrize("row", schreiber_dynamic)
def test_centre_of_pressure_lies_on_the_plate_under_the_stance_foot(data_dir, row):
    trial = _trial(data_dir, row)
    horizontal = [0, 2]
    for p in trial.plates:
        loaded = p.force[:, 1] > 50.0
        cop = p.cop[loaded][:, horizontal]
        assert _inside(cop, p.corners[:, horizontal]).all()
        assert np.allclose(p.cop[loaded, 1], p.corners[:, 1].mean(), atol=0.005)  # on the surface
        # the stance foot is the one whose heel-toe segment passes nearest the COP
        dist = {s: _distance_to_segment(cop, trial.landmarks[f"heel_{s}"][loaded][:, horizontal],
                                        trial.landmarks[f"toe_{s}"][loaded][:, horizontal])
                for s in "rl"}
        stance = min(dist, key=lambda s: np.median(dist[s]))
        assert np.max(dist[stance]) < 0.1, f"plate {p.index}, foot {stance}"
        # the moment about the plate centre is the COP's lever arm plus the free moment
        # (exact per analog sample; averaging over each frame's samples leaves < 0.1 %)
        centre = p.corners.mean(axis=0)
        moment = np.cross(p.cop[loaded] - centre, p.force[loaded]) + p.free_moment[loaded]
        np.testing.assert_allclose(moment, p.moment[loaded], atol=1e-3 * np.abs(p.moment).max())


@pytest.mark.realdata
def test_static_trial_faces_forward(data_dir):
    trial = _load(data_dir / "schreiber_moissenet_2019" / "2014001" / "static" / "2014001_ST.c3d")
    assert trial.n_frames == 1 and trial.progression_axis == "+X" and trial.vertical_axis == "+Z"
    assert trial.plates == () and trial.mass is None


FAMILIES = {
    # file -> landmarks it must provide, landmarks it must lack (not measured there)
    "btkdata/Gait.c3d": ({"asis_r", "sacrum", "knee_lat_r", "knee_med_r", "ankle_med_l", "heel_l", "toe_r",
                          "shoulder_r", "elbow_l", "wrist_r", "c7", "clavicle", "sternum"},
                         {"psis_r", "head_front_r", "t10"}),
    "c3d_org_samples/sample32_vicon_zerowire.c3d": (
        {"asis_r", "psis_l", "knee_lat_r", "ankle_lat_l", "heel_r", "toe_l", "shoulder_r", "head_front_l",
         "head_back_r", "elbow_l", "wrist_r", "c7", "t10", "clavicle", "sternum"}, {"knee_med_r"}),
    "c3d_org_samples/sample23_Vicon_analysis.c3d": (
        {"asis_r", "sacrum", "knee_lat_r", "ankle_lat_l", "toe_r", "hip_centre_r", "knee_centre_l",
         "ankle_centre_r", "shoulder_l", "c7", "t10"}, {"heel_r", "heel_l", "psis_r"}),
    "c3d_org_samples/sample03_gait-raw.c3d": ({"asis_r", "sacrum", "knee_lat_l", "ankle_lat_r", "toe_l"},
                                              {"heel_r", "heel_l"}),  # RHEE/LHEE are never seen
    "c3d_org_samples/sample02_pc_real.c3d": (set(), {"asis_r", "heel_r"}),  # clusters only
    "ezc3d_testfiles/BTS.c3d": ({"asis_r", "sacrum", "knee_lat_r", "heel_l", "mt5_r", "shoulder_l", "c7"},
                                {"toe_r", "ankle_lat_r", "psis_r"}),
    "ezc3d_testfiles/Qualisys.c3d": (
        {"asis_r", "psis_l", "knee_lat_r", "knee_med_l", "ankle_lat_r", "ankle_med_l", "heel_r", "mt1_r",
         "mt5_l", "toe_r", "shoulder_r", "head_front_l", "head_back_r", "elbow_r", "wrist_l", "c7",
         "clavicle", "sternum"}, {"t10"}),
    "gaitalytics/treadmill_events.c3d": (
        {"asis_r", "psis_l", "knee_lat_r", "knee_med_r", "ankle_lat_l", "ankle_med_l", "heel_r", "toe_l",
         "mt5_r", "hip_centre_r", "knee_centre_l", "ankle_centre_r", "c7", "t10", "clavicle", "sternum"},
        {"shoulder_r"}),
    "opensim_core/walking2.c3d": (
        {"asis_r", "psis_l", "knee_lat_r", "knee_med_l", "ankle_lat_r", "ankle_med_l", "heel_r", "toe_l",
         "mt1_r", "hip_centre_r", "knee_centre_l", "ankle_centre_r", "head_front_r", "c7", "t10",
         "clavicle", "sternum"}, {"shoulder_r", "mt5_r"}),
}


@pytest.mark.realdata
@pytest.mark.parametrize("name", sorted(FAMILIES))
def test_landmarks_of_each_file_family(data_dir, name):
    trial = _load(data_dir / name)
    present, absent = FAMILIES[name]
    assert present <= set(trial.landmarks), present - set(trial.landmarks)
    assert not absent & set(trial.landmarks)


@pytest.mark.realdata
def test_duplicated_gait_labels_are_the_medial_markers(data_dir):
    trial = _load(data_dir / "btkdata" / "Gait.c3d")
    assert trial.landmark_sources["knee_med_r"] == "RKNE#2"
    mid = np.nanmedian(0.5 * (trial.landmarks["asis_r"] + trial.landmarks["asis_l"])[:, 2])
    for s in "rl":
        for lat, med in (("knee_lat", "knee_med"), ("ankle_lat", "ankle_med")):
            lateral = np.nanmedian(np.abs(trial.landmarks[f"{lat}_{s}"][:, 2] - mid))
            medial = np.nanmedian(np.abs(trial.landmarks[f"{med}_{s}"][:, 2] - mid))
            assert medial < lateral - 0.03


@pytest.mark.realdata
def test_plug_in_gait_joint_centres_sit_inside_the_joints(data_dir):
    """FEO/TIO (Plug-in Gait segment origins) are the knee and ankle centres: medial of
    the lateral markers by about half the knee and ankle widths of PROCESSING."""
    trial = _load(data_dir / "btkdata" / "PiG_Motion-FlatFoot-Full.c3d")
    lm = trial.landmarks
    for s in ("r", "l"):
        knee = np.nanmedian(np.linalg.norm(lm[f"knee_centre_{s}"] - lm[f"knee_lat_{s}"], axis=1))
        ankle = np.nanmedian(np.linalg.norm(lm[f"ankle_centre_{s}"] - lm[f"ankle_lat_{s}"], axis=1))
        assert knee == pytest.approx(0.105 / 2 + 0.007, abs=0.01)   # RKneeWidth 105 mm
        assert ankle == pytest.approx(0.055 / 2 + 0.007, abs=0.01)  # RAnkleWidth 55 mm


@pytest.mark.realdata
def test_vicon_foot_strikes_coincide_with_plate_onsets(data_dir):
    """Event times are relative to the first frame, frame f captured at (f - 1) / rate."""
    trial = load_trial(data_dir / "btkdata" / "PiG_Motion3_FF.c3d")
    onsets = [int(np.flatnonzero(p.force[:, 1] > 20.0)[0]) for p in trial.plates
              if (p.force[:, 1] > 20.0).any()]
    strikes = np.array([e.frame for e in trial.events if e.label == "Foot Strike"])
    assert len(onsets) == 3
    for onset in onsets:
        assert np.min(np.abs(strikes - onset)) <= 1, (onset, strikes)
