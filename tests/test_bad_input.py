"""Bad input: clear errors that list what is valid, and nothing half-written left behind."""

import numpy as np
import pytest

from prvd.cli import main
from prvd.demo import DemoReader
from prvd.errors import OutputExistsError, UnknownNameError
from prvd.sim import StereoRigSpec, generate_demo, generate_demos
from prvd.world import TASKS

RIG = StereoRigSpec(width=64, height=48)


def test_unknown_task_lists_valid_ones(tmp_path, capsys):
    valid = ", ".join(sorted(TASKS))
    assert "pick_place" in valid and "stack" in valid
    with pytest.raises(UnknownNameError, match=valid):
        generate_demos("juggle", demos=1, out=tmp_path / "x", progress=False)
    assert main(["generate", "--task", "juggle", "--out", str(tmp_path / "y"), "-q"]) == 2
    assert valid in capsys.readouterr().err
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


def test_unknown_camera_lists_valid_ones(tmp_path):
    reader = DemoReader(generate_demo("pick_place", 0, tmp_path / "d", rig=RIG, fps=5.0))
    with pytest.raises(UnknownNameError, match="left, right"):
        next(reader.frames("centre"))


def test_non_empty_output_refused_unless_overwrite(tmp_path, capsys):
    out = tmp_path / "set"
    generate_demos("pick_place", demos=1, out=out, rig=RIG, fps=5.0, progress=False)
    before = (out / "demo_000" / "truth.npz").stat().st_mtime_ns
    with pytest.raises(OutputExistsError, match="--overwrite"):
        generate_demos("pick_place", demos=1, out=out, rig=RIG, fps=5.0, progress=False)
    assert (out / "demo_000" / "truth.npz").stat().st_mtime_ns == before
    paths = generate_demos("pick_place", demos=1, seed=1, out=out, rig=RIG, fps=5.0,
                           overwrite=True, progress=False)
    assert DemoReader(paths[0]).meta["seed"] == 1000
    (out / "notes.txt").write_text("mine")
    with pytest.raises(OutputExistsError, match="notes.txt"):
        generate_demos("pick_place", demos=1, out=out, rig=RIG, fps=5.0, overwrite=True,
                       progress=False)
    assert (out / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize("exc", [RuntimeError, KeyboardInterrupt])
def test_interruption_leaves_no_half_written_demo(tmp_path, exc):
    def fail(k, n):
        if k == 3:
            raise exc("stop")

    with pytest.raises(exc):
        generate_demo("pick_place", 0, tmp_path / "d", rig=RIG, fps=5.0, on_frame=fail)
    assert list(tmp_path.iterdir()) == []


def test_mp4_views_stream_with_every_frame(tmp_path):
    reader = DemoReader(generate_demo("pick_place", 0, tmp_path / "d", rig=RIG, fps=5.0,
                                      video="mp4"))
    assert (tmp_path / "d" / "left.mp4").is_file() and not (tmp_path / "d" / "left").exists()
    frames = list(reader.frames("right"))
    assert len(frames) == reader.n_frames
    assert frames[0].shape == (RIG.height, RIG.width, 3) and np.mean(frames[0]) > 20


# --- Contract files (prvd/schemas/): each bad file exits 2 naming the file and the field,
# and leaves no output behind.

def _demo_copy(source, tmp_path):
    import shutil

    d = tmp_path / "demo"
    shutil.copytree(source, d)
    return d


@pytest.fixture(scope="module")
def small_demo(tmp_path_factory):
    """One pick_place demo at 64x48 and 5 Hz, and a tracks.npz made from its truth."""
    from prvd.tracks import Tracks

    d = generate_demo("pick_place", 0, tmp_path_factory.mktemp("contract") / "d", rig=RIG, fps=5.0)
    truth = DemoReader(d).truth()
    F, M = truth["markers"].shape[:2]
    Tracks(time=truth["time"], marker_names=truth["marker_names"], position=truth["markers"],
           status=np.zeros((F, M), np.uint8),
           covariance=np.broadcast_to(1e-6 * np.eye(3), (F, M, 3, 3)).copy()).save(d / "tracks.npz",
            csv=False)
    return d


def _json_edit(edit):
    """A mutation of a JSON file: ``edit(doc)`` changes the document in place or returns a new one."""
    import json

    def apply(path):
        doc = json.loads(path.read_text())
        new = edit(doc)
        path.write_text(json.dumps(doc if new is None else new))
    return apply


def _bytes_edit(edit):
    return lambda path: path.write_bytes(edit(path.read_bytes()))


def _set(*keys_value):
    """Sets the field at ``keys`` to ``value``."""
    *keys, value = keys_value

    def edit(doc):
        target = doc
        for k in keys[:-1]:
            target = target[k]
        target[keys[-1]] = value
    return _json_edit(edit)


def _delete(*keys):
    """Removes the field (or list entry) at ``keys``."""
    def edit(doc):
        target = doc
        for k in keys[:-1]:
            target = target[k]
        del target[keys[-1]]
    return _json_edit(edit)


@_json_edit
def _same_place(doc):
    doc["cameras"][1] = dict(doc["cameras"][0], name="right")


@_json_edit
def _not_rotation(doc):
    doc["cameras"][0]["R"] = [[0.5 * v for v in row] for row in doc["cameras"][0]["R"]]


NOT_UTF8 = _bytes_edit(lambda b: b.replace(b'"format"', b'"form\xe9t"', 1))
NAN = _bytes_edit(lambda b: b.replace(b"5.0", b"NaN", 1).replace(b"0.0,", b"NaN,", 1))

# (case, file, mutation, expected after "<file>: ")
JSON_CASES = [
    ("rig-cameras-ints", "rig.json", _set("cameras", [1, 2]), r"cameras\[0\]: 1 is not an object; expected"),
    ("rig-camera-null", "rig.json", _set("cameras", 1, None), r"cameras\[1\]: null is not an object"),
    ("rig-cameras-object", "rig.json", _set("cameras", {"left": 1}), r"cameras: .* is not a list"),
    ("rig-one-camera", "rig.json", _delete("cameras", 1),
     r"cameras: has 1 entries, at least 2 needed"),
    ("rig-focal-1e-9", "rig.json", _set("cameras", 0, "K", 0, 0, 1e-9),
     r"cameras\[0\]\.K\[0\]\[0\]: 1e-09 is below 1; expected a focal length"),
    ("rig-fx-1e300", "rig.json", _set("cameras", 1, "K", 0, 0, 1e300),
     r"cameras\[1\]\.K\[0\]\[0\]: 1e\+300 is above 1000000"),
    ("rig-cy-1e300", "rig.json", _set("cameras", 0, "K", 1, 2, -1e300),
     r"cameras\[0\]\.K\[1\]\[2\]: -1e\+300 is below -1000000"),
    ("rig-dist-1e300", "rig.json", _set("cameras", 0, "dist", 4, 1e300),
     r"cameras\[0\]\.dist\[4\]: 1e\+300 is above 10000; expected a coefficient within 1e4"),
    ("rig-fy-negative", "rig.json", _set("cameras", 1, "K", 1, 1, -500.0),
     r"cameras\[1\]\.K\[1\]\[1\]: -500.0 is below 1"),
    ("rig-same-place", "rig.json", _same_place, r"cameras: the stereo pair 'left' and 'right' .* 0 mm apart"),
    ("rig-width-320.9", "rig.json", _set("cameras", 0, "width", 320.9),
     r"cameras\[0\]\.width: 320.9 is not an integer"),
    ("rig-width-string", "rig.json", _set("cameras", 0, "width", "64"),
     r"cameras\[0\]\.width: \"64\" is not an integer"),
    ("rig-height-0", "rig.json", _set("cameras", 1, "height", 0), r"cameras\[1\]\.height: 0 is below 1"),
    ("rig-K-last-row", "rig.json", _set("cameras", 0, "K", 2, [0.0, 0.001, 1.0]),
     r"cameras\[0\]\.K\[2\]: \[0.0, 0.001, 1.0\] is not \[0, 0, 1\]"),
    ("rig-K-2x3", "rig.json", _delete("cameras", 0, "K", 2),
     r"cameras\[0\]\.K: has 2 entries, at least 3 needed"),
    ("rig-dist-4", "rig.json", _set("cameras", 0, "dist", [0.0, 0.0, 0.0, 0.0]),
     r"cameras\[0\]\.dist: has 4 entries"),
    ("rig-R-scaled", "rig.json", _not_rotation, r"cameras\[0\]: .*R is not a rotation matrix"),
    ("rig-t-string", "rig.json", _set("cameras", 1, "t", 2, "x"),
     r"cameras\[1\]\.t\[2\]: \"x\" is not a number"),
    ("rig-no-dist", "rig.json", _delete("cameras", 0, "dist"), r"cameras\[0\]: lacks 'dist'"),
    ("rig-format", "rig.json", _set("format", "prvd-rig/2"), r"format: \"prvd-rig/2\" is not \"prvd-rig/1\""),
    ("rig-list", "rig.json", _json_edit(lambda d: [d]), r"top level: .* is not an object"),
    ("rig-not-utf8", "rig.json", NOT_UTF8, r"byte \d+ \(0xe9\) is not UTF-8"),
    ("rig-nan", "rig.json", NAN, r"not valid JSON \(NaN is not JSON"),
    ("rig-1e999", "rig.json", _bytes_edit(lambda b: b.replace(b"0.0,", b"1e999,", 1)),
     r"not valid JSON \(the number 1e999 overflows"),
    ("rig-truncated", "rig.json", _bytes_edit(lambda b: b[: len(b) // 2]), r"not valid JSON"),
    ("meta-list", "meta.json", _json_edit(lambda d: [d]), r"top level: \[.* is not an object"),
    ("meta-string", "meta.json", _json_edit(lambda d: "prvd-demo/1"),
     r"top level: \"prvd-demo/1\" is not an object"),
    ("meta-cameras-2", "meta.json", _set("cameras", 2), r"cameras: 2 is not a list"),
    ("meta-cameras-one", "meta.json", _set("cameras", ["left"]), r"cameras: has 1 entries, at least 2"),
    ("meta-cameras-unknown", "meta.json", _set("cameras", ["left", "centre"]),
     r"cameras\[1\]: 'centre' is not a camera of rig.json; expected one of left, right"),
    ("meta-frames-string", "meta.json", _set("frames", "33"), r"frames: \"33\" is not an integer"),
    ("meta-frames-null", "meta.json", _set("frames", None), r"frames: null is not an integer"),
    ("meta-frames-missing", "meta.json", _delete("frames"), r"top level: lacks 'frames'"),
    ("meta-frames-0", "meta.json", _set("frames", 0), r"frames: 0 is below 1"),
    ("meta-frames-2.5", "meta.json", _set("frames", 2.5), r"frames: 2.5 is not an integer"),
    ("meta-fps-string", "meta.json", _set("fps", "30"), r"fps: \"30\" is not a number"),
    ("meta-fps-null", "meta.json", _set("fps", None), r"fps: null is not a number"),
    ("meta-fps-missing", "meta.json", _delete("fps"), r"top level: lacks 'fps'"),
    ("meta-fps-0", "meta.json", _set("fps", 0),
     r"fps: 0 is below 1; expected the frame rate in \[Hz\], 1 to 10000"),
    ("meta-fps--30", "meta.json", _set("fps", -30), r"fps: -30 is below 1"),
    ("meta-fps-1e-300", "meta.json", _set("fps", 1e-300), r"fps: 1e-300 is below 1"),
    ("meta-fps-true", "meta.json", _set("fps", True), r"fps: true is not a number"),
    ("meta-fps-1e6", "meta.json", _set("fps", 1e6), r"fps: 1000000.0 is above 10000"),
    ("meta-format", "meta.json", _set("format", "prvd-demo/0"),
     r"format: \"prvd-demo/0\" is not \"prvd-demo/1\""),
    ("meta-not-utf8", "meta.json", NOT_UTF8, r"byte \d+ \(0xe9\) is not UTF-8"),
    ("meta-nan", "meta.json", NAN, r"not valid JSON \(NaN is not JSON"),
    ("markers-5", "markers.json", _set("markers", 5), r"markers: 5 is not a list"),
    ("markers-empty", "markers.json", _set("markers", []), r"markers: has 0 entries, at least 1"),
    ("markers-entry-string", "markers.json", _set("markers", 0, "thumb"),
     r"markers\[0\]: \"thumb\" is not an object"),
    ("markers-rgb-300", "markers.json", _set("markers", 2, "rgb", [10, 20, 300]),
     r"markers\[2\]\.rgb\[2\]: 300 is above 255"),
    ("markers-rgb-two", "markers.json", _set("markers", 1, "rgb", [10, 20]),
     r"markers\[1\]\.rgb: has 2 entries"),
    ("markers-radius-negative", "markers.json", _set("markers", 0, "radius", -0.01),
     r"markers\[0\]\.radius: -0.01 is not above 0"),
    ("markers-no-name", "markers.json", _delete("markers", 3, "name"), r"markers\[3\]: lacks 'name'"),
    ("markers-same-names", "markers.json", _set("markers", 1, "name", "thumb"),
     r"markers: names must be unique"),
    ("markers-grip-unknown", "markers.json", _set("grip", "markers", ["thumb", "pinky"]),
     r"grip\.markers: must be two distinct markers of"),
    ("markers-grip-standoff", "markers.json", _set("grip", "standoff", "4 cm"),
     r"grip\.standoff: \"4 cm\" is not a number"),
    ("markers-not-utf8", "markers.json", NOT_UTF8, r"byte \d+ \(0xe9\) is not UTF-8"),
    ("meta-key-twice", "meta.json", _bytes_edit(lambda b: b.replace(b"{", b'{"fps": 30.0, ', 1)),
     r"not valid JSON \(the key \"fps\" appears twice in one object"),
    ("rig-bom", "rig.json", _bytes_edit(lambda b: b"\xef\xbb\xbf" + b),
     r"not valid JSON \(Unexpected UTF-8 BOM"),
    ("markers-empty-file", "markers.json", _bytes_edit(lambda b: b""), r"not valid JSON \(Expecting value"),
    ("markers-deep", "markers.json", _bytes_edit(lambda b: b"[" * 100_000),
     r"not valid JSON \(maximum recursion"),
    ("rig-a-folder", "rig.json", lambda p: (p.unlink(), p.mkdir()), r"is a folder; a prvd-rig/1 rig.json"),
    ("markers-a-folder", "markers.json", lambda p: (p.unlink(), p.mkdir()), r"is a folder; a prvd-markers/1"),
    ("meta-layout-1e300", "meta.json", _set("layout", "objects", 0, "pos", [1e300, 0.0, 0.0]),
     r"layout\.objects\[0\]\.pos\[0\]: 1e\+300 is above 1000"),
]


@pytest.mark.parametrize("case, name, mutate, expected", JSON_CASES, ids=[c[0] for c in JSON_CASES])
def test_bad_contract_json_exits_2_naming_file_and_field(small_demo, tmp_path, capsys, case, name, mutate,
                                                         expected):
    import re

    d = _demo_copy(small_demo, tmp_path)
    (d / "tracks.npz").unlink()
    mutate(d / name)
    out = tmp_path / "out" / "tracks.npz"
    assert main(["track", str(d), "--out", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert re.match(rf"prvd track: error: {re.escape(str(d / name))}: {expected}", err), err
    assert "Traceback" not in err
    assert not (tmp_path / "out").exists() and not (d / "tracks.npz").exists()


def test_meta_frames_must_match_the_views(small_demo, tmp_path, capsys):
    import json
    import re

    d = _demo_copy(small_demo, tmp_path)
    (d / "tracks.npz").unlink()
    (d / "truth.npz").unlink()  # else its frame count, checked first, disagrees with meta.json
    held = len(list((d / "left").glob("*.png")))
    meta = json.loads((d / "meta.json").read_text())
    meta["frames"] = held + 17
    (d / "meta.json").write_text(json.dumps(meta))
    out = tmp_path / "out" / "tracks.npz"
    assert main(["track", str(d), "--out", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    where = re.escape(str(d / "meta.json"))
    assert re.match(rf"prvd track: error: {where}: frames: {held + 17}, but the view left/ holds {held} PNG "
                    "frames", err), err
    assert not (tmp_path / "out").exists()


def _npz_bytes(arrays):
    import io

    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def _npz_edit(edit):
    def apply(path):
        with np.load(path) as npz:
            arrays = {k: npz[k] for k in npz.files}
        path.write_bytes(_npz_bytes(edit(arrays)))
    return apply


def _without(key):
    return _npz_edit(lambda a: {k: v for k, v in a.items() if k != key})


def _array(key, value):
    return _npz_edit(lambda a: dict(a, **{key: value(a[key])}))


_PER_FRAME = ("time", "position", "status", "covariance")  # tracks.npz's arrays with a frame axis


def _position_at(value, status=None):
    def edit(a):
        p = a["position"].copy()
        p[3, 1, 2] = value
        s = a["status"].copy()
        if status is not None:
            s[3, 1] = status
        return dict(a, position=p, status=s)
    return _npz_edit(edit)


GARBAGE = _bytes_edit(lambda b: b"\x93NUMPY not really" + bytes(range(256)))
TRUNCATED = _bytes_edit(lambda b: b[: len(b) // 2])
# (case, file, mutation, expected after "<file>: ")
NPZ_CASES = [
    ("truth-garbage", "truth.npz", GARBAGE, r"not a readable npz file"),
    ("truth-truncated", "truth.npz", TRUNCATED, r"not a readable npz file, corrupt or truncated"),
    ("truth-empty", "truth.npz", _bytes_edit(lambda b: b""), r"not a readable npz file"),
    ("truth-no-wrist", "truth.npz", _without("wrist"), r"lacks the arrays wrist"),
    ("truth-no-time", "truth.npz", _without("time"), r"lacks the arrays time"),
    ("truth-markers-2d", "truth.npz", _array("markers", lambda v: v[..., :2]),
     r"markers: has shape \(\d+, 5, 2\), expected \(F, M, 3\): axis 2 holds 2, expected 3"),
    ("truth-frames", "truth.npz", _array("time", lambda v: v[:-1]), r"time: has shape .* expected F = \d+"),
    ("truth-marker-count", "truth.npz", _array("marker_names", lambda v: v[:4]),
     r"marker_names: .* axis 0 holds 4, expected M = 5"),
    ("truth-string-markers", "truth.npz", _array("markers", lambda v: v.astype(str)),
     r"markers: holds <U\d+ values"),
    ("truth-nan-time", "truth.npz", _array("time", lambda v: np.where(np.arange(len(v)) == 2, np.nan, v)),
     r"time\[2\]: nan is not a finite time"),
    ("truth-time-backwards", "truth.npz", _array("time", lambda v: v[::-1].copy()),
     r"time\[1\]: [\d.]+ s follows [\d.]+ s; expected strictly increasing"),
    ("truth-markers-1e300", "truth.npz", _array("markers", lambda v: np.full_like(v, 1e300)),
     r"markers\[0, 0\]: \[1e\+300, 1e\+300, 1e\+300\]; expected finite coordinates in \[m\] within 1000 m"),
    ("truth-wrist-zero-quaternion", "truth.npz",
     _array("wrist", lambda v: np.hstack([v[:, :3], np.zeros_like(v[:, 3:])])),
     r"wrist\[0\]: quaternion \[0.0, 0.0, 0.0, 0.0\] has norm 0; expected a unit quaternion"),
    ("truth-phase-99", "truth.npz", _array("phase", lambda v: v + 99),
     r"phase\[0\]: 99 is not an index of phase_names; expected 0 to 9"),
    ("truth-names", "truth.npz", _array("marker_names", lambda v: v[::-1].copy()),
     r"marker_names: \['wrist', .*\]; expected the markers of markers.json in its order"),
    ("truth-aperture-nan", "truth.npz", _array("aperture", lambda v: v * np.nan), r"aperture: holds NaN"),
    ("tracks-garbage", "tracks.npz", GARBAGE, r"not a readable npz file"),
    ("tracks-truncated", "tracks.npz", TRUNCATED, r"not a readable npz file, corrupt or truncated"),
    ("tracks-no-status", "tracks.npz", _without("status"), r"lacks the arrays status"),
    ("tracks-time-repeats", "tracks.npz", _array("time", lambda v: np.where(np.arange(len(v)) == 4, v[3], v)),
     r"time\[4\]: [\d.]+ s follows [\d.]+ s; expected strictly increasing"),
    ("tracks-position-1e300", "tracks.npz", _position_at(1e300),
     r"position\[3, 1\]: \[.*1e\+300\] with status 0; expected finite coordinates within 1000 m"),
    ("tracks-position-inf", "tracks.npz", _position_at(np.inf), r"position\[3, 1\]: .* expected finite"),
    ("tracks-position-nan-measured", "tracks.npz", _position_at(np.nan, status=0),
     r"position\[3, 1\]: .*NaN only with status 3"),
    ("tracks-position-2", "tracks.npz", _array("position", lambda v: v[..., :2]),
     r"position: has shape \(\d+, 5, 2\), expected \(F, M, 3\): axis 2 holds 2, expected 3"),
    ("tracks-status-7", "tracks.npz", _array("status", lambda v: np.where(np.arange(v.shape[1]) == 2, 7, v)),
     r"status\[0, 2\]: 7 is not a status code; expected 0 \(both views\), 1 \(one view\), "
     r"2 \(predicted\) or 3"),
    ("tracks-status-float", "tracks.npz", _array("status", lambda v: v.astype(float)),
     r"status: holds float64 values, expected integers"),
    ("tracks-covariance-shape", "tracks.npz", _array("covariance", lambda v: v[..., :2]),
     r"covariance: has shape .* expected \(F, M, 3, 3\)"),
    ("tracks-frames-disagree", "tracks.npz", _array("time", lambda v: v[:-2]),
     r"position: has shape .* expected F = \d+"),
    ("tracks-one-frame", "tracks.npz", _npz_edit(lambda a: dict(a, **{k: a[k][:1] for k in _PER_FRAME})),
     r"time: holds 1 frames; expected the demo's \d+ \(meta.json's frames\)"),
    ("tracks-zero-frames", "tracks.npz", _npz_edit(lambda a: dict(a, **{k: a[k][:0] for k in _PER_FRAME})),
     r"time: holds 0 frames; expected the demo's \d+"),
    ("tracks-other-markers", "tracks.npz", _array("marker_names", lambda v: v[::-1].copy()),
     r"marker_names: wrist, ring, middle, index, thumb; expected the demo's markers.json names in its "
     r"order, thumb, index, middle, ring, wrist"),
    ("tracks-zero-markers", "tracks.npz",
     _npz_edit(lambda a: dict(time=a["time"], marker_names=a["marker_names"][:0],
                              **{k: a[k][:, :0] for k in _PER_FRAME if k != "time"})),
     r"marker_names: ; expected the demo's markers.json names"),
    ("tracks-time-in-ms", "tracks.npz", _array("time", lambda v: np.round(1000 * v).astype(int)),
     r"time\[1\]: 200 s; expected 0.2 s, frame 1 at the demo's 5 Hz \(meta.json's fps\) within half a frame"),
    ("tracks-object-array", "tracks.npz", _array("time", lambda v: v.astype(object)),
     r"not a readable npz file"),  # a pickled array: allow_pickle stays off
]


@pytest.mark.parametrize("case, name, mutate, expected", NPZ_CASES, ids=[c[0] for c in NPZ_CASES])
def test_bad_npz_exits_2_naming_file_and_array(small_demo, tmp_path, capsys, case, name, mutate, expected):
    import re

    d = _demo_copy(small_demo, tmp_path)
    mutate(d / name)
    out = tmp_path / "learned"
    tracks = "vision" if name == "tracks.npz" else "truth"
    assert main(["learn", str(d), "--tracks", tracks, "--out", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert re.match(rf"prvd learn: error: {re.escape(str(d / name))}: {expected}", err), err
    assert "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["demo"]  # no output, no partial folder


def test_the_unmutated_demo_learns(small_demo, tmp_path):
    """The control of the two tests above: the same demo, untouched, learns with exit 0 from its
    tracks.npz (and reads its truth.npz for the orientation error)."""
    d = _demo_copy(small_demo, tmp_path)
    assert main(["learn", str(d), "--tracks", "vision", "--out", str(tmp_path / "learned"), "-q"]) == 0
    assert (tmp_path / "learned" / "learn.json").is_file()


def test_a_corrupt_truth_is_refused_before_tracking(small_demo, tmp_path, capsys):
    d = _demo_copy(small_demo, tmp_path)
    (d / "tracks.npz").unlink()
    TRUNCATED(d / "truth.npz")
    assert main(["track", str(d), "-q"]) == 2
    assert f"{d / 'truth.npz'}: not a readable npz file" in capsys.readouterr().err
    assert not (d / "tracks.npz").exists() and not (d / "tracks.csv").exists()


def test_no_json_output_holds_nan_or_infinity(tmp_path):
    from dataclasses import replace

    from prvd.errors import ContractError
    from prvd.robot.execute import ExecutionReport
    from prvd.schema import dumps, write_json

    with pytest.raises(ContractError, match=r"^x.json: program\.max_deviation_mm: nan cannot be written"):
        dumps({"demos": ["a"], "program": {"tolerance_m": 0.003, "max_deviation_mm": float("nan")}}, "x.json")
    with pytest.raises(ContractError, match=r"y.json: a\[1\]\.b: inf cannot be written"):
        write_json(tmp_path / "y.json", {"a": [0, {"b": float("inf")}]}, None)
    assert not (tmp_path / "y.json").exists()
    report = ExecutionReport("ur5e", "pick_place", "p.prvd", True, 1.0, 0.5, 1.0, None, None, 0.05, 0.1, [],
                             20.0, 0, 0, 0.0, 3.0, 0.05, {}, 1.0, 5.0)
    report.save(tmp_path / "report.json")  # the schema takes a finite report
    bad = replace(report, tcp_rms_error_mm=float("nan"))
    with pytest.raises(ContractError, match=r"report.json: tcp_rms_error_mm: nan cannot be written"):
        bad.save(tmp_path / ".partial", where=tmp_path / "report.json")
    assert not (tmp_path / ".partial").exists()
    with pytest.raises(ContractError, match=r"r2.json: success: \"yes\" is not true or false"):
        replace(report, success="yes").save(tmp_path / "r2.json")


def test_cameras_at_one_place_triangulate_to_nan_not_an_error():
    """Rays from one optical centre coincide and fix no depth: the point is NaN (no LinAlgError);
    a pair 12 cm apart recovers it from exact pixels to rounding error."""
    from prvd.rig import Camera, intrinsics_from_fovy, look_at_rotation
    from prvd.vision.triangulation import triangulate_many

    def camera(name, eye):
        R = look_at_rotation(eye, [0.0, 0.0, 0.0])
        K = intrinsics_from_fovy(48.0, 160, 120)
        return Camera(name, 160, 120, K, np.zeros(5), R, -R @ np.array(eye))

    points = np.array([[0.0, 0.0, 0.05], [0.1, -0.05, 0.1], [-0.1, 0.08, 0.0]])
    left, twin = camera("l", (-0.06, -0.5, 0.8)), camera("t", (-0.06, -0.5, 0.8))
    right = camera("r", (0.06, -0.5, 0.8))
    same = triangulate_many([left, twin], np.stack([left.project(points), twin.project(points)], axis=1))
    assert np.all(np.isnan(same))
    apart = triangulate_many([left, right], np.stack([left.project(points), right.project(points)], axis=1))
    np.testing.assert_allclose(apart, points, atol=1e-9)


# --- The Python API checks what the command line checks, and writes with the usual permissions.

@pytest.mark.parametrize("kwargs, expected", [
    (dict(fps=float("nan")), r"fps = nan is not a finite number; valid: a number in \[1, 240\] Hz"),
    (dict(fps=1e6), r"fps = 1000000.0 is above 240 Hz"),
    (dict(fps="30"), r"fps = '30' is not a number"),
    (dict(rig=StereoRigSpec(width=100_000)), r"rig.width = 100000 is above 4096 px"),
    (dict(demos=0), r"demos = 0 is below 1"),
    (dict(seed=0.5), r"seed = 0.5 is not an integer"),
    (dict(out="file/set"), r"--out .*file/set: .*file is a file, not a folder"),
], ids=["fps-nan", "fps-1e6", "fps-string", "width-1e5", "demos-0", "seed-0.5", "out-under-a-file"])
def test_generate_demos_bounds_as_the_cli(tmp_path, kwargs, expected):
    from prvd.errors import PrvdError

    (tmp_path / "file").write_text("mine")
    if "out" in kwargs:
        kwargs["out"] = tmp_path / kwargs["out"]
    with pytest.raises(PrvdError, match=expected):
        generate_demos("pick_place", **{"demos": 1, "rig": RIG, "fps": 5.0, "out": tmp_path / "set",
                                        **kwargs}, progress=False)
    assert [p.name for p in tmp_path.iterdir()] == ["file"]  # no empty out folder
    assert (tmp_path / "file").read_text() == "mine"


def test_generate_demo_overwrites_only_a_demo_dir_prvd_wrote(tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("mine")
    with pytest.raises(OutputExistsError, match="is a folder prvd did not write"):
        generate_demo("pick_place", 0, mine, rig=RIG, fps=5.0, overwrite=True)
    assert [p.name for p in mine.iterdir()] == ["notes.txt"]
    (tmp_path / "link").symlink_to(mine)
    with pytest.raises(OutputExistsError, match="is a symbolic link"):
        generate_demo("pick_place", 0, tmp_path / "link", rig=RIG, fps=5.0, overwrite=True)
    assert [p.name for p in mine.iterdir()] == ["notes.txt"]


def test_atomic_outputs_get_the_usual_permissions(small_demo, tmp_path):
    """0666 less the umask, as open() gives, not mkstemp's 0600."""
    import os

    from prvd.program import parse_program
    from prvd.program.writer import save_program
    from prvd.tracks import Tracks

    umask = os.umask(0o022)
    try:
        Tracks.load(small_demo / "tracks.npz").save(tmp_path / "t.npz")
        save_program(parse_program("MOVE 0.3 0.2 0.3 180 0 0\n"), tmp_path / "p.prvd")
    finally:
        os.umask(umask)
    for name in ("t.npz", "t.csv", "p.prvd"):
        assert (tmp_path / name).stat().st_mode & 0o777 == 0o644, name


def test_learning_needs_four_frames_a_demo():
    from prvd.errors import PrvdError
    from prvd.learn.effector import EffectorTrajectory
    from prvd.learn.pipeline import MIN_FRAMES, learn

    n = MIN_FRAMES - 1
    e = EffectorTrajectory(np.arange(n) / 5.0, np.zeros((n, 3)), np.tile([1.0, 0, 0, 0], (n, 1)),
                           np.zeros(n), np.ones(n, bool))
    with pytest.raises(PrvdError, match=rf"demonstration 0: {n} frames; learning needs at least "
                                        rf"{MIN_FRAMES}"):
        learn([e])


@pytest.mark.parametrize("text, args, expected", [
    ("PROGRAM p\n" + "MOVE 0.3 0.2 0.3 180 0 0\n" * 10_001, ["check"],
     r"prvd check: error: .*p.prvd:10002: more than 10000 commands"),
    ("# only a comment\n", ["execute"], r"prvd execute: error: .*p.prvd: holds no MOVE \(0 commands\)"),
    ("PROGRAM p\nOPEN 0.05\n", ["execute"], r"holds no MOVE \(1 commands\)"),
], ids=["10001-commands", "execute-empty", "execute-no-move"])
def test_programs_refused_before_work(tmp_path, capsys, text, args, expected):
    import re

    program = tmp_path / "p.prvd"
    program.write_text(text)
    extra = ["-q"] if args[0] == "execute" else []
    assert main([*args, str(program), *extra]) == 2
    err = capsys.readouterr().err
    assert re.search(expected, err) and "Traceback" not in err, err
    assert [p.name for p in tmp_path.iterdir()] == ["p.prvd"]


@pytest.mark.parametrize("convert", ["gray", "gray-16-bit"])
def test_a_greyscale_frame_among_colour_ones_is_refused(small_demo, tmp_path, capsys, convert):
    """OpenCV would copy the grey into the three channels and the markers' colours would vanish
    from that frame without a word."""
    import cv2

    d = _demo_copy(small_demo, tmp_path)
    (d / "tracks.npz").unlink()
    frame = d / "left" / "000003.png"
    bgr = cv2.imread(str(frame))
    grey = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    cv2.imwrite(str(frame), grey if convert == "gray" else grey.astype(np.uint16) * 257)
    assert main(["track", str(d), "--out", str(tmp_path / "out" / "t.npz"), "-q"]) == 2
    err = capsys.readouterr().err
    assert f"prvd track: error: {frame}: a greyscale PNG; the views are colour (RGB) images" in err, err
    assert not (tmp_path / "out").exists()


def test_compare_clustering_refuses_a_demo_given_twice(small_demo, tmp_path, capsys):
    """Scored twice, a demo would weigh twice in the table."""
    (tmp_path / "again").symlink_to(small_demo)
    assert main(["compare-clustering", str(small_demo), str(tmp_path / "again"), "--out",
                 str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert f"is also given as {small_demo}" in err and "give each demo once" in err, err
    assert not (tmp_path / "out").exists()


def _learned_path(**change):
    """A path.npz's arrays: 20 samples at 60 Hz along x, the tool down, the gripper open."""
    n = 20
    arrays = dict(time=np.arange(n) / 60.0, position=np.column_stack([np.linspace(0.3, 0.4, n),
                                                                       np.full(n, 0.2), np.full(n, 0.3)]),
                  quat=np.tile([0.0, 1.0, 0.0, 0.0], (n, 1)), aperture=np.full(n, 0.05))
    for key, edit in change.items():
        arrays[key] = edit(arrays[key].copy())
    return arrays


def _at(k, value):
    def edit(a):
        a[k] = value
        return a
    return edit


@pytest.mark.parametrize("change, expected", [
    (dict(time=lambda v: v[:1], position=lambda v: v[:1], quat=lambda v: v[:1], aperture=lambda v: v[:1]),
     r"time: 1 samples; expected at least two samples at increasing times"),
    (dict(quat=lambda v: v * 0), r"quat\[0\]: \[0.0, 0.0, 0.0, 0.0\] has norm 0; expected unit quaternions"),
    (dict(quat=lambda v: v * 2), r"quat\[0\]: .* has norm 2; expected unit quaternions"),
    (dict(position=_at(5, [1e300, 0.0, 0.0])),
     r"position\[5\]: \[1e\+300, 0.0, 0.0\]; expected world coordinates within 1000 m"),
    (dict(aperture=_at(3, -0.01)), r"aperture\[3\]: -0.01 m; expected a gap between the gripper's pads"),
], ids=["one-sample", "zero-quaternion", "scaled-quaternion", "position-1e300", "aperture-negative"])
def test_a_bad_learned_path_is_refused_before_execution(tmp_path, capsys, change, expected):
    import re

    np.savez(tmp_path / "path.npz", **_learned_path(**change))
    (tmp_path / "p.prvd").write_text("MOVE 0.3 0.2 0.3 180 0 0\n")
    before = sorted(p.name for p in tmp_path.iterdir())
    assert main(["execute", str(tmp_path / "p.prvd"), "--path", str(tmp_path / "path.npz"), "-q"]) == 2
    err = capsys.readouterr().err
    assert re.match(rf"prvd execute: error: {re.escape(str(tmp_path / 'path.npz'))}: {expected}", err), err
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_the_unchanged_learned_path_loads():
    """The control of the test above: the same arrays, unchanged, are a learned path."""
    import tempfile
    from pathlib import Path

    from prvd.learn import LearnedPath

    with tempfile.TemporaryDirectory() as tmp:
        np.savez(Path(tmp) / "path.npz", **_learned_path())
        path = LearnedPath.load(Path(tmp) / "path.npz")
    assert path.position.shape == (20, 3) and np.allclose(np.linalg.norm(path.quat, axis=1), 1)


@pytest.mark.parametrize("argv", [["check", "{t}/p.prvd", "-q"],
                                  ["generate", "--out", "{t}/set", "--bogus", "1"],
                                  ["--bogus", "learn", "{t}/set", "--out", "{t}/x"]],
                         ids=["check-q", "generate", "before"])
def test_an_unknown_argument_is_the_subcommands_error(tmp_path, capsys, argv):
    """``prvd CMD: error: ...`` as every other error of the command, not the top parser's ``prvd: error``."""
    assert main([a.format(t=tmp_path) for a in argv]) == 2
    err = capsys.readouterr().err
    command = next(a for a in argv if not a.startswith("-"))
    assert f"prvd {command}: error: unrecognized arguments: " in err, err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("text, expected", [
    (b'{"format": "prvd-conditions/1", "lighting": {}, "lighting": {}}',
     r"the key \"lighting\" appears twice"),
    (b'{"format": "prvd-conditions/1", "camera": {"noise": NaN}}', r"NaN is not JSON"),
    (b'{"format": "prvd-conditions/1", "lighting": {"name": "caf\xe9"}}', r"byte 57 \(0xe9\) is not UTF-8"),
], ids=["key-twice", "nan", "not-utf8"])
def test_a_conditions_file_is_read_as_strictly_as_the_contract_files(tmp_path, capsys, text, expected):
    import re

    conditions = tmp_path / "c.json"
    conditions.write_bytes(text)
    assert main(["generate", "--demos", "1", "--width", "64", "--height", "48", "--conditions",
                 str(conditions), "--out", str(tmp_path / "set"), "-q"]) == 2
    err = capsys.readouterr().err
    assert re.match(rf"prvd generate: error: {re.escape(str(conditions))}: .*{expected}", err), err
    assert [p.name for p in tmp_path.iterdir()] == ["c.json"]


def test_a_one_frame_demo_is_refused_by_learning(small_demo, tmp_path, capsys):
    """A valid demo dir of one frame (meta.json, truth.npz and views agree): velocities and the
    spline of eq. 1 need more, so learning refuses it with a message, not np.gradient's IndexError."""
    import json

    d = _demo_copy(small_demo, tmp_path)
    (d / "tracks.npz").unlink()
    meta = json.loads((d / "meta.json").read_text())
    F, meta["frames"] = meta["frames"], 1
    (d / "meta.json").write_text(json.dumps(meta))
    with np.load(d / "truth.npz") as npz:
        arrays = {k: npz[k][:1] if npz[k].ndim and npz[k].shape[0] == F else npz[k] for k in npz.files}
    np.savez(d / "truth.npz", **arrays)
    for png in d.rglob("*.png"):
        if png.name != "000000.png":
            png.unlink()
    assert main(["learn", str(d), "--out", str(tmp_path / "out"), "-q"]) == 2
    err = capsys.readouterr().err
    assert f"prvd learn: error: {d}: 1 frame (truth.npz); learning needs at least 4 frames" in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["demo"]


def test_an_npz_that_would_inflate_past_the_bound_is_refused(small_demo, tmp_path, monkeypatch, capsys):
    """The sizes its zip declares are read before any array; the bound is lowered to this small
    file's size less one byte so that the test needs no gigabytes."""
    import zipfile

    import prvd.schema

    d = _demo_copy(small_demo, tmp_path)
    with zipfile.ZipFile(d / "tracks.npz") as archive:
        inflated = sum(i.file_size for i in archive.infolist())
    monkeypatch.setattr(prvd.schema, "MAX_NPZ_BYTES", inflated - 1)
    assert main(["learn", str(d), "--tracks", "vision", "--out", str(tmp_path / "out"), "-q"]) == 2
    err = capsys.readouterr().err
    assert f"{d / 'tracks.npz'}: its arrays inflate to" in err, err
    assert "an array file of prvd may hold" in err, err
    monkeypatch.setattr(prvd.schema, "MAX_NPZ_BYTES", inflated)  # at the bound: read
    assert prvd.schema.read_npz(d / "tracks.npz", ValueError)["time"].size > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["demo"]


def test_demos_of_two_gloves_are_not_learned_as_one(small_demo, tmp_path, capsys):
    """The grip markers' bundles pair the demos' paths by marker name; a demo whose grip names
    others would be paired with the wrong demonstration."""
    import json
    import shutil

    s = tmp_path / "set"
    for name in ("demo_000", "demo_001"):
        shutil.copytree(small_demo, s / name)
        (s / name / "tracks.npz").unlink()
    other = s / "demo_001"
    markers = json.loads((other / "markers.json").read_text())
    markers["markers"][0]["name"] = "thumb2"
    markers["grip"]["markers"] = ["thumb2", "index"]
    (other / "markers.json").write_text(json.dumps(markers))
    _array("marker_names", lambda v: np.array(["thumb2", *v[1:]]))(other / "truth.npz")
    assert main(["learn", str(s), "--out", str(tmp_path / "out"), "-q"]) == 2
    err = capsys.readouterr().err
    assert (f"{other / 'markers.json'}: grip.markers: thumb2, index; expected those of {s / 'demo_000'}, "
            "thumb, index") in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["set"]
