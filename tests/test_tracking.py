"""Marker tracking on generated demos against ground truth: accuracy, occlusion, distractors,
lossy video, bad input."""

import shutil

import cv2
import numpy as np
import pytest
from painting import copy_demo, hand_moved, paint_disc, paint_frames, rendered_colour

from prvd.cli import main
from prvd.demo import DemoReader, frame_name
from prvd.errors import CalibrationError, DatasetError
from prvd.sim import StereoRigSpec, generate_demo
from prvd.tracks import LOST, MEASURED_ONE, PREDICTED, Tracks
from prvd.vision import TrackerConfig, oracle_floor, track_demo, track_error
from prvd.vision.coherence import MIN_SPAN, SHAPE_MIN_SAMPLES, SHAPE_TOLERANCE, HandShape
from prvd.vision.tracker import COMOTION_TRAVEL, CONFIRM_FRAMES, UnknownMarkerColour

GLOVE_RGB = (41, 41, 43)  # the glove's charcoal, as rendered in shade


@pytest.fixture(scope="module")
def tracked(demo_set):
    """The session's lossless 640x480 demos, each tracked with the paper's HOS clustering."""
    return [(DemoReader(p), track_demo(p, TrackerConfig(method="hos"))) for p in demo_set]


def test_all_markers_tracked_at_the_oracle_floor(tracked):
    for demo, tracks in tracked:
        assert (tracks.status <= MEASURED_ONE).mean(axis=0).min() > 0.95, tracks.status.mean(axis=0)
        err = track_error(tracks, demo.truth())
        floor = oracle_floor(demo)
        assert err.rms_mm <= 2.0, err
        assert err.rms_mm <= 1.3 * floor.rms_mm, (err, floor)


def test_tracks_file_round_trip(tracked, tmp_path):
    _, tracks = tracked[0]
    tracks.save(tmp_path / "tracks.npz")
    back = Tracks.load(tmp_path / "tracks.npz")
    np.testing.assert_array_equal(back.status, tracks.status)
    np.testing.assert_allclose(back.position, tracks.position)
    rows = (tmp_path / "tracks.csv").read_text().splitlines()
    assert rows[0] == "frame,time,marker,x,y,z,status"
    assert len(rows) == 1 + tracks.status.size


def test_occlusion_is_bridged_and_remeasured(demo_set, tmp_path):
    demo = copy_demo(demo_set[0], tmp_path / "occluded")
    m = demo.markers.index("index")
    gap = range(30, 42)  # 12 frames, 0.8 s at 15 Hz, during the approach

    def hide(rgb, cam, k):
        mask = cv2.dilate((demo.mask(cam, k) == m + 1).astype(np.uint8), np.ones((5, 5), np.uint8))
        rgb[mask.astype(bool)] = GLOVE_RGB

    paint_frames(demo, gap, hide)
    tracks = track_demo(demo)
    status = tracks.status[:, m]
    assert (status[list(gap)] == PREDICTED).all(), status[list(gap)]
    after = status[gap.stop : gap.stop + 3]
    assert (after <= MEASURED_ONE).any(), after
    back = gap.stop + int(np.argmax(after <= MEASURED_ONE))
    truth = demo.truth()["markers"]
    assert np.linalg.norm(tracks.position[back + 2, m] - truth[back + 2, m]) < 0.005
    assert (status[gap.stop + 3 :] <= MEASURED_ONE).mean() > 0.95


def test_marker_coloured_blob_on_the_table_never_captures_the_track(demo_set, tmp_path):
    demo = copy_demo(demo_set[1], tmp_path / "distractor")
    m = demo.markers.index("middle")
    truth = demo.truth()
    # A blob of the middle marker's own rendered colour, lying on the table in the hand's way.
    colour = rendered_colour(demo, m)
    spot = np.array([-0.02, -0.03, 0.0])
    paint_frames(demo, range(demo.n_frames),
                 lambda rgb, cam, k: paint_disc(demo, rgb, cam, spot, 0.01, colour))
    tracks = track_demo(demo)
    ok = tracks.status[:, m] <= MEASURED_ONE
    # The blob is a rival at the first frame, so the marker is left out of the start and
    # found once it has moved with the hand (COMOTION_TRAVEL); from then on it is measured.
    moved = hand_moved(truth, demo.markers, COMOTION_TRAVEL)
    assert moved > 0 and ok[moved + 5 :].mean() > 0.95
    err = np.linalg.norm(tracks.position[ok, m] - truth["markers"][ok, m], axis=1)
    assert err.max() < 0.01, err.max()  # never pulled towards the blob 1+ cm away


def test_marker_coloured_blob_among_the_fingers_at_the_start_is_not_taken(demo_set, tmp_path):
    demo = copy_demo(demo_set[2], tmp_path / "rival")
    m = demo.markers.index("wrist")
    truth = demo.truth()
    markers = truth["markers"]
    # A disc of the wrist marker's own rendered colour and size, fixed in the world where the
    # hand starts: at the fingers' centre, nearer the other markers than the wrist is, so
    # it is the tighter hand at the first frame. It stays there while the hand moves off.
    colour = rendered_colour(demo, m)
    fingers = [demo.markers.index(n) for n in ("thumb", "index", "middle", "ring")]
    spot = markers[0, fingers].mean(axis=0) + np.array([0.0, 0.0, -0.03])
    assert np.linalg.norm(markers[0, fingers] - spot, axis=1).sum() < np.linalg.norm(
        markers[0, fingers] - markers[0, m], axis=1).sum()
    radius = demo.markers.markers[m].radius
    paint_frames(demo, range(demo.n_frames),
                 lambda rgb, cam, k: paint_disc(demo, rgb, cam, spot, radius, colour))
    tracks = track_demo(demo)
    ok = tracks.status[:, m] <= MEASURED_ONE
    assert ok.mean() > 0.8  # found once the hand has moved off the disc
    err = np.linalg.norm(tracks.position[ok, m] - markers[ok, m], axis=1)
    # Never the disc, 4+ cm from the wrist: within the 10 mm a tracked marker keeps at 640x480.
    assert err.max() < 0.01, err.max()


def test_mp4_input(tmp_path):
    # mp4v's block transform blurs and shifts marker edges by a fraction of a pixel; at 1 m
    # depth a 0.25 px centroid shift per view moves the triangulated point by about
    # z²·√2·0.25/(f·b) ≈ 5.5 mm along the ray, so 8 mm RMS bounds a working tracker.
    rig = StereoRigSpec()
    demo = DemoReader(generate_demo("pick_place", 5, tmp_path / "mp4", rig=rig, fps=15.0, video="mp4"))
    tracks = track_demo(demo)
    assert (tracks.status <= MEASURED_ONE).mean() > 0.95
    assert track_error(tracks, demo.truth()).rms_mm <= 8.0


def test_bad_input(demo_set, tmp_path, capsys):
    src = demo_set[2]
    for missing, error in (("rig.json", CalibrationError), ("markers.json", DatasetError)):
        d = tmp_path / f"no_{missing}"
        shutil.copytree(src, d)
        (d / missing).unlink()
        with pytest.raises(error, match=missing):
            track_demo(d)
        assert main(["track", str(d), "-q"]) == 2
        assert missing in capsys.readouterr().err
        assert not (d / "tracks.npz").exists()
    # Views with different frame counts.
    d = tmp_path / "short"
    shutil.copytree(src, d)
    (d / "right" / frame_name(DemoReader(d).n_frames - 1)).unlink()
    with pytest.raises(DatasetError, match="different frame counts"):
        track_demo(d)
    # An unreadable video.
    d = tmp_path / "badvideo"
    shutil.copytree(src, d)
    shutil.rmtree(d / "left")
    (d / "left.mp4").write_bytes(b"not a video at all")
    with pytest.raises(DatasetError, match="unreadable video"):
        track_demo(d)


def test_marker_never_shown_is_refused(demo_set, tmp_path):
    # A marker hidden in every frame is indistinguishable from a colour no marker on the glove
    # has: the tracker refuses it by name rather than write tracks of a marker never seen.
    demo = copy_demo(demo_set[2], tmp_path / "no_ring")
    m = demo.markers.index("ring")

    def hide(rgb, cam, k):
        mask = cv2.dilate((demo.mask(cam, k) == m + 1).astype(np.uint8), np.ones((5, 5), np.uint8))
        rgb[mask.astype(bool)] = GLOVE_RGB

    paint_frames(demo, range(demo.n_frames), hide)
    with pytest.raises(UnknownMarkerColour, match=r"marker 'ring' has rgb \[31, 191, 56\]"):
        track_demo(demo)


def test_lens_distortion_through_rig_json(demo_set, tmp_path):
    """Footage from a distorting lens: the frames are warped as a k1 = -0.15 lens would form
    them and rig.json says so; the tracker must undo it through its projection model."""
    import json

    demo = copy_demo(demo_set[0], tmp_path / "distorted")
    rig_doc = json.loads((demo.path / "rig.json").read_text())
    dist = [-0.15, 0.05, 0.0005, -0.0003, 0.0]
    maps = {}
    for entry in rig_doc["cameras"]:
        cam = demo.rig.camera(entry["name"])
        entry["dist"] = dist
        from prvd.rig import Camera

        lens = Camera(cam.name, cam.width, cam.height, cam.K, np.array(dist), cam.R, cam.t)
        v, u = np.mgrid[0 : cam.height, 0 : cam.width].astype(float)
        xy = lens.undistort_pixels(np.stack([u, v], axis=-1))  # the ray of each output pixel
        src = xy @ cam.K[:2, :2].T + cam.K[:2, 2]  # where the ideal camera saw that ray
        maps[cam.name] = (src[..., 0].astype(np.float32), src[..., 1].astype(np.float32))
    (demo.path / "rig.json").write_text(json.dumps(rig_doc))

    def warp(rgb, cam, k):
        rgb[:] = cv2.remap(rgb.copy(), *maps[cam], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)

    paint_frames(demo, range(demo.n_frames), warp)
    tracks = track_demo(DemoReader(demo.path))
    assert (tracks.status <= MEASURED_ONE).mean() > 0.95
    assert track_error(tracks, demo.truth()).rms_mm <= 2.5


def test_track_command_writes_tracks_and_scores(demo_set, tmp_path, capsys):
    out = tmp_path / "t" / "tracks.npz"
    assert main(["track", str(demo_set[0]), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert out.is_file() and out.with_suffix(".csv").is_file()
    assert "oracle floor" in printed and "RMS" in printed
    assert not list(out.parent.glob(".*partial"))


def _hand_at(t: float) -> np.ndarray:
    """(5, 3) markers of a synthetic hand at time t [s]: travelling at 0.4 m/s along x, the
    index fingertip closing on the thumb at 0.1 m/s for 0.3 s (a grasp)."""
    offsets = np.array([[0.0, -0.09, 0.0], [0.0, 0.0, 0.0], [0.0, 0.028, 0.0], [0.0, 0.05, 0.0],
                        [-0.16, 0.0, 0.03]])
    offsets[1, 1] -= 0.1 * min(t, 0.3)
    return offsets + np.array([0.4 * t, 0.0, 0.3])


def _frames_to_shed(shape: HandShape, dt: float, limit: int = 60) -> int:
    """Learns the synthetic hand for 30 frames (asserting that no true marker ever leaves its
    ranges), then leaves the ring marker's track on a still object: frames until the ring's
    distances to most of the others are out of their ranges."""
    every = np.ones(5, bool)
    for k in range(30):
        p = _hand_at(k * dt)
        if k >= SHAPE_MIN_SAMPLES:
            for m in range(5):
                others = np.array([n for n in range(5) if n != m])
                assert shape.violations(m, p[m], others, p[others]) == (0, 4), (k, m)
        shape.learn(p, every)
    ring, others = 3, np.array([0, 1, 2, 4])
    left = _hand_at(30 * dt)[ring]
    for frames, k in enumerate(range(30, 30 + limit)):
        p = _hand_at(k * dt)
        p[ring] = left
        bad, known = shape.violations(ring, left, others, p[others])
        if 2 * bad > known:
            return frames
        shape.learn(p, every)
    return limit


def test_hand_shape_keeps_the_glove_and_sheds_an_object_left_behind():
    """Ranges learned while the hand travels at 0.4 m/s and grasps (the index closing 30 mm
    on the thumb) hold every true marker. An object that the ring marker's track took, left
    behind, is out of its ranges before the hand has travelled a hand's span and the
    tolerance from it, because a range widens no faster than SHAPE_RATE; ranges that widen
    freely would follow it for ever."""
    dt = 1 / 30
    frames = _frames_to_shed(HandShape(5, dt), dt)
    assert frames * dt * 0.4 <= MIN_SPAN + SHAPE_TOLERANCE, frames
    assert _frames_to_shed(HandShape(5, dt, rate=np.inf), dt) == 60
    # And an object a hand's span from the hand is refused outright.
    p = _hand_at(1.0)
    ring, others = 3, np.array([0, 1, 2, 4])
    far = p[0] + np.array([0.0, -(MIN_SPAN + SHAPE_TOLERANCE) - 0.05, 0.0])
    assert HandShape(5, dt).coherent(ring, far, others, p[others])  # nothing learned: no constraint
    shape = HandShape(5, dt)
    for k in range(SHAPE_MIN_SAMPLES):
        shape.learn(_hand_at(k * dt), np.ones(5, bool))
    assert shape.coherent(ring, p[ring], others, p[others])
    assert not shape.coherent(ring, far, others, p[others])


def test_a_lone_marker_coloured_ball_restarts_nothing(demo_set, tmp_path):
    """Every marker is hidden for 15 frames (1 s), long enough for all to be lost, while a
    ball of the thumb's rendered colour and size lies on the table 12 cm from the hand: a lone
    blob of a marker's colour is no hand, so nothing is measured until the glove shows again,
    and then the tracks restart on the markers themselves."""
    src = DemoReader(demo_set[2])
    m = src.markers.index("thumb")
    truth = src.truth()
    demo = copy_demo(src.path, tmp_path / "lone")
    colour = rendered_colour(demo, m)
    spot = truth["markers"][0, m] * np.array([1.0, 1.0, 0.0]) + np.array([0.12, 0.0, 0.012])
    gap = range(30, 45)

    def paint(rgb, cam, k):
        paint_disc(demo, rgb, cam, spot, 0.01, colour)
        if k in gap:
            hide = cv2.dilate((demo.mask(cam, k) > 0).astype(np.uint8), np.ones((5, 5), np.uint8))
            rgb[hide.astype(bool)] = GLOVE_RGB

    paint_frames(demo, range(demo.n_frames), paint)
    tracks = track_demo(demo)
    assert (tracks.status[list(gap)[-5:]] == LOST).all(), tracks.status[list(gap)]  # all lost
    measured = tracks.status <= MEASURED_ONE
    assert not measured[list(gap)].any()
    err = np.linalg.norm(tracks.position[measured[:, m], m] - truth["markers"][measured[:, m], m], axis=1)
    # 12 cm from the ball: a frame taken from it is 100+ mm off; the thumb's own frames are
    # within the 640x480 rig's depth floor (test_all_markers_tracked_at_the_oracle_floor).
    assert err.max() < 0.01, err.max()
    after = measured[gap.stop + CONFIRM_FRAMES + 5 :]
    assert after.mean() > 0.9, after.mean(axis=0)
