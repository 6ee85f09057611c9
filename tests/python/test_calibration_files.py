"""The tracker calibration's files read back or refused with one InputError naming the file and the key:
tracker-cal.json (FieldCalibration.load) and poses.json (load_poses), each value out of its range in turn."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hp6glue.calibrate.field_model import SIZE_RANGE, FieldModel, fit_coefficients
from hp6glue.calibrate.tracker import FieldCalibration
from hp6glue.calibrate.tracker_plan import MAX_HOLD_S, MAX_POSES, load_poses
from hp6glue.errors import InputError


def _calibration(kind: str = "polynomial", size: int = 2) -> FieldCalibration:
    rng = np.random.default_rng(3)
    lo, hi = np.array([-0.3, -0.4, 0.1]), np.array([0.5, 0.4, 0.6])
    p = lo + (hi - lo) * rng.random((80, 3))
    m = FieldModel(kind, size, 1e-4, lo, hi)
    m.coef = fit_coefficients(m, m.basis(p), 1e-3 * rng.normal(size=(80, 6)), np.ones(80))
    T = np.eye(4)
    T[:3, 3] = (0.9, 0.1, 0.2)
    return FieldCalibration(
        T, np.eye(4), m, 1e-4, 2e-4, {"name": "c", "fingerprint": "f"}, {}, np.eye(6) * 1e-8
    )


def _poses(n: int = 3) -> dict:
    poses = []
    for k in range(n):
        T = np.eye(4)
        T[:3, 3] = (0.8, 0.1 * k, 0.5)
        poses.append({"index": k, "T_base_flange": T.tolist(), "hold_s": 2.0})
    return {
        "cell": {"name": "c", "fingerprint": "f"},
        "T_flange_sensor_nominal": np.eye(4).tolist(),
        "poses": poses,
    }


@pytest.mark.parametrize(("kind", "size"), [("polynomial", 3), ("bspline", 2)])
def test_tracker_calibration_round_trips_and_corrects_the_same(tmp_path, kind, size):
    cal = _calibration(kind, size)
    path = tmp_path / "tracker-cal.json"
    cal.save(path)
    back = FieldCalibration.load(path)
    p = np.array([[0.1, 0.0, 0.3], [0.4, -0.3, 0.5]])
    q = np.tile([1.0, 0.0, 0.0, 0.0], (2, 1))
    for a, b in zip(cal.correct(p, q), back.correct(p, q), strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


def _edited(cal: FieldCalibration, edit) -> str:
    d = cal.to_dict()
    edit(d)
    return json.dumps(d)


def _set(*path):
    """An edit setting ``d[path[0]]...[path[-2]] = path[-1]``."""
    *keys, value = path

    def edit(d):
        for k in keys[:-1]:
            d = d[k]
        d[keys[-1]] = value

    return edit


@pytest.mark.parametrize(
    ("edit", "names"),
    [
        (_set("model", "size", 10**6), "model.size"),  # would ask for ~10^17 basis functions
        (_set("model", "size", SIZE_RANGE["polynomial"][1] + 1), "model.size"),
        (_set("model", "size", 2.5), "model.size"),
        (_set("model", "kind", "spline"), "model.kind"),
        (_set("model", "regularisation", -1.0), "model.regularisation"),
        (_set("model", "box_lo_m", [0.0, float("nan"), 0.0]), "model.box_lo_m"),
        (_set("model", "box_hi_m", [-1.0, -1.0, -1.0]), "model.box_hi_m"),
        (_set("model", "box_hi_m", [1.0, 1.0, 1e308]), "model.box_hi_m: 1e.308 is beyond the limit"),
        (_set("model", "coefficients", [[0.0] * 6] * 4), "model.coefficients"),
        (_set("model", "column_mean", [1e400]), "model.column_mean"),  # json: inf
        (_set("model", "box_hi_m", [0.5, 0.4, 0.1 + 1e-300]), "model.box_hi_m: must exceed"),
        # finite, but evaluating it is not (inf - inf): the campaign's find
        (lambda d: d["model"]["coefficients"][0].__setitem__(0, -1e308), "model.coefficients: .* limit"),
        (_set("T_base_source", [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 2, 0], [0, 0, 0, 1]]), "T_base_source"),
        (_set("T_flange_sensor", [[1, 2], [3, 4]]), "T_flange_sensor"),
        (
            _set("T_base_source", [[1, 0, 0, -1e308], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]),
            "beyond the limit",
        ),
        (_set("sigma_rotation_rad", float("inf")), "sigma_"),
        (_set("covariance", [[0.0] * 6] * 5), "covariance"),
        (_set("cell", ["not", "an", "object"]), "cell"),
        (lambda d: d.pop("model"), "no 'model' key"),
    ],
)
def test_a_tracker_calibration_value_out_of_range_is_one_input_error(tmp_path, edit, names):
    path = tmp_path / "tracker-cal.json"
    path.write_text(_edited(_calibration(), edit))
    with pytest.raises(InputError, match=names) as e:
        FieldCalibration.load(path)
    assert e.value.path is not None and "tracker-cal.json" in str(e.value)


def test_an_integer_past_floats_range_is_an_input_error_not_an_overflow(tmp_path):
    path = tmp_path / "tracker-cal.json"
    path.write_text(
        _edited(_calibration(), _set("sigma_translation_m", float("inf"))).replace("Infinity", "1" * 400)
    )
    with pytest.raises(InputError, match="sigma_translation_m: not numbers"):
        FieldCalibration.load(path)
    text = json.dumps(_poses()).replace('"hold_s": 2.0', '"hold_s": ' + "9" * 400, 1)
    (tmp_path / "poses.json").write_text(text)
    with pytest.raises(InputError, match="pose 0: hold_s: not numbers"):
        load_poses(tmp_path / "poses.json")


def test_poses_round_trip(tmp_path):
    (tmp_path / "poses.json").write_text(json.dumps(_poses()))
    d = load_poses(tmp_path / "poses.json")
    assert len(d["poses"]) == 3 and d["poses"][2]["T_base_flange"][1][3] == pytest.approx(0.2)


@pytest.mark.parametrize(
    ("edit", "names"),
    [
        (lambda d: d.update(poses=[]), "1 to"),
        (lambda d: d.update(poses=d["poses"] * (MAX_POSES // 3 + 1)), f"1 to {MAX_POSES}"),
        (lambda d: d["poses"][1].update(hold_s=MAX_HOLD_S * 2), "pose 1: hold_s"),
        (lambda d: d["poses"][1].update(hold_s=0.0), "pose 1: hold_s"),
        (lambda d: d["poses"][2].update(hold_s="long"), "pose 2: hold_s: not numbers"),
        (lambda d: d["poses"][0]["T_base_flange"][0].__setitem__(3, float("nan")), "pose 0: T_base_flange"),
        (lambda d: d["poses"][0]["T_base_flange"].__setitem__(3, [0, 0, 1, 1]), "pose 0: T_base_flange"),
        # finite, but its squares are not: the solve's residuals would be (the campaign's find)
        (
            lambda d: d["poses"][1]["T_base_flange"][1].__setitem__(3, -1e308),
            "pose 1: T_base_flange: .* limit",
        ),
        (
            lambda d: d["T_flange_sensor_nominal"][2].__setitem__(3, 1e200),
            "T_flange_sensor_nominal: .* limit",
        ),
        (lambda d: d["poses"].__setitem__(1, [1, 2, 3]), "pose 1: not an object"),
        (lambda d: d.update(T_flange_sensor_nominal=[[0.0] * 4] * 4), "T_flange_sensor_nominal"),
        (lambda d: d.update(cell=[1]), "cell"),
        (lambda d: d["cell"].update(fingerprint=5), "cell"),
        (lambda d: d.pop("poses"), "no 'poses' key"),
    ],
)
def test_a_poses_value_out_of_range_is_one_input_error(tmp_path, edit, names):
    d = _poses()
    edit(d)
    path = tmp_path / "poses.json"
    path.write_text(json.dumps(d))
    with pytest.raises(InputError, match=names) as e:
        load_poses(path)
    assert "poses.json" in str(e.value)
