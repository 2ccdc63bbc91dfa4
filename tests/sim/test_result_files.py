"""Result files loaded back: every format round-trips with its units and metadata, and a
missing, corrupted, partial or foreign file is refused with one line naming it."""

import json
import zipfile

import numpy as np
import pytest

from cranectl.control import PD, AntiSwingPID, Composite
from cranectl.plant import CraneModel
from cranectl.reference import Circle
from cranectl.sim import SimResult, simulate


@pytest.fixture(scope="module")
def result():
    return simulate(CraneModel("chapter"), Composite(PD(), AntiSwingPID()), Circle(), 0.5,
                    meta={"seed": 3, "note": "a"})


@pytest.mark.parametrize("ext", [".npz", ".csv", ".mat"])
def test_every_format_round_trips_with_units_and_meta(tmp_path, result, ext):
    back = SimResult.load(result.save(tmp_path / ("run" + ext)))
    np.testing.assert_array_equal(back.time, result.time)
    assert set(back.channels) == set(result.channels)
    for k, v in result.channels.items():
        np.testing.assert_array_equal(back[k], v)
    assert back.units == result.units and back.units["x_w"] == "m"
    assert back.meta["seed"] == 3 and back.meta["note"] == "a"
    assert back.meta["controller"] == result.meta["controller"]
    assert back.status == result.status


def test_npz_is_the_archive_numpy_writes_deflated(tmp_path, result):
    """The .npz holds what np.savez_compressed would (the same members and arrays, each
    member deflated), read by np.load."""
    path = result.save(tmp_path / "run.npz")
    ref = tmp_path / "ref.npz"
    with np.load(path) as a:
        np.savez_compressed(ref, **{k: a[k] for k in a.files})
    with zipfile.ZipFile(path) as z, zipfile.ZipFile(ref) as r:
        assert z.namelist() == r.namelist()
        assert all(i.compress_type == zipfile.ZIP_DEFLATED for i in z.infolist())
        assert sum(i.compress_size for i in z.infolist()) < sum(i.file_size for i in z.infolist())
    with np.load(path) as a, np.load(ref) as b:
        for k in a.files:
            np.testing.assert_array_equal(a[k], b[k])


def _refused(path, *needles):
    with pytest.raises(ValueError) as e:
        SimResult.load(path)
    msg = str(e.value)
    assert str(path) in msg and "\n" not in msg, msg
    for n in needles:
        assert n in msg, msg
    return msg


def test_missing_file_and_unknown_format(tmp_path):
    _refused(tmp_path / "nope.npz", "no such file")
    (tmp_path / "r.txt").write_text("x")
    _refused(tmp_path / "r.txt", "use .npz, .csv or .mat")
    (tmp_path / "d.npz").mkdir()
    _refused(tmp_path / "d.npz", "not a file")


def test_truncated_and_foreign_npz(tmp_path, result):
    p = result.save(tmp_path / "run.npz")
    data = p.read_bytes()
    cut = tmp_path / "cut.npz"
    cut.write_bytes(data[: len(data) // 2])
    _refused(cut, "truncated")
    text = tmp_path / "text.npz"
    text.write_text("time,x\n1,2\n")
    msg = _refused(text, "not a NumPy .npz archive")
    assert "pickle" not in msg
    empty = tmp_path / "empty.npz"
    empty.write_bytes(b"")
    _refused(empty)
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, a=np.arange(3))
    _refused(foreign, "not a cranectl result")


def test_npz_with_a_short_channel_is_refused(tmp_path, result):
    p = result.save(tmp_path / "run.npz")
    with np.load(p) as z:
        d = {k: z[k] for k in z.files}
    d["ch:x_w"] = d["ch:x_w"][:-3]
    np.savez(p, **d)
    _refused(p, "'x_w'", f"{len(result) - 3} samples", f"time has {len(result)}")


def test_npz_with_bad_metadata_is_refused(tmp_path, result):
    p = result.save(tmp_path / "run.npz")
    with np.load(p) as z:
        d = {k: z[k] for k in z.files}
    d["__info__"] = np.array("{not json")
    np.savez(p, **d)
    _refused(p, "corrupted")
    d["__info__"] = np.array(json.dumps({"units": {}}))  # no status
    np.savez(p, **d)
    _refused(p, "no run status")


def test_csv_without_its_json_is_refused(tmp_path, result):
    p = result.save(tmp_path / "run.csv")
    p.with_suffix(".json").unlink()
    _refused(p, "run.json", "missing")


def test_partial_and_corrupted_csv(tmp_path, result):
    p = result.save(tmp_path / "run.csv")
    lines = p.read_text().splitlines()
    p.write_text("\n".join(lines[:5]) + "\n" + lines[5][: len(lines[5]) // 2] + "\n")
    _refused(p, "row 6")  # a write cut in the middle of the file's 6th line
    p.write_text("")
    _refused(p, "empty")
    p.write_text(lines[0] + "\n" + lines[1].replace(lines[1].split(",")[1], "abc", 1) + "\n")
    _refused(p, "not a number")
    p.write_text("x,y\n1,2\n")
    _refused(p, "first column must be 'time'")
    p.write_text("\n".join(lines[:4]) + "\n")
    p.with_suffix(".json").write_text("[1, 2]")
    _refused(p, "not a JSON object")


def test_csv_with_time_going_back_is_refused(tmp_path, result):
    p = result.save(tmp_path / "run.csv")
    lines = p.read_text().splitlines()
    p.write_text("\n".join([lines[0], lines[3], lines[2]]) + "\n")
    _refused(p, "not increasing")


def test_mat_corrupted_or_foreign(tmp_path, result):
    from scipy.io import savemat

    p = result.save(tmp_path / "run.mat")
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 3])
    _refused(p)
    savemat(p, {"time": np.arange(3.0)})
    _refused(p, "not a cranectl result")


def test_mat_names_that_collide_are_refused_on_save(tmp_path, result):
    r = SimResult(result.time, {"a.b": result.time, "a__b": result.time}, {}, {}, "ok")
    with pytest.raises(ValueError, match="collide"):
        r.save(tmp_path / "run.mat")
    assert list(tmp_path.iterdir()) == []


def test_npz_is_a_zip_holding_only_arrays(tmp_path, result):
    """Nothing is pickled: the archive loads with allow_pickle=False."""
    p = result.save(tmp_path / "run.npz")
    assert zipfile.is_zipfile(p)
    with np.load(p, allow_pickle=False) as z:
        assert all(z[k].dtype != object for k in z.files)


def test_empty_mat_file_is_refused_naming_it(tmp_path):
    p = tmp_path / "run.mat"
    p.write_bytes(b"")
    _refused(p, "not a MATLAB file or truncated")


def _rewritten(path, out, version):
    """The archive at ``path`` with every member written again in .npy format
    ``version`` (the same arrays, so the same checksums)."""
    import io

    with zipfile.ZipFile(path) as z, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as w:
        for zi in z.infolist():
            a = np.lib.format.read_array(io.BytesIO(z.read(zi)), allow_pickle=False)
            buf = io.BytesIO()
            np.lib.format.write_array(buf, a, version=version, allow_pickle=False)
            w.writestr(zi.filename, buf.getvalue())
    return out


@pytest.mark.parametrize("version", [(1, 0), (2, 0)])
def test_npz_members_of_either_format_numpy_writes_are_read(tmp_path, result, version):
    """NumPy writes .npy version 1.0, and 2.0 when a header outgrows 1.0's 64 kB: a
    result whose members are in either loads as saved."""
    path = _rewritten(result.save(tmp_path / "run.npz"), tmp_path / "v.npz", version)
    with zipfile.ZipFile(path) as z:  # the members really are in that version
        with z.open(z.infolist()[0]) as f:
            assert np.lib.format.read_magic(f) == version
    back = SimResult.load(path)
    np.testing.assert_array_equal(back.time, result.time)
    for k, v in result.channels.items():
        np.testing.assert_array_equal(back[k], v)


def test_npz_member_of_another_format_version_is_refused_naming_it(tmp_path, result):
    path = _rewritten(result.save(tmp_path / "run.npz"), tmp_path / "v3.npz", (3, 0))
    _refused(path, "format version (3, 0)", "not one cranectl writes")
