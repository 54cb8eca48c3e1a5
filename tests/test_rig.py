"""The camera model against OpenCV, and the rig file's round trip and errors."""

import cv2
import numpy as np
import pytest

from prvd.errors import CalibrationError, UnknownNameError
from prvd.rig import Camera, StereoRig, intrinsics_from_fovy, load_rig, look_at_rotation, save_rig


def _camera(dist=(0.0,) * 5, name="left", eye=(0.3, 0.5, 0.8)):
    R = look_at_rotation(eye, [0.0, 0.0, 0.05])
    t = -R @ np.array(eye)
    return Camera(name, 640, 480, intrinsics_from_fovy(45.0, 640, 480), np.array(dist), R, t)


@pytest.mark.parametrize("dist", [(0.0,) * 5, (-0.21, 0.08, 0.001, -0.0007, -0.01)])
def test_projection_matches_opencv(dist):
    cam = _camera(dist)
    pts = np.random.default_rng(1).uniform([-0.3, -0.2, 0.0], [0.3, 0.2, 0.3], (200, 3))
    rvec, _ = cv2.Rodrigues(cam.R)
    expected, _ = cv2.projectPoints(pts, rvec, cam.t, cam.K, cam.dist)
    np.testing.assert_allclose(cam.project(pts), expected[:, 0, :], atol=1e-6)


def test_rig_round_trip_and_lookup(tmp_path):
    rig = StereoRig((_camera(name="left"), _camera(name="right", eye=(0.42, 0.5, 0.8))))
    save_rig(rig, tmp_path / "rig.json")
    back = load_rig(tmp_path / "rig.json")
    np.testing.assert_allclose(back.camera("right").K, rig.camera("right").K)
    with pytest.raises(UnknownNameError, match="left, right"):
        back.camera("centre")


def test_bad_rig_files(tmp_path):
    with pytest.raises(CalibrationError, match="no such rig file"):
        load_rig(tmp_path / "missing.json")
    (tmp_path / "bad.json").write_text('{"format": "prvd-rig/1", "cameras": [{"name": "a"}]}')
    with pytest.raises(CalibrationError, match="lacks"):
        load_rig(tmp_path / "bad.json")


def test_project_point_matches_project_and_jacobian():
    cam = _camera((-0.21, 0.08, 0.001, -0.0007, -0.01))
    for p in np.random.default_rng(2).uniform([-0.3, -0.2, 0.0], [0.3, 0.2, 0.3], (20, 3)):
        uv, J = cam.project_point(p)
        np.testing.assert_allclose(uv, cam.project(p), atol=1e-9)
        np.testing.assert_allclose(J, cam.projection_jacobian(p), rtol=1e-9, atol=1e-9)
    assert cam.project_point(cam.position - 0.1 * cam.R[2]) is None  # behind the camera
