"""prvd compare-clustering: scores against the truth masks, tables and figures per imaging
condition, and a GaussianMixture baseline set up like the other methods."""

import csv
import json
import shutil

import numpy as np
import pytest
from scipy import ndimage

from prvd.cli import main
from prvd.command import MANIFEST
from prvd.demo import DemoReader
from prvd.sim import StereoRigSpec, generate_demos
from prvd.vision.compare import BASELINE, compare_clustering, demo_condition

METHODS = {"hos", "mahalanobis", "euclidean", BASELINE}
FRAMES = 3


@pytest.fixture(scope="module")
def clean_run(demo_set, tmp_path_factory):
    """compare-clustering on one lossless default-rig demo (no conditions recorded: clean)."""
    out = tmp_path_factory.mktemp("compare")
    assert main(["compare-clustering", str(demo_set[0]), "--frames", str(FRAMES), "--out", str(out)]) == 0
    rows = list(csv.DictReader(open(out / "clustering_clean.csv")))
    return out, rows


def test_compare_clustering_scores_every_method(clean_run, capsys):
    out, rows = clean_run
    assert (out / "clustering_clean.png").stat().st_size > 10_000
    assert {r["method"] for r in rows} == METHODS
    assert len(rows) == 4 * 5  # every method, every marker
    for r in rows:
        p, rec, f1, iou = (float(r[k]) for k in ("precision", "recall", "f1", "iou"))
        assert 0 <= iou <= f1 <= 1 and abs(f1 - (2 * p * rec / (p + rec) if p + rec else 0)) < 1e-3
    # On lossless frames the paper's HOS clustering finds every marker: recall near 1 and a
    # centroid within a pixel of the truth mask's.
    for r in rows:
        if r["method"] == "hos":
            assert float(r["recall"]) > 0.8, r
            assert float(r["centroid_error_px"]) < 1.0, r


def _rim_fraction(demo_dir, frames: int) -> np.ndarray:
    """Per marker, the share of its truth-mask pixels on the mask's rim (a 4-neighbour outside
    it), pooled over the compared frames and both views.

    The rim is the sphere's limb, seen at grazing angles: shaded, darkest and least saturated,
    the pixels on which sound colour classifiers may disagree. Two methods that differ only
    there differ in recall, so in F1, by at most this share (precision being 1 for both).
    """
    demo = DemoReader(demo_dir)
    rim, area = np.zeros(len(demo.markers)), np.zeros(len(demo.markers))
    for k in np.linspace(0, demo.n_frames - 1, frames).round().astype(int):
        for cam in demo.cameras[:2]:
            mask = demo.mask(cam, int(k))
            for i in range(len(demo.markers)):
                m = mask == i + 1
                area[i] += m.sum()
                rim[i] += (m & ~ndimage.binary_erosion(m)).sum()
    return rim / area


def test_gaussian_mixture_baseline_is_on_par_with_the_other_methods(clean_run, demo_set):
    _, rows = clean_run
    f1 = {(r["method"], r["marker"]): float(r["f1"]) for r in rows}
    names = DemoReader(demo_set[0]).markers.names
    rim = _rim_fraction(demo_set[0], FRAMES)
    for i, name in enumerate(names):
        others = [f1[(m, name)] for m in METHODS - {BASELINE}]
        assert min(others) - rim[i] <= f1[(BASELINE, name)] <= max(others) + rim[i], (name, f1, rim[i])


@pytest.fixture(scope="module")
def tiny_demo(tmp_path_factory):
    """One demo at 160x120 and 5 Hz: enough frames and masks to group and score."""
    out = tmp_path_factory.mktemp("tiny") / "set"
    return generate_demos("pick_place", demos=1, seed=5, out=out, fps=5.0,
                          rig=StereoRigSpec(width=160, height=120), progress=False)[0]


def _copy_with_conditions(demo, dest, conditions):
    shutil.copytree(demo, dest)
    meta = json.loads((dest / "meta.json").read_text())
    if conditions is None:
        meta.pop("conditions", None)
    else:
        meta["conditions"] = conditions
    (dest / "meta.json").write_text(json.dumps(meta))
    return dest


def test_one_table_and_figure_per_condition(tiny_demo, tmp_path, capsys):
    mixed = tmp_path / "mixed"
    mixed.mkdir()
    a = _copy_with_conditions(tiny_demo, mixed / "demo_000", None)
    b = _copy_with_conditions(tiny_demo, mixed / "demo_001", {"name": "lab", "lighting": {}})
    c = _copy_with_conditions(tiny_demo, mixed / "demo_002", {"name": "cfg/dim_room.json"})
    d = _copy_with_conditions(tiny_demo, mixed / "demo_003", {"preset": "lab"})
    assert [demo_condition(x) for x in (a, b, c, d)] == ["clean", "lab", "dim_room", "lab"]
    out = tmp_path / "out"
    methods = "euclidean"
    assert main(["compare-clustering", str(mixed), "--methods", methods, "--frames", "2",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    written = sorted(p.name for p in out.iterdir() if p.name != MANIFEST)  # the manifest: prvd.command
    conditions = ("clean", "lab", "dim_room")
    assert written == sorted(f"clustering_{c}.{ext}" for c in conditions for ext in ("csv", "png"))
    for condition in ("clean:", "lab:", "dim_room:"):
        assert condition in printed
    # Each condition's table holds the scores of its own demos only.
    lab_rows = list(csv.DictReader(open(out / "clustering_lab.csv")))
    scores, _ = compare_clustering([b, d], methods=methods.split(","), frames_per_demo=2)
    assert [(r["method"], r["marker"], r["f1"]) for r in lab_rows] == \
        [(s.method, s.marker, f"{s.f1:.4f}") for s in scores]


def test_bad_methods_and_frames_give_an_error_and_no_output(tiny_demo, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["compare-clustering", str(tiny_demo), "--methods", "hos,kmeans", "--out", str(out)]) == 2
    assert "unknown clustering method 'kmeans'" in capsys.readouterr().err
    assert main(["compare-clustering", str(tiny_demo), "--frames", "0", "--out", str(out)]) == 2
    assert "argument --frames: 0 is below 1" in capsys.readouterr().err
    assert not out.exists()
