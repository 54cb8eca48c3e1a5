"""Imaging conditions: clean is today's output bit for bit; each knob moves the images the way its
physics says; the truth stays exact under lab and hard; bad knobs are refused by name."""

import hashlib
import json
import re
from pathlib import Path

import cv2
import numpy as np
import pytest

from prvd.cli import main
from prvd.demo import DemoReader
from prvd.rig import Camera, intrinsics_from_fovy
from prvd.sim import StereoRigSpec, generate_demo
from prvd.sim.conditions import (
    PRESETS,
    CameraConditions,
    Conditions,
    ConditionsError,
    LightingConditions,
    MarkerConditions,
    light_rgb,
    load_conditions,
    planckian_xy,
)
from prvd.sim.sensor import Lens, Sensor, srgb_slope, to_linear, vignetting_map

SMALL = StereoRigSpec(width=160, height=120)
README = Path(__file__).resolve().parents[1] / "README.md"
# A patch of bare table in the small rig's left view that the hand and objects never cross.
TABLE = (slice(85, 95), slice(20, 40))

# Hashes of the PNG views and masks (paths and bytes, in path order) and of truth.npz's arrays of
# `generate_demo("pick_place", 0, rig=SMALL, fps=10)`, recorded from prvd before imaging
# conditions existed (commit 26e4f15). They change if MuJoCo, Mesa or OpenCV's PNG encoder do.
CLEAN_FILES_SHA256 = "5033baf332095ba5fce5b012af2c56d40d1bf3abb129c106d04f68d115af37df"
CLEAN_TRUTH_SHA256 = "2f022e78a598c2bd4231ca78f2a64bb1b6cec46253022a33654276d6254fcf4c"


def _conditions(doc: dict) -> Conditions:
    return Conditions.from_json(doc, "test")


def _generate(tmp_path, name, conditions, rig=SMALL, fps=10.0, seed=0, **kw) -> DemoReader:
    return DemoReader(generate_demo("pick_place", seed, tmp_path / name, rig=rig, fps=fps,
                                    conditions=conditions, **kw))


def test_clean_is_todays_output_bit_for_bit(tmp_path):
    demo = _generate(tmp_path, "clean", "clean")
    files = hashlib.sha256()
    for f in sorted(demo.path.rglob("*.png")):
        files.update(f.relative_to(demo.path).as_posix().encode())
        files.update(f.read_bytes())
    truth = hashlib.sha256()
    with np.load(demo.path / "truth.npz", allow_pickle=False) as t:
        for key in sorted(t.files):
            truth.update(key.encode())
            truth.update(np.ascontiguousarray(t[key]).tobytes())
    assert files.hexdigest() == CLEAN_FILES_SHA256
    assert truth.hexdigest() == CLEAN_TRUTH_SHA256
    assert demo.meta["conditions"]["name"] == "clean"
    assert np.all(np.asarray(demo.rig[0].dist) == 0)


# The camera model, on synthetic light.

def _flat(value: int, shape=(240, 320)) -> np.ndarray:
    return to_linear(np.full(shape + (3,), value, np.uint8))


def test_noise_variance_of_a_flat_patch_is_the_predicted_one():
    camera = CameraConditions(full_well_e=4000.0, read_noise_e=8.0, gain=2.0)
    sensor = Sensor(camera, 320, 240, (159.5, 119.5), seed=1, index=0)
    out = sensor.capture(_flat(128), frame=0).astype(float)
    signal = float(_flat(128)[0, 0, 0])
    # 8-bit standard deviation: the sRGB slope times the noise of (signal FW / G) electrons plus
    # read noise, scaled back by G / FW; quantisation adds 1/12 DN².
    sigma = srgb_slope(128) * float(sensor.noise_sigma(signal))
    predicted = sigma**2 + 1.0 / 12.0
    n = out.size
    # Sampling error of a variance is sqrt(2/n) of it (0.3 % here); the delta method's
    # curvature term is (sigma/signal)^2-small (0.2 %): 3 % is ten times both.
    assert out.var() == pytest.approx(predicted, rel=0.03), (out.var(), predicted, n)
    assert abs(out.mean() - 128) < 0.1  # zero-mean noise leaves the level
    # Four times the gain at the same brightness: four times the shot-noise variance.
    loud = Sensor(CameraConditions(full_well_e=4000.0, gain=8.0), 320, 240, (159.5, 119.5), 1, 0)
    quiet = Sensor(CameraConditions(full_well_e=4000.0, gain=2.0), 320, 240, (159.5, 119.5), 1, 0)
    ratio = (loud.capture(_flat(128), 0).var() - 1 / 12) / (quiet.capture(_flat(128), 0).var() - 1 / 12)
    assert ratio == pytest.approx(4.0, rel=0.05)


def test_the_camera_model_develops_what_its_formula_says():
    # 72 rows: two whole blocks of BLOCK_ROWS and a short one, so a misaligned block would show.
    w, h, centre = 96, 72, (47.5, 35.5)
    camera = CameraConditions(exposure_ev=0.3, gain=2.0, full_well_e=8000.0, read_noise_e=5.0, wb_red=0.9,
                              wb_blue=1.1, vignetting=0.3)
    sensor = Sensor(camera, w, h, centre, seed=3, index=1)
    rgb = np.random.default_rng(2).integers(0, 256, (h, w, 3), dtype=np.uint8)
    out = sensor.capture(to_linear(rgb), frame=5).astype(int)
    # The module's steps in float64: vignetting and exposure, noise, clipping, white balance,
    # clipping, sRGB encoding (IEC 61966-2-1) and rounding.
    light = to_linear(rgb).astype(float) * vignetting_map(w, h, centre, 0.3)[..., None] * 2.0**0.3
    light = light + sensor.noise_sigma(light) * sensor.normal(5, light.shape)
    light = np.clip(np.minimum(light, 1.0) * np.array([0.9, 1.0, 1.1]), 0.0, 1.0)
    srgb = np.where(light <= 0.0031308, 12.92 * light, 1.055 * light ** (1 / 2.4) - 0.055)
    expected = np.round(255.0 * srgb)
    # The camera rounds light to a 16-bit grid before encoding: half a step (0.5/65535) moves a
    # value by at most 255 * 12.92 * 0.5 / 65535 = 0.025 levels, so at most 2.5 % of the values
    # can round to the neighbouring level, and none further.
    diff = np.abs(out - expected)
    assert diff.max() <= 1
    assert np.mean(diff > 0) < 0.025


def test_noise_is_drawn_per_camera_and_frame_from_the_seed():
    camera = CameraConditions(full_well_e=4000.0)
    a = Sensor(camera, 64, 48, (31.5, 23.5), seed=5, index=0)
    np.testing.assert_array_equal(a.capture(_flat(100, (48, 64)), 3), a.capture(_flat(100, (48, 64)), 3))
    b = Sensor(camera, 64, 48, (31.5, 23.5), seed=5, index=1)
    assert not np.array_equal(a.capture(_flat(100, (48, 64)), 3), b.capture(_flat(100, (48, 64)), 3))
    assert not np.array_equal(a.capture(_flat(100, (48, 64)), 3), a.capture(_flat(100, (48, 64)), 4))


def test_vignetting_darkens_the_corners_by_the_configured_factor():
    sensor = Sensor(CameraConditions(vignetting=0.4), 320, 240, (159.5, 119.5), 0, 0)
    light = to_linear(sensor.capture(_flat(200), 0)).astype(float)
    centre = light[119:121, 159:161].mean()
    # 8-bit rounding at these levels is under 0.3 % of the light.
    for corner in (light[0, 0], light[0, -1], light[-1, 0], light[-1, -1]):
        assert corner.mean() / centre == pytest.approx(0.6, abs=0.006)
    row = light[120, :160, 1]
    assert np.all(np.diff(row) >= -1e-6)  # brighter towards the centre all the way


def test_exposure_and_white_balance_scale_the_light():
    sensor = Sensor(CameraConditions(exposure_ev=1.0, wb_red=1.2, wb_blue=0.8), 64, 48, (31.5, 23.5), 0, 0)
    light = to_linear(sensor.capture(_flat(100, (48, 64)), 0)).astype(float).mean(axis=(0, 1))
    base = float(_flat(100)[0, 0, 0])
    # One stop doubles the light; the white-balance gains multiply red and blue. Rounding to 8
    # bits moves a level of ~125 by up to 0.4 %, its light (~level^2.4) by up to 1 %.
    assert light[1] / base == pytest.approx(2.0, rel=0.01)
    assert light[0] / light[1] == pytest.approx(1.2, rel=0.01)
    assert light[2] / light[1] == pytest.approx(0.8, rel=0.01)


def test_an_ideal_camera_writes_the_render_unchanged():
    rgb = np.random.default_rng(0).integers(0, 256, (48, 64, 3), dtype=np.uint8)
    ideal = Sensor(CameraConditions(), 64, 48, (31.5, 23.5), 0, 0)
    np.testing.assert_array_equal(ideal.capture(to_linear(rgb), 0), rgb)


def test_jpeg_quality_degrades_monotonically():
    # Blocks of colour with sharp edges, like markers on a table.
    rgb = cv2.resize(np.random.default_rng(1).integers(0, 256, (6, 8, 3), dtype=np.uint8), (64, 48),
                     interpolation=cv2.INTER_NEAREST)
    errors = []
    for q in (90, 50, 10):
        out = Sensor(CameraConditions(jpeg_quality=q), 64, 48, (31.5, 23.5), 0, 0).capture(to_linear(rgb), 0)
        errors.append(np.abs(out.astype(int) - rgb).mean())
    assert 0 < errors[0] < errors[1] < errors[2]


def test_colour_temperature_follows_the_planckian_locus():
    # CIE illuminant A is a Planckian radiator at 2856 K: (x, y) = (0.44757, 0.40745) (CIE 15).
    assert planckian_xy(2856.0) == pytest.approx((0.44757, 0.40745), abs=1e-3)
    np.testing.assert_array_equal(light_rgb(6500.0), [1.0, 1.0, 1.0])  # the camera's balance
    warm, cold = light_rgb(3000.0), light_rgb(10000.0)
    assert warm[0] > 1.0 > warm[2] and cold[0] < 1.0 < cold[2]
    with pytest.raises(ConditionsError, match="1667"):
        planckian_xy(1000.0)


def test_lens_canvas_maps_every_pixel_back_through_the_distortion():
    K = intrinsics_from_fovy(48.0, 160, 120)
    dist = np.array([-0.25, 0.05, 0.001, -0.001, 0.0])
    lens = Lens(K, dist, 160, 120)
    assert lens.canvas_width > 160 and lens.canvas_height > 120  # barrel: the corners see further
    camera = Camera("c", 160, 120, K, dist, np.eye(3), np.zeros(3))
    canvas = lens.canvas_camera(camera)
    # The canvas point each pixel samples lies on the ray that the distorting camera projects
    # onto that pixel.
    ys, xs = np.mgrid[0:120, 0:160]
    rays = canvas.undistort_pixels(np.stack([lens.map_x, lens.map_y], axis=-1))
    back = camera.project(np.concatenate([rays, np.ones(rays.shape[:-1] + (1,))], axis=-1))
    assert np.abs(back - np.stack([xs, ys], axis=-1)).max() < 1e-6
    # Labels: a disc of radius 6 px drawn on the canvas lands where the pixels' rays meet it.
    cc = lens.canvas_K[:2, 2]
    centre = cc + np.array([40.0, -25.0])
    gy, gx = np.mgrid[0 : lens.canvas_height, 0 : lens.canvas_width]
    disc = (np.hypot(gx - centre[0], gy - centre[1]) < 6.0).astype(np.uint8)

    def cast(rays):  # what each ray meets: the disc, exactly
        point = lens.f * rays[:, :2] / rays[:, 2:] + cc
        return (np.hypot(*(point - centre).T) < 6.0).astype(np.uint8)

    window = (100, 10, 150, 60)
    labels = lens.warp_labels(disc, window, cast)
    exact = np.hypot(lens.map_x - centre[0], lens.map_y - centre[1]) < 6.0
    inside = np.zeros_like(exact)
    inside[10:60, 100:150] = True
    np.testing.assert_array_equal(labels.astype(bool), exact & inside)
    assert labels.sum() > 80


# Knobs through generation.

def _table(demo: DemoReader) -> np.ndarray:
    """(F, 3) mean colour of the bare table patch of the left view, per frame."""
    return np.array([f[TABLE].reshape(-1, 3).mean(axis=0) for f in demo.frames("left")])


def test_light_intensity_and_colour_temperature_scale_the_lit_table(tmp_path):
    # No ambient and no headlight: the table shows the directional lights alone, in proportion.
    dark = {"ambient": 0.0, "headlight": 0.0}
    base = _table(_generate(tmp_path, "a", _conditions({"lighting": dark}), fps=1.0))
    bright = _table(_generate(tmp_path, "b", _conditions({"lighting": {**dark, "intensity": 1.5}}), fps=1.0))
    warm = _table(_generate(tmp_path, "c", _conditions({"lighting": {**dark, "colour_temperature_K": 3000}}),
                            fps=1.0))
    # 8-bit rounding of levels near 100: 0.5 %.
    np.testing.assert_allclose(bright / base, 1.5, rtol=0.01)
    expected = light_rgb(3000.0) ** (1 / 2.2)  # shaded in display values (module docstring)
    cast = (warm / warm[:, 1:2]) / (base / base[:, 1:2])
    np.testing.assert_allclose(cast, np.broadcast_to(expected, warm.shape), rtol=0.015)


def test_flicker_modulates_all_light_by_its_amplitude(tmp_path):
    # 13 Hz flicker sampled at 10 fps aliases to 3 Hz: the 65 frames sample its phase evenly,
    # so the table's relative standard deviation is the amplitude over sqrt(2).
    c = _conditions({"lighting": {"flicker": 0.2, "flicker_hz": 13.0}})
    table = _table(_generate(tmp_path, "f", c))[:, 1]
    steady = _table(_generate(tmp_path, "s", "clean"))[:, 1]
    assert np.ptp(steady) == 0
    assert table.std() / table.mean() == pytest.approx(0.2 / np.sqrt(2), rel=0.1)


def test_shadows_only_darken(tmp_path):
    lit = _generate(tmp_path, "a", _conditions({"lighting": {"azimuth_deg": 1.0}}), fps=1.0)
    shaded = _generate(tmp_path, "b", _conditions({"lighting": {"azimuth_deg": 1.0, "shadow_map_px": 1024}}),
                       fps=1.0)
    for k, (a, b) in enumerate(zip(lit.frames("left"), shaded.frames("left"))):
        diff = b.astype(int) - a.astype(int)
        # MuJoCo draws a shadow-casting light in a pass of its own and adds it; on the markers'
        # brightest pixels the sum comes out a few levels above the single pass (measured: up
        # to 10 on 2-5 pixels a frame), so the markers are left out.
        off_markers = lit.mask("left", k) == 0
        assert diff.max(axis=2)[off_markers].max() <= 1  # a shadow takes light away, never adds any
        assert (diff.min(axis=2) < -20).sum() > 20  # and the hand casts one


def _marker_brightness_moments(demo: DemoReader) -> np.ndarray:
    """(N, 2) relative spread (std / mean) and skewness of the brightness of each fully visible
    marker's pixels in the left view."""
    stats = []
    truth = demo.truth()
    for k, frame in enumerate(demo.frames("left")):
        mask = demo.mask("left", k)
        for i in range(len(demo.markers)):
            if truth["fully_visible"][k, 0, i]:
                lum = frame[mask == i + 1].astype(float).mean(axis=1)
                stats.append((lum.std() / lum.mean(), ((lum - lum.mean()) ** 3).mean() / lum.std() ** 3))
    return np.array(stats)


def test_shaded_markers_are_spheres_not_discs(tmp_path):
    rig = StereoRigSpec(width=320, height=240)
    # A Lambertian sphere lit from the camera (MuJoCo's headlight alone, no emission): pixel
    # brightness is cos of the normal's angle to the view, whose density over the disc is 2x
    # on [0, 1]: std / mean = sqrt(1/18) / (2/3) = 0.354, skewness -0.566. The 28-sided
    # tessellation's facets and silhouette and the ~10 px blobs' rim pixels move both by some
    # 10 %; 20 % is allowed.
    lambert = _conditions({"markers": {"emission": 0.0, "specular": 0.0},
                           "lighting": {"ambient": 0.0, "headlight": 1.0, "intensity": 0.0, "specular": 0.0}})
    demo = _generate(tmp_path, "l", lambert, rig=rig, fps=2.0)
    moments = np.median(_marker_brightness_moments(demo), axis=0)
    assert moments[0] == pytest.approx(np.sqrt(1 / 18) / (2 / 3), rel=0.2)
    assert moments[1] == pytest.approx(-0.566, rel=0.2)
    # The lab's markers under the lab's lights are shaded spheres too; clean's self-lit markers
    # are nearly flat discs.
    lab_light = {k: v for k, v in PRESETS["lab"].lighting.to_json().items() if k != "shadow_map_px"}
    lab = _conditions({"markers": PRESETS["lab"].markers.to_json(), "lighting": lab_light})
    shaded = np.median(_marker_brightness_moments(_generate(tmp_path, "s", lab, rig=rig, fps=2.0)), axis=0)
    flat = np.median(_marker_brightness_moments(_generate(tmp_path, "f", "clean", rig=rig, fps=2.0)), axis=0)
    assert shaded[0] > 1.5 * flat[0]


def test_motion_blur_smears_moving_markers_only(tmp_path):
    clean = _generate(tmp_path, "clean", "clean")
    blurred = _generate(tmp_path, "blur", _conditions({"camera": {"shutter_deg": 360, "blur_samples": 8}}))
    truth = clean.truth()
    # The truth and the masks are taken at mid-exposure: the very instant of the clean frame.
    for key, value in blurred.truth().items():
        np.testing.assert_array_equal(value, truth[key], err_msg=key)
    # How far the markers' images move from the previous frame's instant to the next one's,
    # which brackets the exposure (the frame interval at 360°, centred on the frame).
    pixels = truth["pixels"][:, 0]
    step = np.linalg.norm(np.diff(pixels, axis=0), axis=-1).max(axis=1)  # [px] frame k to k + 1
    travel = np.full(len(pixels), np.nan)
    travel[1:-1] = np.maximum(step[:-1], step[1:])
    still = fast = 0
    for k, (a, b) in enumerate(zip(clean.frames("left"), blurred.frames("left"))):
        np.testing.assert_array_equal(clean.mask("left", k), blurred.mask("left", k))
        lo = np.clip(np.floor(pixels[k].min(axis=0) - 6).astype(int), 0, None)
        hi = np.ceil(pixels[k].max(axis=0) + 6).astype(int)
        box = (slice(lo[1], hi[1]), slice(lo[0], hi[0]))
        if travel[k] < 0.05:
            # Markers still to 1/20 px between frames: the exposure's renders are nearly the same
            # image (the hand's 0.2 mm tremor still moves edges by ~1/30 px), edges stay sharp.
            assert _edge_energy(b[box]) > 0.9 * _edge_energy(a[box]), k
            still += 1
        elif travel[k] > 4.0:
            # Smeared over four times the width of their ~1 px edges: the gradient energy of
            # the markers' surroundings drops by more than half.
            assert _edge_energy(b[box]) < 0.5 * _edge_energy(a[box]), k
            fast += 1
    assert still >= 3 and fast >= 3, (still, fast)


def _edge_energy(img: np.ndarray) -> float:
    """Mean squared difference of neighbouring pixels' grey levels [DN²]."""
    g = img.astype(float).mean(axis=2)
    return float((np.diff(g, axis=0) ** 2).mean() + (np.diff(g, axis=1) ** 2).mean())


def _centroid_errors(demo: DemoReader) -> np.ndarray:
    """(N, 2) mask centroid minus projected truth centre [px] over every fully visible marker."""
    truth = demo.truth()
    errors = []
    for k in range(demo.n_frames):
        for c, cam in enumerate(demo.cameras):
            mask = demo.mask(cam, k)
            for i in range(len(demo.markers)):
                if truth["fully_visible"][k, c, i]:
                    ys, xs = np.nonzero(mask == i + 1)
                    errors.append([xs.mean(), ys.mean()] - truth["pixels"][k, c, i])
    return np.array(errors)


def _assert_todays_tolerance(errors: np.ndarray) -> None:
    """tests/test_generate.py's bounds on mask centroid minus projected centre: no convention
    bias, blob quantisation within 0.25 px at the 99th percentile and 0.30 px at worst."""
    assert len(errors) > 100
    distance = np.linalg.norm(errors, axis=1)
    # The mean of ~150 errors of ~0.1 px spread: 0.01 px of sampling error, 0.05 px allowed.
    assert np.abs(errors.mean(axis=0)).max() <= 0.05, errors.mean(axis=0)
    assert np.percentile(distance, 99) <= 0.25, np.sort(distance)[-5:]
    assert distance.max() <= 0.30, np.sort(distance)[-5:]


def test_distortion_moves_the_blobs_where_project_says(tmp_path):
    dist = {"k1": -0.2, "k2": 0.04, "p1": 0.001, "p2": -0.001}
    demo = _generate(tmp_path, "d", _conditions({"camera": dist}), rig=StereoRigSpec(), fps=3.0)
    np.testing.assert_allclose(demo.rig[0].dist, [-0.2, 0.04, 0.001, -0.001, 0.0])
    truth = demo.truth()
    pinhole = Camera("p", 640, 480, demo.rig[0].K, np.zeros(5), demo.rig[0].R, demo.rig[0].t)
    moved = np.linalg.norm(pinhole.project(truth["markers"]) - truth["pixels"][:, 0], axis=-1)
    assert moved.max() > 1.5  # the lens moves markers by five times the tolerance
    # Today's tolerance (tests/test_generate.py), on the distorted masks.
    _assert_todays_tolerance(_centroid_errors(demo))
    # The pixels went through the same map as the masks: the red thumb's colour blob sits on
    # its mask (the blob's soft edge lets the two differ by a tenth of a pixel or so).
    for k, frame in enumerate(demo.frames("left")):
        if truth["fully_visible"][k, 0, 0]:
            red = (frame[..., 0] > 120) & (frame[..., 1] < 90) & (frame[..., 2] < 90)
            ys, xs = np.nonzero(red & (demo.mask("left", k) == 1))
            my, mx = np.nonzero(demo.mask("left", k) == 1)
            assert np.hypot(xs.mean() - mx.mean(), ys.mean() - my.mean()) < 0.35
    fraction = truth["visible_fraction"][truth["fully_visible"]]
    assert np.all((fraction > 0.9) & (fraction < 1.1))  # the lens's area scale is accounted for


@pytest.mark.parametrize("preset", ["lab", "hard"])
def test_truth_is_exact_under_the_presets(tmp_path, preset):
    demo = _generate(tmp_path, preset, preset, rig=StereoRigSpec(), fps=3.0)
    assert demo.meta["conditions"]["name"] == preset
    _assert_todays_tolerance(_centroid_errors(demo))


def test_presets_are_deterministic_per_seed(tmp_path):
    rig = StereoRigSpec(width=64, height=48)
    a = _generate(tmp_path, "a", "hard", rig=rig, fps=2.0, seed=7)
    b = _generate(tmp_path, "b", "hard", rig=rig, fps=2.0, seed=7)
    assert a.meta["conditions"] == b.meta["conditions"]
    for fa, fb in zip(a.frames("left"), b.frames("left")):
        np.testing.assert_array_equal(fa, fb)
    drawn = a.meta["conditions"]
    for section in ("lighting", "markers", "camera"):
        assert drawn[section] == PRESETS["hard"].draw(7).to_json()[section]
        assert drawn[section] != PRESETS["hard"].draw(8).to_json()[section]
        for name, value in drawn[section].items():
            spec = getattr(PRESETS["hard"], section).knobs()[name][0]
            assert isinstance(value, (int, float)) and spec.lo <= value <= spec.hi, (section, name)


# Bad input.

@pytest.mark.parametrize("doc, words", [
    ({"lighting": {"brightness": 2}}, ["lighting.brightness", "intensity"]),
    ({"camera": {"vignetting": 1.5}}, ["camera.vignetting", "[0, 0.9]"]),
    ({"camera": {"shutter_deg": [200, 100]}}, ["camera.shutter_deg", "lo > hi"]),
    ({"lighting": {"count": 2.5}}, ["lighting.count", "[1, 4]"]),
    ({"markers": {"emission": "high"}}, ["markers.emission", "[0, 1]"]),
    ({"scene": {"clutter": 40}}, ["clutter", "[0, 12]"]),
    ({"optics": {}}, ["optics", "lighting"]),
    ({"preset": "studio"}, ["studio", "clean, lab, hard"]),
    ({"camera": {"read_noise_e": 5}}, ["read_noise_e", "full_well_e"]),
])
def test_bad_knobs_exit_2_naming_knob_and_range(tmp_path, capsys, doc, words):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    out = tmp_path / "out"
    assert main(["generate", "--conditions", str(path), "--out", str(out), "-q", "--demos", "1"]) == 2
    err = capsys.readouterr().err
    assert "prvd generate: error:" in err and all(w in err for w in words), err
    assert not out.exists()


def test_unknown_preset_or_bad_file_exits_2(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["generate", "--conditions", "studio", "--out", str(out), "-q"]) == 2
    assert "clean, lab, hard" in capsys.readouterr().err
    broken = tmp_path / "broken.json"
    broken.write_text("{\"lighting\": ")
    assert main(["generate", "--conditions", str(broken), "--out", str(out), "-q"]) == 2
    assert "not valid JSON" in capsys.readouterr().err
    assert main(["generate", "--conditions", str(tmp_path / "missing.json"), "--out", str(out), "-q"]) == 2
    assert "no such conditions file" in capsys.readouterr().err
    folding = tmp_path / "fold.json"
    folding.write_text(json.dumps({"camera": {"k1": -0.9}}))
    assert main(["generate", "--conditions", str(folding), "--out", str(out), "-q"]) == 2
    assert "folds" in capsys.readouterr().err
    assert not out.exists()


def test_a_conditions_file_starts_from_its_preset():
    doc = {"preset": "lab", "camera": {"read_noise_e": 3}, "scene": {"clutter": 1}}
    c = Conditions.from_json(doc, "f.json")
    assert c.camera.read_noise_e == 3 and c.camera.full_well_e == PRESETS["lab"].camera.full_well_e
    assert c.lighting == PRESETS["lab"].lighting
    assert c.scene.clutter == 1 and c.scene.table_texture == PRESETS["lab"].scene.table_texture
    assert load_conditions(None) == PRESETS["clean"] and load_conditions("lab") is PRESETS["lab"]


def test_readme_and_module_docstring_document_every_knob():
    import prvd.sim.conditions as module

    for cls in (LightingConditions, MarkerConditions, CameraConditions):
        for name, (spec, default) in cls.knobs().items():
            pattern = rf"^``{cls.section}\.{name}``\s+(\S+)\s+(\[[^]]+\])\s+(\S+)$"
            row = re.search(pattern, module.__doc__, re.M)
            assert row, f"module docstring lacks {cls.section}.{name}"
            expected = (spec.unit or "1", f"[{spec.lo:g}, {spec.hi:g}]", f"{default:g}")
            assert row.groups() == expected, row.groups()
    text = README.read_text()
    section = text[text.index("## Imaging conditions"):]
    section = section[: section.index("\n## ", 3)]
    for cls in (LightingConditions, MarkerConditions, CameraConditions):
        for name, (spec, default) in cls.knobs().items():
            row = re.search(rf"^\| `{cls.section}\.{name}` \|([^\n]*)$", section, re.M)
            assert row, f"README lacks {cls.section}.{name}"
            cells = [c.strip() for c in row.group(1).split("|")]
            assert cells[0] == (spec.unit or "1") and cells[1] == f"[{spec.lo:g}, {spec.hi:g}]", cells
            assert cells[2] == f"{default:g}", cells
