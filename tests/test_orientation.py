"""The learned orientation follows the demonstrated hand, not its fingers: against the truth
palm pose at aligned moments, with the glove's constant offset removed."""

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from prvd.demo import DemoReader
from prvd.errors import PrvdError
from prvd.learn.effector import chordal_mean, effector_from_markers
from prvd.learn.pipeline import learn, orientation_error
from prvd.pipeline import learn_to_folder, load_effectors
from prvd.sim import StereoRigSpec, generate_demos

TARGET_DEG = 2.0  # issue 9: RMS error of the learned orientation on the clean default set


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    """Three pick_place demos at 30 Hz; tiny images, since learning from truth needs none."""
    out = tmp_path_factory.mktemp("orientation") / "set"
    paths = generate_demos("pick_place", demos=3, seed=11, out=out, rig=StereoRigSpec(width=64, height=48),
                           progress=False)
    return paths, [DemoReader(p).truth() for p in paths]


def _hand(truths):
    return [(t["time"], t["wrist"][:, 3:]) for t in truths]


def _palm(truth):
    R = Rotation.from_quat(np.roll(truth["wrist"][:, 3:], -1, axis=1))
    names = list(truth["marker_names"])
    return lambda n: R.inv().apply(truth["markers"][:, names.index(n)] - truth["wrist"][:, :3])


def _first_order_error_deg(truths) -> float:
    """RMS angle [deg] by which the wrist–TCP–ring frame turns in the hand, to first order.

    In the palm's frame the wrist marker is fixed, while the TCP and the ring marker drift by
    δ about their mean places as the fingers move. The x axis (wrist → TCP, lever L_x) tilts
    by δ_tcp across it over L_x; the y axis (ring → TCP across x, lever L_y) rolls about x by
    the out-of-plane part of δ_tcp − δ_ring over L_y.
    """
    sq = []
    for t in truths:
        m = _palm(t)
        tcp, ring, wrist = 0.5 * (m("thumb") + m("index")), m("ring"), m("wrist")
        x = tcp.mean(axis=0) - wrist.mean(axis=0)
        lx = np.linalg.norm(x)
        x /= lx
        y = tcp.mean(axis=0) - ring.mean(axis=0)
        y -= (y @ x) * x
        ly = np.linalg.norm(y)
        y /= ly
        z = np.cross(x, y)
        d_tcp, d_ring = tcp - tcp.mean(axis=0), ring - ring.mean(axis=0)
        sq.append(((d_tcp @ y) ** 2 + (d_tcp @ z) ** 2) / lx**2 + ((d_tcp - d_ring) @ z) ** 2 / ly**2)
    return float(np.degrees(np.sqrt(np.mean(np.concatenate(sq)))))


def test_learned_orientation_follows_the_hand(demos, tmp_path):
    paths, truths = demos
    _, learned = learn_to_folder(paths[0].parent, tmp_path / "learn")
    error = orientation_error(learned, _hand(truths))
    assert error.demos == 3 and error.samples == learned.alignment.n_samples
    report = json.loads((tmp_path / "learn" / "learn.json").read_text())
    assert report["orientation_against_truth"] == pytest.approx(error.to_json())
    # What smoothing changes: the learned path against the demonstrations' own marker frames.
    smoothing = orientation_error(learned, [(e.time, e.quat) for e in learned.demos])
    # The remaining error is the glove's geometry, the drift of the TCP and the ring marker in
    # the hand over their lever arms, give or take what smoothing changes (Minkowski).
    predicted = _first_order_error_deg(truths)
    assert abs(error.rms_deg - predicted) <= smoothing.rms_deg, (error, predicted, smoothing)
    assert error.rms_deg <= TARGET_DEG, error


def test_three_markers_turn_with_the_fingers(demos):
    """Without the ring marker the frame is the pinch's (thumb → index), which turns in the
    hand as the pinch opens and closes: it misses the target, so the test above can fail."""
    paths, truths = demos
    effectors = []
    for t in truths:
        keep = [list(t["marker_names"]).index(n) for n in ("thumb", "index", "wrist")]
        e = effector_from_markers(t["time"], t["markers"][:, keep], ["thumb", "index", "wrist"])
        effectors.append(e)
    error = orientation_error(learn(effectors), _hand(truths))
    assert error.rms_deg > 2 * TARGET_DEG, error


def test_frame_keeps_the_closing_direction_of_the_closed_pinch(demos):
    """The program's y is the thumb → index direction where the pinch is closed (29 mm apart at
    rest to 35 mm on the block, so that direction barely turns): there the two agree within the
    target on average. With the hand wide open they do not: the frame does not turn with the
    fingers."""
    _, truths = demos
    for t in truths:
        names = list(t["marker_names"])
        e = effector_from_markers(t["time"], t["markers"], names)
        thumb, index = (t["markers"][:, names.index(n)] for n in ("thumb", "index"))
        distance = np.linalg.norm(index - thumb, axis=1)
        y = Rotation.from_quat(np.roll(e.quat, -1, axis=1)).as_matrix()[:, :, 1]
        angle = np.degrees(np.arccos(np.clip(np.sum(y * (index - thumb), axis=1) / distance, -1, 1)))
        closed = distance <= np.median(distance)
        assert angle[closed].mean() < TARGET_DEG < angle[~closed].mean(), (angle[closed].mean(),
                                                                            angle[~closed].mean())


def test_chordal_mean_and_bad_input(demos):
    rng = np.random.default_rng(0)
    centre = Rotation.from_rotvec([0.3, -0.2, 0.5])
    # Rotations spread symmetrically about a centre average back to it.
    noise = Rotation.from_rotvec(0.05 * rng.standard_normal((50, 3)))
    spread = Rotation.concatenate([centre * noise, centre * noise.inv()])
    np.testing.assert_allclose(chordal_mean(spread.as_matrix()), centre.as_matrix(), atol=1e-12)
    paths, truths = demos
    learned = learn(*load_effectors(paths, "truth"))
    assert orientation_error(learned, [None] * len(paths)) is None  # no truth, no error
    with pytest.raises(PrvdError, match="one per demonstration"):
        orientation_error(learned, _hand(truths)[:2])
