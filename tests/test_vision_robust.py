"""Vision that reports only what it saw: partly hidden markers, markers out of view, a
same-coloured distractor, an unknown marker colour, and the overlay video.

Bounds come from the stereo geometry: a pixel error δ in one view moves the triangulated point
along the ray by about z² δ / (f b) (the depth floor of ``prvd.vision.triangulation``).
"""

import json

import cv2
import numpy as np
import pytest
from painting import copy_demo, hand_moved, paint_disc, paint_frames, rendered_colour

from prvd.cli import main
from prvd.demo import DemoReader
from prvd.pipeline import _unusable_frames
from prvd.sim import StereoRigSpec, generate_demo
from prvd.tracks import MEASURED_BOTH, MEASURED_ONE, Tracks
from prvd.vision import track_demo
from prvd.vision.overlay import STATUS_RGB
from prvd.vision.tracker import COMOTION_TRAVEL

CARD_RGB = (150, 150, 150)  # a grey card, far from every marker colour
GLOVE_RGB = (41, 41, 43)  # the glove's charcoal, as rendered in shade
FIT_ERROR_PX = 0.5  # worst centre error of the arc fit on a 6-7 px marker (test_measurement's
# synthetic discs: 0.22 px mean, under 1 px at the worst over 200 cuts of a 6 px disc)


def _depth_per_px(demo: DemoReader, p: np.ndarray) -> float:
    """z² / (f b) at ``p`` in [m/px]: the depth error of one pixel of disparity error."""
    cam = demo.rig[0]
    z = float(cam.to_camera(p)[2])
    return z * z / (cam.K[0, 0] * demo.rig.baseline)


def test_partly_hidden_marker_is_measured_by_its_visible_arc(demo_set, tmp_path):
    """A grey card hides 25-80 % of the wrist marker in the left view for 25 frames: the
    centroid of the visible part is 1-3 px off the centre (~15-40 mm in depth), the arc fit
    less than FIT_ERROR_PX."""
    src = DemoReader(demo_set[0])
    m = src.markers.index("wrist")
    truth = src.truth()
    span = range(20, 45)
    demo = copy_demo(src.path, tmp_path / "card")
    left = demo.cameras[0]
    cam = demo.rig.camera(left)
    hidden = {}

    def card(rgb, camera, k):
        u, v = truth["pixels"][k, 0, m]
        r = cam.K[0, 0] * demo.markers.markers[m].radius / cam.to_camera(truth["markers"][k, m])[2]
        edge = (0.3, 0.0, -0.3)[k % 3] * r  # the card's edge from the marker's centre
        mask = demo.mask(camera, k)
        ys, xs = np.mgrid[0 : rgb.shape[0], 0 : rgb.shape[1]]
        region = ((xs >= u + edge) & (xs <= u + r + 4) & (np.abs(ys - v) <= r + 4)
                  & ((mask == 0) | (mask == m + 1)))
        hidden[k] = float((region & (mask == m + 1)).sum() / max((mask == m + 1).sum(), 1))
        rgb[region] = CARD_RGB

    paint_frames(demo, span, card, cameras=[left])
    assert 0.25 <= min(hidden.values()) and max(hidden.values()) <= 0.8  # the card hides what it should
    plain, covered = track_demo(src), track_demo(demo)
    ks = list(span)
    # The cut view is used, not dropped: measured in both views while at least a third of the
    # marker shows (MIN_ARC_DEG of outline and more).
    third = [k for k in ks if hidden[k] <= 0.65]
    assert len(third) >= 12
    assert (covered.status[third, m] == MEASURED_BOTH).mean() >= 0.8, covered.status[ks, m]
    err_plain = np.linalg.norm(plain.position[ks, m] - truth["markers"][ks, m], axis=1)
    diff = covered.position[ks, m] - truth["markers"][ks, m]
    err_card = np.linalg.norm(diff, axis=1)
    both = covered.status[ks, m] == MEASURED_BOTH
    # Measured in both views, the card changes only the left measurement, by at most the arc
    # fit's error.
    bound = err_plain + np.array([_depth_per_px(demo, truth["markers"][k, m]) for k in ks]) * FIT_ERROR_PX
    assert np.all(err_card[both] <= bound[both]), (1e3 * err_card, 1e3 * bound)
    # Where the arc was too short to use, the depth rests on the prediction: the error must lie
    # within the tracker's own covariance (χ² with 3 dof at 99.9 %: 16.3).
    for d, P in zip(diff[~both], covered.covariance[ks, m][~both]):
        assert d @ np.linalg.solve(P, d) <= 16.3, (d, np.sqrt(np.diag(P)))


@pytest.fixture(scope="module")
def narrow(tmp_path_factory):
    """A 160x120 pick_place demo at 10 Hz through a 14 deg lens: f ≈ 490 px, as the default
    640x480 rig, but the hand leaves the views for a good part of the demo. Tracked through
    ``prvd track --video``."""
    root = tmp_path_factory.mktemp("narrow")
    rig = StereoRigSpec(width=160, height=120, fovy_deg=14.0)
    demo = DemoReader(generate_demo("pick_place", 2, root / "demo", rig=rig, fps=10.0))
    assert main(["track", str(demo.path), "--video", str(root / "overlay.mp4"), "-q"]) == 0
    return demo, Tracks.load(demo.path / "tracks.npz"), root / "overlay.mp4"


def test_marker_out_of_view_is_never_measured(narrow):
    demo, tracks, _ = narrow
    truth = demo.truth()
    visible = truth["visible"][:, :2]  # (F, 2, M)
    assert (~visible.any(axis=1)).sum() > 20  # markers do leave both views
    outside_both = ~visible.any(axis=1)
    assert not np.any(tracks.status[outside_both] <= MEASURED_ONE)
    assert not np.any((tracks.status == MEASURED_BOTH) & ~visible.all(axis=1))
    # And what the views show is measured: most frames showing at least half a marker in both.
    half = (truth["visible_fraction"][:, :2] >= 0.5).all(axis=1)
    assert (tracks.status[half] == MEASURED_BOTH).mean() > 0.9
    # Learning says which frames it could not use: those where a grip marker or the wrist is lost.
    unusable = _unusable_frames([demo.path], "vision", demo.path)[demo.path.name]
    grip = [demo.markers.index(n) for n in ("thumb", "index", "wrist")]
    lost = (tracks.status[:, grip] == 3).any(axis=1)
    assert unusable["unusable"] == lost.sum() > 0
    assert unusable["runs"][0][0] == int(np.flatnonzero(lost)[0])


def test_overlay_video_has_every_frame_and_draws_the_windows(narrow, tmp_path):
    demo, tracks, video = narrow
    cap = cv2.VideoCapture(str(video))
    frames = []
    while True:
        ok, bgr = cap.read()
        if not ok:
            break
        frames.append(bgr[:, :, ::-1])
    cap.release()
    assert len(frames) == demo.n_frames
    assert frames[0].shape[:2] == (120, 320)  # both views side by side
    # The windows of a frame, from the tracker itself; the drawn rectangle sits on their edges.
    reports = []
    track_demo(demo, on_report=lambda report, _: reports.append(report))
    checked = 0
    for report, image in zip(reports, frames):
        windows = [(views[0].window, int(report.status[m])) for m, views in enumerate(report.views)
                   if views[0].window is not None]
        for w, status in windows:
            # A top edge clear of the captions (frame number at the top, legend at the bottom)
            # and of every other window's horizontal edges.
            others = [o for o, _ in windows if o != w]
            clear = all(abs(o.y0 - w.y0) > 4 and abs(o.y1 - 1 - w.y0) > 4 for o in others
                        if o.x0 < w.x1 and w.x0 < o.x1)
            if not clear or w.y0 < 24 or w.y0 > 96 or w.x1 - w.x0 < 12:
                continue
            # How far the edge's pixels move from the background (3 px inside) towards the
            # status colour, against the lines 2 px above and below: mp4v smears a 1 px line.
            colour = np.array(STATUS_RGB[status], float)
            cols = slice(w.x0 + 3, w.x1 - 3)
            bg = image[w.y0 + 3, cols].astype(float)
            towards = colour - bg

            t = {}
            for dy in (-2, 0, 2):
                line = image[w.y0 + dy, cols].astype(float)
                t[dy] = float(np.median(np.sum((line - bg) * towards, axis=1) / np.sum(towards**2, axis=1)))
            assert t[0] > 0.4, (report.index, w, t)
            assert t[0] > t[-2] + 0.2 and t[0] > t[2] + 0.2, (report.index, w, t)
            checked += 1
    assert checked > 10


def test_same_coloured_ball_away_from_the_hand_is_never_taken(demo_set, tmp_path):
    """A disc of the thumb's own rendered colour and size sits on the table 12 cm from the
    hand's start, in both views (a stereo-consistent 3-D distractor), while the thumb is hidden
    for 15 frames so that it is lost and searched for in the whole frame."""
    src = DemoReader(demo_set[1])
    m = src.markers.index("thumb")
    truth = src.truth()
    demo = copy_demo(src.path, tmp_path / "ball")
    colour = rendered_colour(demo, m)
    spot = truth["markers"][0, m] * np.array([1.0, 1.0, 0.0]) + np.array([0.12, 0.0, 0.012])
    gap = range(30, 45)

    def paint(rgb, camera, k):
        paint_disc(demo, rgb, camera, spot, 0.01, colour)
        if k in gap:
            hide = cv2.dilate((demo.mask(camera, k) == m + 1).astype(np.uint8), np.ones((5, 5), np.uint8))
            rgb[hide.astype(bool)] = GLOVE_RGB

    paint_frames(demo, range(demo.n_frames), paint)
    tracks = track_demo(demo)
    measured = tracks.status[:, m] <= MEASURED_ONE
    assert not measured[list(gap)].any()
    err = np.linalg.norm(tracks.position[measured, m] - truth["markers"][measured, m], axis=1)
    # 12 cm away: any frame taken from the ball would be 100+ mm off; the thumb's own frames
    # are within the 640x480 rig's depth floor (tests/test_tracking.py's oracle bound).
    assert err.max() < 0.01, err.max()
    # The ball is a rival at the first frame, so the thumb is left out of the start and found
    # once it has moved with the hand (COMOTION_TRAVEL); then again after the gap.
    moved = hand_moved(truth, src.markers, COMOTION_TRAVEL)
    seen = np.ones(len(measured), bool)
    seen[: moved + 5] = False
    seen[gap.start : gap.stop + 5] = False
    assert moved > 0 and measured[seen].mean() > 0.95


def test_unknown_marker_colour_is_refused(demo_set, tmp_path, capsys):
    demo = copy_demo(demo_set[2], tmp_path / "purple")
    doc = json.loads((demo.path / "markers.json").read_text())
    doc["markers"][0]["rgb"] = [128, 0, 128]  # no marker on the glove is purple
    (demo.path / "markers.json").write_text(json.dumps(doc))
    assert main(["track", str(demo.path), "-q"]) == 2
    err = capsys.readouterr().err
    assert "marker 'thumb' has rgb [128, 0, 128]" in err and "markers.json" in err
    assert not (demo.path / "tracks.npz").exists() and not (demo.path / "tracks.csv").exists()
