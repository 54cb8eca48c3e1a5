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
