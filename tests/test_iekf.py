"""Camera Jacobian and undistortion, triangulation, and the stereo IEKF against ground truth.

The scene is the one the tracker sees: two cameras about 1 m from a 0.6 x 0.4 x 0.3 m
workspace, 0.12 m apart, f = 540 px, a k1 = -0.2 lens, 0.3 px pixel noise. Every
tolerance comes from the stereo depth floor z² √2 σ / (f b) or from the χ² statistics of
a consistent filter.
"""

import numpy as np
import pytest

from prvd.errors import PrvdError
from prvd.rig import Camera, look_at_rotation
from prvd.vision.iekf import StereoIEKF
from prvd.vision.triangulation import stereo_depth_sigma, triangulate, triangulate_many

F_PX = 540.0
BASELINE = 0.12  # [m]
SIGMA_PX = 0.3  # [px] detector noise per coordinate
FPS = 30.0
K = np.array([[F_PX, 0.0, 319.5], [0.0, F_PX, 239.5], [0.0, 0.0, 1.0]])
DIST = np.array([-0.2, 0.05, 0.0005, -0.0003, 0.0])  # a typical wide webcam lens
CENTRE = np.array([0.0, 0.0, 0.15])  # [m] middle of the workspace


def _looking_at(name, eye, target, K=K, dist=DIST):
    R = look_at_rotation(eye, target)
    return Camera(name, 640, 480, K, np.asarray(dist), R, -R @ np.asarray(eye, dtype=float))


def _workcell_rig():
    """A converging pair 1.01 m from the workspace centre, 0.12 m apart."""
    eye = CENTRE + np.array([0.0, -0.55, 0.85])
    half = np.array([BASELINE / 2.0, 0.0, 0.0])
    return [_looking_at("left", eye - half, CENTRE), _looking_at("right", eye + half, CENTRE)]


def _parallel_rig():
    """A rectified pair: world = the midpoint between the cameras, both looking along +z."""
    t = np.array([BASELINE / 2.0, 0.0, 0.0])
    return [
        Camera("left", 640, 480, K, DIST, np.eye(3), t),
        Camera("right", 640, 480, K, DIST, np.eye(3), -t),
    ]


def _project(cameras, p):
    return np.stack([cam.project(p) for cam in cameras], axis=-2)


# -- camera model ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "dist, skew",
    [((0.0,) * 5, 0.0), ((-0.2, 0.05, 0.0005, -0.0003, 0.01), 0.8)],
    ids=["pinhole", "distorted"],
)
def test_projection_jacobian_matches_finite_differences(dist, skew):
    K_skew = K.copy()
    K_skew[0, 1] = skew
    cam = _looking_at("c", [0.3, -0.5, 0.8], CENTRE, K=K_skew, dist=dist)
    points = np.random.default_rng(0).uniform([-0.3, -0.2, 0.0], [0.3, 0.2, 0.3], (50, 3))
    J = cam.projection_jacobian(points)
    assert J.shape == (50, 2, 3)
    h = 1e-6  # [m]; central differences are exact to O(h²) ~ 1e-9 px/m here
    fd = np.stack(
        [(cam.project(points + h * e) - cam.project(points - h * e)) / (2 * h) for e in np.eye(3)], axis=-1
    )
    np.testing.assert_allclose(J, fd, rtol=0, atol=1e-4)  # entries are ~500 px/m
    assert np.all(np.isnan(cam.projection_jacobian(cam.position - 0.1 * cam.R[2])))  # behind


def test_undistort_pixels_inverts_projection():
    cam = _looking_at("c", [0.3, -0.5, 0.8], CENTRE, dist=(-0.2, 0.05, 0.0005, -0.0003, 0.01))
    u, v = np.meshgrid(np.linspace(0, 639, 17), np.linspace(0, 479, 13))
    pixels = np.stack([u, v], axis=-1)  # the whole image, corners included
    xy = cam.undistort_pixels(pixels)
    ray_camera = np.concatenate([xy, np.ones(xy.shape[:-1] + (1,))], axis=-1)
    p_world = (ray_camera - cam.t) @ cam.R  # R^T (p_camera - t)
    assert np.max(np.abs(cam.project(p_world) - pixels)) < 1e-6


# -- triangulation ----------------------------------------------------------------------------


def test_triangulate_exact_pixels_recovers_points():
    cams = _workcell_rig()
    points = CENTRE + np.random.default_rng(1).uniform([-0.3, -0.2, -0.15], [0.3, 0.2, 0.15], (200, 3))
    estimates = triangulate_many(cams, _project(cams, points))
    assert np.max(np.abs(estimates - points)) < 1e-9
    one = triangulate(cams, _project(cams, points[0]))
    assert np.max(np.abs(one - points[0])) < 1e-9


def test_triangulate_uses_only_finite_views():
    cams = _workcell_rig() + [_looking_at("side", [0.9, 0.2, 0.6], CENTRE)]
    points = CENTRE + np.random.default_rng(2).uniform(-0.1, 0.1, (3, 3))
    pixels = _project(cams, points)
    pixels[0, 1] = np.nan  # point 0 missing in the right view: two views remain
    pixels[1, 1:] = np.nan  # point 1 seen only by the left camera
    estimates = triangulate_many(cams, pixels)
    assert np.max(np.abs(estimates[[0, 2]] - points[[0, 2]])) < 1e-9
    assert np.all(np.isnan(estimates[1]))
    with pytest.raises(PrvdError, match="at least two views, got 1 of 3"):
        triangulate(cams, pixels[1])
    with pytest.raises(PrvdError, match=r"shape \(C, 2\) with C = 3"):
        triangulate(cams, pixels[1, :2])


@pytest.mark.parametrize("z", [0.5, 1.0])
def test_triangulation_depth_noise_is_the_stereo_floor(z):
    cams = _parallel_rig()
    p = np.array([0.0, 0.0, z])
    n = 4000
    noisy = _project(cams, p) + np.random.default_rng(3).normal(0.0, SIGMA_PX, (n, 2, 2))
    depth = triangulate_many(cams, noisy)[:, 2]
    floor = stereo_depth_sigma(z, F_PX, BASELINE, SIGMA_PX)
    # The std of n samples is known to 1/sqrt(2n) = 1.1 %; 5 % also absorbs the lens.
    assert depth.std() == pytest.approx(floor, rel=0.05)
    assert abs(depth.mean() - z) < 4 * floor / np.sqrt(n) + floor**2 / z  # + 2nd-order bias


# -- the IEKF -------------------------------------------------------------------------------


def _lissajous(t):
    """A smooth path through the workspace: ~0.35 m/s mean speed, |a| < 0.8 m/s² per axis."""
    w = 0.75  # [rad/s]
    return CENTRE + np.stack(
        [0.3 * np.sin(w * t), 0.2 * np.sin(2 * w * t + 0.5), 0.15 * np.sin(3 * w * t + 1.0)], axis=-1
    )


@pytest.mark.parametrize("model, accel_sigma", [("cv", 1.0), ("ca", 5.0)])
def test_iekf_tracks_lissajous_at_the_triangulation_floor(model, accel_sigma):
    cams = _workcell_rig()
    t = np.arange(300) / FPS  # 10 s
    truth = _lissajous(t)
    clean = _project(cams, truth)
    err_filter, err_tri, nees, nis, in_window = [], [], [], [], []
    for seed in range(2):
        pixels = clean + np.random.default_rng(seed).normal(0.0, SIGMA_PX, clean.shape)
        tri = triangulate_many(cams, pixels)
        f = StereoIEKF(cams, 1 / FPS, model=model, accel_sigma=accel_sigma, pixel_sigma=SIGMA_PX)
        f.initialize(tri[0])  # covariance: the triangulation's, long along the rays
        for k in range(1, len(t)):
            f.predict()
            uv, cov = f.predicted_pixels()
            d = clean[k] - uv  # where the marker really is, against the search window
            in_window.extend(np.einsum("ci,cij,cj->c", d, np.linalg.inv(cov), d) < 9.21)  # χ²₂ 99 %
            result = f.update(pixels[k])
            assert result.measured and 1 <= result.iterations <= 5
            if k >= 30:  # after a 1 s transient from the zero initial velocity
                e = f.position - truth[k]
                err_filter.append(e)
                err_tri.append(tri[k] - truth[k])
                nees.append(e @ np.linalg.solve(f.position_covariance, e))
                nis.append(result.mahalanobis**2)
    rms_filter = np.sqrt(np.mean(np.sum(np.square(err_filter), axis=1)))
    rms_tri = np.sqrt(np.mean(np.sum(np.square(err_tri), axis=1)))
    # Per-frame triangulation sits at the depth floor (~6.5 mm at 1 m); the filter, which
    # also uses the motion model, must be no worse.
    assert rms_tri == pytest.approx(stereo_depth_sigma(1.0, F_PX, BASELINE, SIGMA_PX), rel=0.3)
    assert rms_filter <= 1.2 * rms_tri
    # Consistency: position NEES ~ χ²₃ (mean 3) and innovations ~ χ²₄ (mean 4). The band
    # allows for the deterministic acceleration the white-noise model only approximates.
    assert 0.6 * 3 < np.mean(nees) < 1.4 * 3
    assert 0.6 * 4 < np.mean(nis) < 1.4 * 4
    assert np.mean(in_window) > 0.97


def test_iekf_beats_ekf_close_to_the_cameras():
    """At 0.15-0.25 m a 3 cm prior error is a strong nonlinearity for one linearisation."""
    cams = _parallel_rig()
    rng = np.random.default_rng(4)
    sigma0 = 0.03  # [m] initial position std per axis
    errors = {1: [], 10: []}
    nees = {1: [], 10: []}
    floor2 = []
    for _ in range(100):
        p = np.array([rng.uniform(-0.03, 0.03), rng.uniform(-0.03, 0.03), rng.uniform(0.15, 0.25)])
        start = p + rng.normal(0.0, sigma0, 3)
        pixels = _project(cams, p) + rng.normal(0.0, SIGMA_PX, (2, 2))
        floor2.append(stereo_depth_sigma(p[2], F_PX, BASELINE, SIGMA_PX) ** 2)
        for iterations in errors:
            f = StereoIEKF(cams, 1 / FPS, pixel_sigma=SIGMA_PX, iterations=iterations)
            f.initialize(start, P_position=np.eye(3) * sigma0**2)
            f.update(pixels)
            e = f.position - p
            errors[iterations].append(e)
            nees[iterations].append(e @ np.linalg.solve(f.position_covariance, e))
    rms = {n: np.sqrt(np.mean(np.sum(np.square(e), axis=1))) for n, e in errors.items()}
    depth_floor = np.sqrt(np.mean(floor2))  # ~0.27 mm; lateral error adds ~0.1 mm per axis
    assert rms[10] < 1.5 * depth_floor  # one iterated update reaches the triangulation floor
    assert rms[10] < 0.2 * rms[1]  # the EKF is left millimetres off
    assert 0.6 * 3 < np.mean(nees[10]) < 1.4 * 3  # and the IEKF knows its error
    assert np.mean(nees[1]) > 10 * 3  # while the EKF is overconfident


def _tracking_filter():
    cams = _workcell_rig()
    f = StereoIEKF(cams, 1 / FPS, pixel_sigma=SIGMA_PX)
    p = CENTRE + np.array([0.05, -0.02, 0.03])
    f.initialize(p, v=np.array([0.3, 0.0, 0.0]), velocity_sigma=0.05)  # a settled track
    f.predict()
    return cams, f, p + np.array([0.01, 0.0, 0.0])  # the marker moved 1 cm (0.3 m/s at 30 Hz)


def test_update_with_one_view_missing():
    cams, f, p = _tracking_filter()
    P_pred = f.position_covariance
    pixels = _project(cams, p)
    pixels[1] = np.nan  # the right camera lost the marker
    result = f.update(pixels)
    assert result.measured and result.iterations >= 1
    assert np.all(np.isnan(result.residual_px[1])) and np.all(np.isfinite(result.residual_px[0]))
    assert np.max(np.abs(result.residual_px[0])) < 3 * SIGMA_PX  # fits the view it had
    # The left view constrains the two directions across its ray, not the depth along it.
    ray = cams[0].R[2]
    across = np.linalg.svd(np.eye(3) - np.outer(ray, ray))[0][:, :2]
    P_new = f.position_covariance
    assert np.all(np.diag(across.T @ P_new @ across) < 0.5 * np.diag(across.T @ P_pred @ across))
    assert ray @ P_new @ ray > 0.5 * (ray @ P_pred @ ray)


def test_update_with_no_view_keeps_the_prediction():
    _, f, _ = _tracking_filter()
    x_pred, P_pred = f.state, f.covariance
    result = f.update(np.full((2, 2), np.nan))
    assert not result.measured and result.iterations == 0 and np.isnan(result.mahalanobis)
    np.testing.assert_array_equal(f.state, x_pred)
    np.testing.assert_array_equal(f.covariance, P_pred)
    assert np.isnan(f.innovation_distance(np.full((2, 2), np.nan)))


def test_innovation_distance_separates_the_marker_from_clutter():
    cams, f, p = _tracking_filter()
    marker = f.innovation_distance(_project(cams, p))
    clutter = f.innovation_distance(_project(cams, p + np.array([0.03, 0.0, 0.0])))  # ~16 px off
    assert marker < 3.0 < 10.0 < clutter  # χ²₄ 99 % gate is 3.64²


def test_bad_filter_input_changes_nothing():
    cams = _workcell_rig()
    with pytest.raises(PrvdError, match="unknown motion model 'cj'; valid: cv, ca"):
        StereoIEKF(cams, 1 / FPS, model="cj")
    with pytest.raises(PrvdError, match="dt must be positive"):
        StereoIEKF(cams, 0.0)
    f = StereoIEKF(cams, 1 / FPS)
    with pytest.raises(PrvdError, match="not initialised"):
        f.update(np.zeros((2, 2)))
    f.initialize(CENTRE)
    assert f.state.shape == (6,) and f.covariance.shape == (6, 6)
    x, P = f.state, f.covariance
    with pytest.raises(PrvdError, match=r"shape \(2, 2\), one row per camera"):
        f.update(np.zeros((3, 2)))
    np.testing.assert_array_equal(f.state, x)
    np.testing.assert_array_equal(f.covariance, P)
    with pytest.raises(PrvdError, match="P_position must be"):
        f.initialize(CENTRE, P_position=np.eye(2))
    np.testing.assert_array_equal(f.state, x)


def test_per_view_covariance_weighs_the_views():
    # The isotropic default is the covariance σ² I given explicitly.
    cams, f, p = _tracking_filter()
    pixels = _project(cams, p) + np.array([[1.0, -0.5], [-0.4, 0.8]])  # a few σ off the prediction
    cams, f_default, _ = _tracking_filter()
    cams, f_given, _ = _tracking_filter()
    f_default.update(pixels)
    f_given.update(pixels, np.stack([np.eye(2) * SIGMA_PX**2] * 2))
    np.testing.assert_allclose(f_given.state, f_default.state, atol=1e-12)
    # A view known a million times worse counts as good as absent: the update equals the one
    # without it to about the ratio of the variances (1e-6) of the step.
    cams, f_vague, _ = _tracking_filter()
    cams, f_one, _ = _tracking_filter()
    step = f_one.state.copy()
    f_vague.update(pixels, np.stack([np.eye(2) * SIGMA_PX**2, np.eye(2) * 1e6 * SIGMA_PX**2]))
    one = pixels.copy()
    one[1] = np.nan
    f_one.update(one)
    step = np.abs(f_one.state - step).max()
    assert step > 1e-4
    np.testing.assert_allclose(f_vague.state, f_one.state, atol=1e-4 * step)
    # A covariance elongated along u in the left view: that view's u is trusted less, so the
    # innovation along u counts less than the same innovation along v.
    cams, f_gate, _ = _tracking_filter()
    cov = np.stack([np.diag([25.0, SIGMA_PX**2]), np.eye(2) * SIGMA_PX**2])
    du, dv = _project(cams, p), _project(cams, p)
    du[0, 0] += 3.0
    dv[0, 1] += 3.0
    assert f_gate.innovation_distance(du, cov) < 0.5 * f_gate.innovation_distance(dv, cov)
    with pytest.raises(PrvdError, match="positive definite"):
        f_gate.update(pixels, np.stack([np.zeros((2, 2)), np.eye(2)]))
    with pytest.raises(PrvdError, match=r"shape \(2, 2, 2\)"):
        f_gate.update(pixels, np.eye(2))


def test_predicted_pixels_follow_every_change_of_state():
    """The measurement model is computed once a state: predict, update and carry must each
    give the projection and J P Jᵀ + σ² of the new state, and the shared arrays are read-only."""
    cams = _workcell_rig()
    f = StereoIEKF(cams, 1.0 / FPS, pixel_sigma=SIGMA_PX)
    p0 = CENTRE.copy()
    f.initialize(p0, v=np.array([0.3, 0.0, 0.0]))

    def check():
        uv, cov = f.predicted_pixels()
        np.testing.assert_allclose(uv, _project(cams, f.position), atol=1e-9)
        J = np.stack([cam.projection_jacobian(f.position) for cam in cams])
        expected = J @ f.position_covariance @ np.swapaxes(J, 1, 2) + np.eye(2) * SIGMA_PX**2
        np.testing.assert_allclose(cov, expected, rtol=1e-9)
        assert not uv.flags.writeable and not cov.flags.writeable

    check()
    f.predict()
    check()  # moved 1 cm along x: the pixels of the old state would be ~6 px off
    f.update(_project(cams, p0 + np.array([0.01, 0.0, 0.0])))
    check()
    f.carry(p0 + np.array([0.0, 0.05, 0.0]), np.zeros(3))
    check()


def test_one_view_marker_keeps_its_depth_with_a_rigid_partner():
    """A marker seen by the left camera only for a second (30 frames) while it accelerates in
    depth: one view fixes two directions, so its depth drifts with the motion model; a partner
    measured in both views, at a known distance along the left ray (a glove's rigid pair),
    holds it within 3 sigma of that distance's std plus the partner's depth floor."""
    cams = _workcell_rig()
    rng = np.random.default_rng(3)
    ray = cams[0].R[2]  # the left camera's optical axis [unit]
    offset = 0.1 * ray  # partner 0.1 m farther along the ray: the distance fixes the depth
    distance_sigma = 0.002  # [m] the pair's spread

    def truth(k):
        t = k / FPS
        return CENTRE + np.array([0.1 * t, 0.0, 0.0]) + 0.15 * t * t * ray  # 0.3 m/s² in depth

    def run(hold: bool) -> float:
        f = StereoIEKF(cams, 1.0 / FPS, accel_sigma=2.0, pixel_sigma=SIGMA_PX)
        f.initialize(truth(0), v=np.array([0.1, 0.0, 0.0]), velocity_sigma=0.05)
        worst = 0.0
        for k in range(1, 31):
            f.predict()
            p = truth(k)
            pixels = _project(cams, p) + rng.normal(0.0, SIGMA_PX, (2, 2))
            pixels[1] = np.nan  # the right view does not show it
            f.update(pixels)
            if hold:
                partner = triangulate(cams, _project(cams, p + offset) + rng.normal(0.0, SIGMA_PX, (2, 2)))
                f.update_distance(partner, 0.1, distance_sigma)
            worst = max(worst, abs(float((f.position - p) @ ray)))
        return worst

    floor = stereo_depth_sigma(1.11, F_PX, BASELINE, SIGMA_PX)  # the partner's depth std [m]
    bound = 3.0 * np.hypot(distance_sigma, floor)
    assert run(hold=True) < bound
    assert run(hold=False) > bound  # the geometry: one view alone does not fix the depth


def test_update_distance_refuses_a_bad_sigma():
    cams, f, _ = _tracking_filter()
    with pytest.raises(PrvdError, match="sigma"):
        f.update_distance(np.zeros(3), 0.1, 0.0)
