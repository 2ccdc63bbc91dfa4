"""Bad values for tune and run are refused before anything starts: one line naming
the value, exit 2, no folder made (found by the hostile sweep)."""

import pytest

from cranectl.cli import main


@pytest.mark.parametrize("argv, needle", [
    (["tune", "--h", "0"], "got 0.0"),
    (["tune", "--h", "1e-12"], "h=1e-12"),
    (["tune", "--h", "0.003"], "h=0.003"),
    (["tune", "--workers", "0"], "--workers must be >= 1, got 0"),
    (["run", "--rig", "bogus", "--duration", "1"], "'bogus'"),
    (["run", "--rig", "tcp://127.0.0.1:1", "--duration", "1"], "127.0.0.1:1"),
])
def test_refused_before_starting(tmp_path, capsys, argv, needle):
    if argv[0] == "tune":
        pytest.importorskip("cma")
    out = tmp_path / "o"
    assert main([*argv, "--quiet", "--out", str(out)]) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], cap.err
    assert "Traceback" not in cap.err and not cap.out.strip()
    assert not out.exists()
