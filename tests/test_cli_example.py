"""``movingmass example``: bad output folders are clear errors before any simulation."""

from movingmass.cli import main


def test_output_folder_that_is_a_file_is_a_clear_error(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("x")
    assert main(["example", "--out-dir", str(afile), "--no-video"]) == 2   # was a traceback
    err = capsys.readouterr().err
    assert "--out-dir" in err and "not a folder" in err and "Traceback" not in err
    # A bad --renders-dir is found before --out-dir is created (and before the 20 s runs).
    out = tmp_path / "out"
    assert main(["example", "--out-dir", str(out), "--renders-dir", str(afile)]) == 2
    assert "--renders-dir" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]
