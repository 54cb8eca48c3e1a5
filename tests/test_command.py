"""The one shape of a prvd subcommand: outputs checked before any work, atomic writes, errors
mapped to exit 2 with nothing written."""

import pytest

from prvd.cli import main
from prvd.command import check_outputs, write_atomic
from prvd.errors import OutputExistsError

PROGRAM = "PROGRAM p\nMOVE 0.4 0 0.3 0 90 0\n"


def test_execute_refuses_to_write_its_report_over_the_program(tmp_path, capsys):
    program = tmp_path / "p.prvd"
    program.write_text(PROGRAM)
    assert main(["execute", str(program), "--out", str(program), "-q"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("prvd execute: error:") and "would overwrite the input" in err
    assert program.read_text() == PROGRAM


@pytest.mark.parametrize("name", ["rig.json", "meta.json", "tracks.csv"])
def test_track_refuses_outputs_that_are_not_a_tracks_file(demo_set, name, capsys):
    demo = demo_set[0]
    target = demo / name
    before = target.read_bytes() if target.exists() else None
    assert main(["track", str(demo), "--out", str(target), "-q"]) == 2
    assert "ends in .npz" in capsys.readouterr().err
    assert (target.read_bytes() if target.exists() else None) == before


def test_outputs_may_not_be_inputs_or_each_other(tmp_path):
    src = tmp_path / "in.txt"
    src.write_text("x")
    with pytest.raises(OutputExistsError, match="would overwrite the input"):
        check_outputs("cmd", [src], [tmp_path / "." / "in.txt"])
    with pytest.raises(OutputExistsError, match="would overwrite the input"):
        check_outputs("cmd", [src], [tmp_path])  # a folder output holding an input file
    with pytest.raises(OutputExistsError, match="two outputs are the same file"):
        check_outputs("cmd", [], [tmp_path / "a.json", tmp_path / "b" / ".." / "a.json"])
    check_outputs("cmd", [src, None], [tmp_path / "out.json", None])  # fine


def test_atomic_write_leaves_nothing_on_error(tmp_path):
    out = tmp_path / "report.json"
    out.write_text("old")
    with pytest.raises(RuntimeError):
        with write_atomic(out) as tmp:
            tmp.write_text("half")
            raise RuntimeError("interrupted")
    assert out.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["report.json"]
    with write_atomic(out) as tmp:
        tmp.write_text("new")
    assert out.read_text() == "new" and sorted(p.name for p in tmp_path.iterdir()) == ["report.json"]
