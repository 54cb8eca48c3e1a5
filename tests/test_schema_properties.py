"""The JSON contract loaders against any input (hypothesis), and the published schemas against
every file prvd writes.

Properties: for any JSON value, any mutation of a valid rig.json, meta.json or markers.json
(a field replaced, removed or added) and any byte-level damage, a loader either returns what
the file says and what its schema accepts, or raises a PrvdError; never another exception.
"""

import json
import re
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from prvd.demo import DemoReader
from prvd.errors import PrvdError
from prvd.markers import Grip, Marker, MarkerSet, load_markers
from prvd.rig import Camera, StereoRig, intrinsics_from_fovy, load_rig, look_at_rotation
from prvd.schema import MAX_COORDINATE, SCHEMAS, load_json, read_json, schema, schema_path, validate

ROOT = Path(__file__).resolve().parents[1]
# No example database: the tests leave no .hypothesis folder in the working tree.
PROPERTY = settings(max_examples=200, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow])


def _camera(name: str, eye) -> Camera:
    R = look_at_rotation(eye, [0.0, 0.0, 0.0])
    return Camera(name, 160, 120, intrinsics_from_fovy(48.0, 160, 120), np.zeros(5), R, -R @ np.asarray(eye))


RIG = StereoRig((_camera("left", (-0.06, -0.5, 0.8)), _camera("right", (0.06, -0.5, 0.8)))).to_json()
MARKERS = MarkerSet((Marker("thumb", (220, 30, 30), 0.01), Marker("index", (235, 235, 235), 0.01),
                     Marker("wrist", (240, 220, 30), 0.012)), Grip(("thumb", "index"), 0.04)).to_json()
META = {"format": "prvd-demo/1", "fps": 30.0, "frames": 240, "cameras": ["left", "right"],
        "task": "pick_place", "seed": 3}

json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-10**6, 10**6) | st.floats() | st.text(max_size=6),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4),
    max_leaves=10,
)


def _paths(doc, prefix=()):
    """Every path (tuple of keys and indices) into ``doc``, the root included."""
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _paths(v, prefix + (i,))


@st.composite
def mutated(draw, base):
    """``base`` with one field replaced by any JSON value, removed, or given a sibling."""
    doc = json.loads(json.dumps(base))
    paths = list(_paths(doc))
    path = draw(st.sampled_from(paths))
    value = draw(json_values)
    action = draw(st.sampled_from(["replace", "remove", "add"]))
    if not path:
        return value
    parent = doc
    for k in path[:-1]:
        parent = parent[k]
    if action == "replace":
        parent[path[-1]] = value
    elif action == "remove":
        del parent[path[-1]]
    elif isinstance(parent, dict):
        parent[draw(st.text(max_size=6))] = value
    else:
        parent.insert(path[-1], value)
    return doc


def _write(folder: Path, name: str, doc) -> Path:
    path = folder / name
    path.write_text(json.dumps(doc))  # NaN and Infinity become the non-JSON words the reader refuses
    return path


def _accepted(doc, name: str) -> bool:
    """Whether ``doc`` is finite JSON that the schema accepts."""
    try:
        json.dumps(doc, allow_nan=False)
        validate(doc, name, "x")
    except (ValueError, PrvdError):
        return False
    return True


def _check_rig(path: Path, doc) -> None:
    try:
        rig = load_rig(path)
    except PrvdError:
        return
    assert _accepted(doc, "rig")  # nothing the schema refuses is loaded
    for cam, entry in zip(rig.to_json()["cameras"], doc["cameras"], strict=True):
        assert cam == {k: entry[k] for k in cam}  # the rig is what the file says


def _check_markers(path: Path, doc) -> None:
    try:
        markers = load_markers(path)
    except PrvdError:
        return
    assert _accepted(doc, "markers")
    for m, entry in zip(markers.to_json()["markers"], doc["markers"], strict=True):
        assert m == {k: entry[k] for k in m}
    if "grip" in doc:
        grip = {"markers": ["thumb", "index"], "standoff": 0.0, **doc["grip"]}
        assert markers.grip.to_json() == {k: grip[k] for k in ("markers", "standoff")}


def _check_meta(folder: Path, doc) -> None:
    try:
        demo = DemoReader(folder)
    except PrvdError:
        return
    assert _accepted(doc, "meta")
    assert demo.meta == doc and demo.fps == doc["fps"] and demo.n_frames == doc["frames"]


@pytest.fixture(scope="module")
def demo_files():
    """A demo dir of the three JSON files only (enough to open one), rewritten per example."""
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for name, doc in (("rig.json", RIG), ("markers.json", MARKERS), ("meta.json", META)):
            _write(folder, name, doc)
        yield folder


@pytest.mark.parametrize("name, base", [("rig", RIG), ("markers", MARKERS), ("meta", META)])
def test_the_valid_documents_load(demo_files, name, base):
    """The control of the properties: the unmutated documents load as themselves."""
    assert load_json(demo_files / f"{name}.json", name) == base


@PROPERTY
@given(doc=json_values)
def test_any_json_value_loads_or_raises_a_prvd_error(demo_files, doc):
    _check_rig(_write(demo_files, "rig.json", doc), doc)
    _check_markers(_write(demo_files, "markers.json", doc), doc)
    _write(demo_files, "rig.json", RIG)
    _write(demo_files, "markers.json", MARKERS)
    _write(demo_files, "meta.json", doc)
    _check_meta(demo_files, doc)


@PROPERTY
@given(doc=mutated(RIG))
def test_a_mutated_rig_loads_as_written_or_raises_a_prvd_error(demo_files, doc):
    _check_rig(_write(demo_files, "rig.json", doc), doc)


@PROPERTY
@given(doc=mutated(MARKERS))
def test_mutated_markers_load_as_written_or_raise_a_prvd_error(demo_files, doc):
    _check_markers(_write(demo_files, "markers.json", doc), doc)


@PROPERTY
@given(doc=mutated(META))
def test_a_mutated_meta_loads_as_written_or_raises_a_prvd_error(demo_files, doc):
    _write(demo_files, "rig.json", RIG)
    _write(demo_files, "markers.json", MARKERS)
    _write(demo_files, "meta.json", doc)
    _check_meta(demo_files, doc)


@PROPERTY
@given(name=st.sampled_from(["rig", "markers", "meta"]), data=st.data())
def test_damaged_bytes_load_or_raise_a_prvd_error(demo_files, name, data):
    text = json.dumps({"rig": RIG, "markers": MARKERS, "meta": META}[name]).encode()
    at = data.draw(st.integers(0, len(text) - 1))
    damage = data.draw(st.sampled_from(["flip", "cut", "insert"]))
    byte = bytes([data.draw(st.integers(0, 255))])
    raw = {"flip": text[:at] + byte + text[at + 1:], "cut": text[:at],
           "insert": text[:at] + byte + text[at:]}[damage]
    for other, doc in (("rig", RIG), ("markers", MARKERS), ("meta", META)):
        _write(demo_files, f"{other}.json", doc)
    (demo_files / f"{name}.json").write_bytes(raw)
    try:
        doc = read_json(demo_files / f"{name}.json")
    except PrvdError:
        return
    {"rig": lambda: _check_rig(demo_files / "rig.json", doc),
     "markers": lambda: _check_markers(demo_files / "markers.json", doc),
     "meta": lambda: _check_meta(demo_files, doc)}[name]()


def test_the_schemas_are_valid_and_shipped():
    from jsonschema import Draft202012Validator

    for name in SCHEMAS:
        Draft202012Validator.check_schema(schema(name))
        assert schema(name)["$schema"].endswith("/draft/2020-12/schema")
    # Every schema file is matched by the package-data globs, so an installed prvd has it.
    table = (ROOT / "pyproject.toml").read_text().split("[tool.setuptools.package-data]")[1]
    globs = re.findall(r'"([^"]+)"', re.search(r"^prvd = \[(.*)\]$", table, re.M).group(1))
    files = sorted(p.relative_to(ROOT / "prvd") for p in (ROOT / "prvd" / "schemas").iterdir())
    assert files == sorted(schema_path(n).relative_to(ROOT / "prvd") for n in SCHEMAS)
    assert all(any(f.match(g) for g in globs) for f in files)
    # rig.json's translations share the bound the array files put on world coordinates.
    t = schema("rig")["$defs"]["camera"]["properties"]["t"]["items"]
    assert t["maximum"] == -t["minimum"] == MAX_COORDINATE


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """The files of one small demo set, a learning run from it and an execution of its program."""
    from prvd.cli import main
    from prvd.sim import StereoRigSpec, generate_demos

    root = tmp_path_factory.mktemp("written")
    generate_demos("pick_place", demos=1, seed=0, out=root / "set", rig=StereoRigSpec(width=64, height=48),
                   fps=5.0, progress=False)
    assert main(["learn", str(root / "set"), "--out", str(root / "learn"), "-q"]) == 0
    assert main(["execute", str(root / "learn" / "program.prvd"), "--path", str(root / "learn" / "path.npz"),
                 "--out", str(root / "report.json"), "-q"]) in (0, 1)
    return root


def test_the_schemas_accept_every_file_prvd_writes(written):
    files = {"rig": sorted(written.rglob("rig.json")), "markers": sorted(written.rglob("markers.json")),
             "meta": sorted(written.rglob("meta.json")), "learn": [written / "learn" / "learn.json"],
             "report": [written / "report.json"]}
    for name, paths in files.items():
        assert paths, name
        for path in paths:
            doc = load_json(path, name)
            assert doc == json.loads(path.read_text())
    # And each schema refuses the others' files: it says something about its own.
    for name, paths in files.items():
        for other in files:
            if other != name:
                with pytest.raises(PrvdError, match=re.escape(str(paths[0])) + ": "):
                    load_json(paths[0], other)
