"""The artifact I/O layer (navkit.artifacts): both backends, checks, atomic writes."""

import gzip
import hashlib
import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from navkit import __version__
from navkit.artifacts import (
    ARTIFACT_SUFFIXES,
    SCHEMA_VERSIONS,
    atomic_path,
    check_output,
    describe_input,
    is_hdf5,
    open_artifact,
    read_json,
    write_artifact,
    write_json,
)
from navkit.errors import ArtifactError, NavkitError

BACKENDS = ["a.zarr", "a.h5"]

ATTRS = {
    "grid": {"origin": [-0.5, 1.25], "resolution": 0.05, "shape": [3, 4]},
    "count": np.int64(7),
    "scale": np.float32(0.5),
    "flag": True,
    "nothing": None,
    "name": "walk",
    "tuple": (1, 2),
    "vector": np.array([1.0, 2.5]),
    "where": Path("scenes/apt0"),
    "text_like_json": "[1, 2]",
}
EXPECTED_ATTRS = {
    "grid": {"origin": [-0.5, 1.25], "resolution": 0.05, "shape": [3, 4]},
    "count": 7,
    "scale": 0.5,
    "flag": True,
    "nothing": None,
    "name": "walk",
    "tuple": [1, 2],
    "vector": [1.0, 2.5],
    "where": "scenes/apt0",
    "text_like_json": "[1, 2]",
}


def listing(folder):
    return sorted(p.name for p in Path(folder).iterdir())


def write_sample(path, **kwargs):
    rng = np.random.default_rng(0)
    arrays = {
        "occupancy": rng.integers(0, 3, (3, 4)).astype(np.uint8),
        "depth": rng.random((2, 5, 6)).astype(np.float32),
        "observed": rng.random((3, 4)) > 0.5,
        "pose": rng.normal(size=(2, 7)),
        "sub/deeper/ids": np.arange(5, dtype=np.int32),
    }
    with write_artifact(path, "maps", params={"oracle": False, "step": np.int32(3)},
                        inputs=[{"path": "frames.zarr"}], **kwargs) as artifact:
        for name, data in arrays.items():
            artifact.create_array(name, data)
        artifact.set_attrs(**ATTRS)
        artifact.set_group_attrs("sub", note="nested", level=np.int16(2))
    return arrays


# --------------------------------------------------------------------------- round trip


@pytest.mark.parametrize("name", BACKENDS)
def test_round_trip_arrays_and_attrs(tmp_path, name):
    path = tmp_path / name
    arrays = write_sample(path)
    assert listing(tmp_path) == [name]  # no temporary left beside it
    with open_artifact(path, "maps") as artifact:
        assert artifact.hdf5 == name.endswith(".h5")
        assert artifact.kind == "maps"
        assert artifact.array_names() == sorted(arrays)
        for key, data in arrays.items():
            back = artifact.read(key)
            assert back.dtype == data.dtype
            np.testing.assert_array_equal(back, data)
            assert key in artifact
        assert "missing" not in artifact
        assert "sub" not in artifact and "sub/deeper" not in artifact  # groups are not arrays
        assert "sub/missing" not in artifact
        np.testing.assert_array_equal(artifact["depth"][1, 2], arrays["depth"][1, 2])  # lazy slicing
        attrs = artifact.attrs
        assert {k: attrs[k] for k in EXPECTED_ATTRS} == EXPECTED_ATTRS
        assert attrs["kind"] == "maps"
        assert attrs["schema_version"] == SCHEMA_VERSIONS["maps"]
        assert attrs["navkit_version"] == __version__
        assert attrs["params"] == {"oracle": False, "step": 3}
        assert attrs["inputs"] == [{"path": "frames.zarr"}]
        assert artifact.group_attrs("sub") == {"note": "nested", "level": 2}


def test_both_backends_read_back_identical_attrs(tmp_path):
    write_sample(tmp_path / "a.zarr")
    write_sample(tmp_path / "a.h5")
    with open_artifact(tmp_path / "a.zarr") as z, open_artifact(tmp_path / "a.h5") as h:
        assert z.attrs == h.attrs
        assert z.group_attrs("sub") == h.group_attrs("sub")
        assert z.array_names() == h.array_names()
        for key in z.array_names():
            np.testing.assert_array_equal(z.read(key), h.read(key))
            assert z[key].shape == h[key].shape and z[key].dtype == h[key].dtype


@pytest.mark.parametrize("name", BACKENDS)
def test_scalar_and_empty_arrays(tmp_path, name):
    path = tmp_path / name
    with write_artifact(path, "frames") as artifact:
        artifact.create_array("scalar", np.float64(2.5))
        artifact.create_array("empty", shape=(0, 3), dtype=np.int16)
        artifact.create_array("filled", shape=(2, 2), dtype=np.float32, fill_value=-1.0)
    with open_artifact(path, "frames") as artifact:
        assert artifact.read("scalar").shape == ()
        assert float(artifact.read("scalar")) == 2.5
        assert artifact["empty"].shape == (0, 3) and artifact["empty"].dtype == np.int16
        np.testing.assert_array_equal(artifact.read("filled"), np.full((2, 2), -1.0, np.float32))


def test_backend_is_chosen_by_suffix(tmp_path):
    assert is_hdf5("x.h5") and is_hdf5("X.HDF5") and not is_hdf5("x.zarr") and not is_hdf5("h5.zarr")
    write_sample(tmp_path / "a.h5")
    write_sample(tmp_path / "a.zarr")
    assert (tmp_path / "a.h5").is_file()
    assert (tmp_path / "a.h5").read_bytes()[:8] == b"\x89HDF\r\n\x1a\n"
    assert (tmp_path / "a.zarr").is_dir()
    assert json.loads((tmp_path / "a.zarr" / "zarr.json").read_text())["zarr_format"] == 3


@pytest.mark.parametrize("name", BACKENDS)
def test_append_grows_axis_zero_with_sample_chunks(tmp_path, name):
    path = tmp_path / name
    first = np.arange(24, dtype=np.float32).reshape(2, 3, 4)
    second = -np.arange(36, dtype=np.float32).reshape(3, 3, 4)
    with write_artifact(path, "dataset") as artifact:
        artifact.create_array("occupancy", shape=(0, 3, 4), dtype=np.float32, chunks=(1, 3, 4))
        assert artifact.append("occupancy", first) == 2
        assert artifact.append("occupancy", second) == 5
        artifact.set_attrs(num_samples=5)
    with open_artifact(path, "dataset") as artifact:
        assert tuple(artifact["occupancy"].chunks) == (1, 3, 4)
        np.testing.assert_array_equal(artifact.read("occupancy"), np.concatenate([first, second]))
    # resume: append in place to the finished artifact
    with open_artifact(path, "dataset", mode="a") as artifact:
        assert artifact.append("occupancy", np.ones((1, 3, 4))) == 6  # cast to the array's dtype
        artifact.set_attrs(num_samples=6)
    with open_artifact(path, "dataset") as artifact:
        assert artifact.attrs["num_samples"] == 6
        assert artifact["occupancy"].shape == (6, 3, 4)
        np.testing.assert_array_equal(artifact.read("occupancy")[5], np.ones((3, 4), np.float32))
        np.testing.assert_array_equal(artifact.read("occupancy")[:5], np.concatenate([first, second]))


@pytest.mark.parametrize("name", BACKENDS)
def test_every_chunk_is_stored_and_a_missing_one_is_damage_not_zeros(tmp_path, name):
    """Zarr leaves out a chunk of fill values by default, so a chunk lost in a copy would read as
    zeros; navkit stores every chunk (created or appended), marks the store so, and reading an
    array that lacks one says so. The values read back are the same in both backends."""
    import shutil

    import zarr

    from navkit.artifacts import EVERY_CHUNK

    path = tmp_path / name
    data = np.zeros((3, 2, 2), np.uint8)
    data[1] = 7  # chunks 0 and 2 hold only the fill value
    with write_artifact(path, "dataset") as artifact:
        artifact.create_array("created", data, chunks=(1, 2, 2))
        artifact.create_array("appended", shape=(0, 2, 2), dtype=np.uint8, chunks=(1, 2, 2))
        artifact.append("appended", data)
        artifact.create_array("scalar", np.float32(0))
    with open_artifact(path, "dataset") as artifact:
        for array in ("created", "appended"):
            np.testing.assert_array_equal(artifact.read(array), data)
    if not name.endswith(".zarr"):
        return
    assert zarr.open_group(str(path), mode="r").attrs[EVERY_CHUNK] is True
    for array in ("created", "appended"):
        assert sorted(p.name for p in (path / array / "c").iterdir()) == ["0", "1", "2"]
    copy = tmp_path / "copy.zarr"
    shutil.copytree(path, copy)
    shutil.rmtree(copy / "appended" / "c" / "2")
    (copy / "scalar" / "c").unlink()
    with open_artifact(copy, "dataset") as artifact:
        np.testing.assert_array_equal(artifact.read("created"), data)
        np.testing.assert_array_equal(artifact.read("appended", slice(0, 2)), data[:2])  # its chunks are there
        with pytest.raises(ArtifactError, match=r"copy.zarr: chunk appended/c/2/0/0 is missing .an incomplete copy"):
            artifact.read("appended")
        with pytest.raises(ArtifactError, match="chunk appended/c/2/0/0 is missing"):
            artifact["appended"][2]  # a direct read says so too
        with pytest.raises(ArtifactError, match="chunk scalar/c is missing"):
            artifact.read("scalar")
    with open_artifact(copy, "dataset", mode="a") as artifact:  # a resume reads through the same store
        with pytest.raises(ArtifactError, match="chunk appended/c/2/0/0 is missing"):
            artifact.read("appended")
        # A write into a new chunk reads it first and finds it absent, as it should.
        assert artifact.append("created", np.full((1, 2, 2), 5, np.uint8)) == 4
    with open_artifact(copy, "dataset") as artifact:
        np.testing.assert_array_equal(artifact.read("created")[3], np.full((2, 2), 5))
    # A store written before the mark (chunks of fill values left out) reads as it always did.
    group = zarr.open_group(str(copy), mode="r+")
    group.attrs.pop(EVERY_CHUNK)
    with open_artifact(copy, "dataset") as artifact:
        np.testing.assert_array_equal(artifact.read("appended"), np.concatenate([data[:2], np.zeros((1, 2, 2))]))


def test_chunk_keys_are_told_from_metadata_keys():
    from navkit.artifacts import _is_chunk_key

    for key in ("x/c/0/1", "x/c", "c/c/3", "g/c/c/0", "deep/er/c/12/0"):
        assert _is_chunk_key(key), key
    for key in ("zarr.json", "x/zarr.json", "c/zarr.json", ".zgroup", "x/.zarray", "c/x/zarr.json", "x/c/0/a"):
        assert not _is_chunk_key(key), key


@pytest.mark.parametrize("name", BACKENDS)
def test_read_only_and_missing_array_errors(tmp_path, name):
    path = tmp_path / name
    write_sample(path)
    with open_artifact(path) as artifact:
        with pytest.raises(ArtifactError, match="read-only"):
            artifact.create_array("new", np.zeros(3))
        with pytest.raises(ArtifactError, match=r"no array 'labels'; it holds depth, observed, occupancy"):
            artifact["labels"]


# --------------------------------------------------------------------------- checks


@pytest.mark.parametrize("name", BACKENDS)
def test_wrong_kind_is_refused(tmp_path, name):
    path = tmp_path / name
    write_sample(path)
    with pytest.raises(ArtifactError, match=r"is a 'maps' artifact, expected 'frames'$"):
        open_artifact(path, "frames")
    with pytest.raises(ArtifactError, match=r"expected 'frames' or 'dataset'"):
        open_artifact(path, ("frames", "dataset"))
    with open_artifact(path, ("frames", "maps")) as artifact:
        assert artifact.kind == "maps"


def _set_raw_attr(path, key, value):
    """Change one attribute behind navkit's back, the way each backend stores it."""
    if str(path).endswith(".h5"):
        import h5py

        with h5py.File(path, "r+") as f:
            if value is None:
                del f.attrs[key]
            else:
                f.attrs[key] = json.dumps(value)
    else:
        import zarr

        group = zarr.open_group(str(path), mode="r+")
        if value is None:
            del group.attrs[key]
        else:
            group.attrs[key] = value


@pytest.mark.parametrize("name", BACKENDS)
def test_newer_schema_version_is_refused(tmp_path, name):
    path = tmp_path / name
    write_sample(path)
    _set_raw_attr(path, "schema_version", SCHEMA_VERSIONS["maps"] + 1)
    with pytest.raises(ArtifactError, match=r"maps schema version 2, newer than this navkit reads \(1\); upgrade navkit"):
        open_artifact(path, "maps")
    _set_raw_attr(path, "schema_version", "one")
    with pytest.raises(ArtifactError, match="schema version one"):
        open_artifact(path, "maps")
    _set_raw_attr(path, "schema_version", SCHEMA_VERSIONS["maps"])
    open_artifact(path, "maps").close()


@pytest.mark.parametrize("name", BACKENDS)
def test_missing_kind_is_not_an_artifact(tmp_path, name):
    path = tmp_path / name
    write_sample(path)
    _set_raw_attr(path, "kind", None)
    with pytest.raises(ArtifactError, match=r"is not a navkit artifact \(no 'kind' attribute\)"):
        open_artifact(path)


def test_foreign_stores_without_kind(tmp_path):
    import h5py
    import zarr

    zarr.open_group(str(tmp_path / "plain.zarr"), mode="w").create_array("x", shape=(2,), dtype="i4")
    with h5py.File(tmp_path / "plain.h5", "w") as f:
        f["x"] = np.arange(3)
        f.attrs["note"] = np.arange(2)  # a non-JSON attribute must not crash the decoder
    for name in ("plain.zarr", "plain.h5"):
        with pytest.raises(ArtifactError, match="no 'kind' attribute"):
            open_artifact(tmp_path / name)


def test_damaged_and_missing_stores(tmp_path):
    with pytest.raises(ArtifactError, match=r"does not exist; check the path"):
        open_artifact(tmp_path / "nowhere.zarr")

    (tmp_path / "junk.h5").write_bytes(b"this is not hdf5 at all" * 10)
    with pytest.raises(ArtifactError, match=r"junk.h5 cannot be read as HDF5 .*damaged or not a navkit artifact"):
        open_artifact(tmp_path / "junk.h5")

    write_sample(tmp_path / "cut.h5")
    data = (tmp_path / "cut.h5").read_bytes()
    (tmp_path / "cut.h5").write_bytes(data[: len(data) // 3])
    with pytest.raises(ArtifactError, match="cannot be read as HDF5"):
        open_artifact(tmp_path / "cut.h5")

    write_sample(tmp_path / "bad.zarr")
    (tmp_path / "bad.zarr" / "zarr.json").write_text("{ not json")
    with pytest.raises(ArtifactError, match=r"bad.zarr cannot be read as Zarr .*regenerate it"):
        open_artifact(tmp_path / "bad.zarr")

    (tmp_path / "empty.zarr").mkdir()
    with pytest.raises(ArtifactError, match="cannot be read as Zarr"):
        open_artifact(tmp_path / "empty.zarr")


def test_damaged_array_metadata_is_an_artifact_error(tmp_path):
    # The group opens, but one array's metadata is garbage: naming or listing arrays must
    # say the store is damaged rather than leak a JSONDecodeError.
    path = tmp_path / "a.zarr"
    write_sample(path)
    (path / "occupancy" / "zarr.json").write_text("garbage")
    with open_artifact(path, "maps") as artifact:
        with pytest.raises(ArtifactError, match="damaged"):
            artifact["occupancy"]
        with pytest.raises(ArtifactError, match="damaged"):
            artifact.array_names()
        with pytest.raises(ArtifactError, match="damaged"):
            artifact.read("occupancy")
        np.testing.assert_array_equal(artifact.read("sub/deeper/ids"), np.arange(5))


def test_unknown_kind_cannot_be_written(tmp_path):
    with pytest.raises(ValueError, match="unknown artifact kind 'mystery'"):
        with write_artifact(tmp_path / "x.zarr", "mystery"):
            pass
    assert listing(tmp_path) == []


def test_errors_are_navkit_errors():
    assert issubclass(ArtifactError, NavkitError)


# --------------------------------------------------------------------------- overwrite and atomicity


@pytest.mark.parametrize("name", BACKENDS)
def test_refuses_to_overwrite_unless_asked(tmp_path, name):
    path = tmp_path / name
    write_sample(path)
    with pytest.raises(ArtifactError, match=r"already exists; pass overwrite=True to replace it"):
        with write_artifact(path, "frames"):
            pass
    with open_artifact(path) as artifact:
        assert artifact.kind == "maps"  # untouched
    with write_artifact(path, "frames", overwrite=True) as artifact:
        artifact.create_array("depth", np.ones((1, 2, 2), np.float32))
    with open_artifact(path, "frames") as artifact:
        assert artifact.array_names() == ["depth"]  # the old arrays are gone, not merged
    assert listing(tmp_path) == [name]


@pytest.mark.parametrize("name", BACKENDS)
def test_exception_inside_block_leaves_nothing(tmp_path, name):
    path = tmp_path / name
    with pytest.raises(RuntimeError, match="boom"):
        with write_artifact(path, "maps") as artifact:
            artifact.create_array("occupancy", np.zeros((4, 4), np.uint8))
            raise RuntimeError("boom")
    assert listing(tmp_path) == []
    # with overwrite, a failed rewrite keeps the old artifact intact
    write_sample(path)
    with pytest.raises(KeyboardInterrupt):
        with write_artifact(path, "frames", overwrite=True) as artifact:
            artifact.create_array("depth", np.zeros((1, 2, 2), np.float32))
            raise KeyboardInterrupt
    assert listing(tmp_path) == [name]
    with open_artifact(path, "maps") as artifact:
        assert "occupancy" in artifact


def test_atomic_path_and_json(tmp_path):
    target = tmp_path / "out" / "notes.txt"  # parent folders are created
    with atomic_path(target) as tmp:
        assert tmp.parent == target.parent and tmp.name.startswith(".notes.txt.tmp")
        tmp.write_text("hello")
        assert not target.exists()
    assert target.read_text() == "hello"
    with pytest.raises(ValueError):
        with atomic_path(target, overwrite=True) as tmp:
            tmp.write_text("half")
            raise ValueError
    assert target.read_text() == "hello"
    assert listing(target.parent) == ["notes.txt"]

    data = {"episodes": [{"id": 1, "start": [0.5, 0.0, -1.0]}], "nan": None}
    write_json(tmp_path / "e.json", data)
    assert json.loads((tmp_path / "e.json").read_text()) == data
    write_json(tmp_path / "e.json.gz", data)
    assert (tmp_path / "e.json.gz").read_bytes()[:2] == b"\x1f\x8b"
    assert json.loads(gzip.decompress((tmp_path / "e.json.gz").read_bytes())) == data
    assert read_json(tmp_path / "e.json.gz") == data == read_json(tmp_path / "e.json")
    # The same data gives the same bytes (no time stamp or name in the header), so a regenerated
    # episodes file keeps the hash an eval run recorded of it.
    first = (tmp_path / "e.json.gz").read_bytes()
    assert first[3] & 0x08 == 0 and first[4:8] == bytes(4)  # RFC 1952: no FNAME flag, MTIME 0
    write_json(tmp_path / "other-name.json.gz", data)
    assert (tmp_path / "other-name.json.gz").read_bytes() == first
    with pytest.raises(ArtifactError, match="already exists"):
        write_json(tmp_path / "e.json", {})
    write_json(tmp_path / "e.json", [1, 2], overwrite=True)
    assert read_json(tmp_path / "e.json") == [1, 2]


def test_read_json_errors(tmp_path):
    with pytest.raises(ArtifactError, match="does not exist"):
        read_json(tmp_path / "none.json")
    (tmp_path / "bad.json").write_text("{oops")
    with pytest.raises(ArtifactError, match=r"bad.json is not valid JSON .*regenerate it"):
        read_json(tmp_path / "bad.json")
    (tmp_path / "bad.json.gz").write_bytes(b"not gzip")
    with pytest.raises(ArtifactError, match="is not valid JSON"):
        read_json(tmp_path / "bad.json.gz")
    # A binary file given where JSON is read (a model as --episodes) is named, not decoded.
    for name, what in (("m.pt", "a model checkpoint"), ("x.json", "binary data")):
        (tmp_path / name).write_bytes(b"\x80\x02\x8a\nl\xfc\x9cF\xf9")
        with pytest.raises(ArtifactError, match=f"{name} is {what}, not JSON; check the path"):
            read_json(tmp_path / name)


def test_describe_input_hashes_files_only(tmp_path):
    (tmp_path / "f.bin").write_bytes(b"navkit" * 100)
    entry = describe_input(tmp_path / "f.bin")
    assert entry == {"path": str(tmp_path / "f.bin"), "sha256": hashlib.sha256(b"navkit" * 100).hexdigest()}
    assert describe_input(tmp_path) == {"path": str(tmp_path)}


# --------------------------------------------------------------------------- killed writers


def run_child(code):
    """Run ``code`` in a fresh interpreter; return its return code."""
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, timeout=60,
                          cwd=Path(__file__).resolve().parents[1]).returncode


@pytest.mark.parametrize("name", BACKENDS)
def test_artifact_write_killed_mid_block_leaves_no_target(tmp_path, name):
    target = tmp_path / name
    code = f"""
        import os, signal
        import numpy as np
        from navkit.artifacts import write_artifact
        with write_artifact({str(target)!r}, "maps") as artifact:
            artifact.create_array("occupancy", np.ones((50, 50), np.uint8))
            artifact.create_array("semantic", np.ones((50, 50), np.uint8))
            os.kill(os.getpid(), signal.SIGKILL)
    """
    assert run_child(code) == -signal.SIGKILL
    assert not target.exists()
    # The killed writer leaves its temporary behind, but it never looks like a finished artifact.
    leftovers = [p for p in tmp_path.iterdir()]
    assert all(p.name.startswith(f".{name}.tmp-") for p in leftovers)
    for p in leftovers:
        with pytest.raises(ArtifactError, match="no 'kind' attribute|cannot be read"):
            open_artifact(p)
    # a later write to the same target succeeds
    write_sample(target)
    with open_artifact(target, "maps") as artifact:
        assert artifact.array_names()[0] == "depth"


def test_artifact_write_killed_by_parent_while_sleeping(tmp_path):
    target = tmp_path / "frames.zarr"
    code = f"""
        import sys, time
        import numpy as np
        from navkit.artifacts import write_artifact
        with write_artifact({str(target)!r}, "frames") as artifact:
            artifact.create_array("depth", np.ones((3, 8, 8), np.float32))
            print("inside", flush=True)
            time.sleep(60)
    """
    child = subprocess.Popen([sys.executable, "-c", textwrap.dedent(code)], stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "inside"
        assert not target.exists()
        os.kill(child.pid, signal.SIGKILL)
        assert child.wait(timeout=30) == -signal.SIGKILL
    finally:
        if child.poll() is None:
            child.kill()
        child.stdout.close()
    assert not target.exists()
    with write_artifact(target, "frames") as artifact:
        artifact.create_array("depth", np.zeros((1, 8, 8), np.float32))
    with open_artifact(target, "frames") as artifact:
        assert artifact["depth"].shape == (1, 8, 8)


def test_write_json_and_atomic_path_killed_leave_no_target(tmp_path):
    target = tmp_path / "episodes.json.gz"
    # write_json is killed after the whole file is written to its temporary, before the rename.
    code = f"""
        import gzip, os, signal
        from navkit import artifacts
        real_gzip = gzip.GzipFile
        class Dying:
            def __init__(self, *a, **k): self.f = real_gzip(*a, **k)
            def __enter__(self): return self
            def write(self, data): self.f.write(data); self.f.close(); os.kill(os.getpid(), signal.SIGKILL)
            def __exit__(self, *exc): pass
        gzip.GzipFile = Dying
        artifacts.write_json({str(target)!r}, {{"episodes": list(range(1000))}})
    """
    assert run_child(code) == -signal.SIGKILL
    assert not target.exists()

    plain = tmp_path / "notes.txt"
    code = f"""
        import os, signal
        from navkit.artifacts import atomic_path
        with atomic_path({str(plain)!r}) as tmp:
            tmp.write_text("partial")
            os.kill(os.getpid(), signal.SIGKILL)
    """
    assert run_child(code) == -signal.SIGKILL
    assert not plain.exists()
    write_json(target, {"episodes": [1]})
    assert read_json(target) == {"episodes": [1]}
    with atomic_path(plain) as tmp:
        tmp.write_text("done")
    assert plain.read_text() == "done"


def test_what_is_plainly_not_a_store_is_named_not_called_damaged(tmp_path):
    """A JSON file, a scene directory or a folder of scenes given where an artifact is expected
    is named for what it is (not "damaged ... regenerate it", which would be wrong advice)."""
    write_json(tmp_path / "test.json.gz", {"episodes": []})
    (tmp_path / "notes.txt").write_text("x")
    (tmp_path / "suite" / "apt0").mkdir(parents=True)
    (tmp_path / "suite" / "apt0" / "scene.json").write_text("{}")
    (tmp_path / "lists").mkdir()
    (tmp_path / "lists" / "val.txt").write_text("apt0\n")
    cases = {"test.json.gz": r"is a file \(JSON\), not a navkit artifact", "notes.txt": "is a file, not a navkit",
             "suite": "is a folder of scenes, not a navkit artifact", "suite/apt0": "is a scene directory, not a",
             "lists": "is a folder of scenes"}
    for name, message in cases.items():
        with pytest.raises(ArtifactError, match=message):
            open_artifact(tmp_path / name)
    # Folders navkit writes that are not artifacts: a report, a folder of eval runs, of datasets.
    (tmp_path / "tables").mkdir()
    write_json(tmp_path / "tables" / "table1.json", [])
    (tmp_path / "results" / "optimistic").mkdir(parents=True)
    write_json(tmp_path / "results" / "optimistic" / "run.json", {})
    (tmp_path / "data" / "apt0.zarr").mkdir(parents=True)
    (tmp_path / "empty").mkdir()
    cases = {"tables": "is a report folder", "results": "is a folder of eval runs",
             "data": r"is a folder of artifacts \(give them one by one", "empty": "is a folder, not a navkit artifact"}
    for name, message in cases.items():
        with pytest.raises(ArtifactError, match=message):
            open_artifact(tmp_path / name)
    # A store's folder without its metadata is damaged.
    with pytest.raises(ArtifactError, match="cannot be read as Zarr.*damaged"):
        open_artifact(tmp_path / "data" / "apt0.zarr")


def test_outputs_must_be_named_for_what_is_written(tmp_path):
    """A Zarr store named .txt, PNG data in a .jpg or plain JSON in a .txt would mislead every
    later reader: refused before anything is written, saying what to name the output."""
    from navkit.pointnav import write_episodes
    from navkit.stages.show import show

    with pytest.raises(ArtifactError, match=r"l6.txt: a maps artifact is written as .zarr or .h5 or .hdf5; name it "
                                            r"so \(e.g. l6.zarr\)"):
        with write_artifact(tmp_path / "l6.txt", "maps") as artifact:
            artifact.create_array("occupancy", np.ones((2, 2), np.uint8))
    with pytest.raises(ArtifactError, match=r"x.jpg: a picture is written as .png"):
        show(tmp_path / "anything", tmp_path / "x.jpg")
    with pytest.raises(ArtifactError, match=r"e7.txt: an episodes file is written as .json.gz or .json"):
        write_episodes(tmp_path / "e7.txt", [])
    assert listing(tmp_path) == []
    for name in ("a.zarr", "b.H5", "c.hdf5"):
        with write_artifact(tmp_path / name, "maps") as artifact:
            artifact.create_array("occupancy", np.ones((2, 2), np.uint8))
    assert listing(tmp_path) == ["a.zarr", "b.H5", "c.hdf5"]


def test_an_output_under_a_file_is_refused_in_one_line(tmp_path):
    """An output path through an existing file (``-o notes.txt/out.zarr``) is a user error,
    not an OSError, for files and folders alike; nothing is created."""
    from navkit.artifacts import make_folder

    (tmp_path / "notes.txt").write_text("x")
    for path in (tmp_path / "notes.txt" / "out.zarr", tmp_path / "notes.txt" / "deeper" / "out.png"):
        with pytest.raises(ArtifactError, match=r"notes.txt is a file, not a folder, so .* cannot be written there"):
            check_output(path, False)
        with pytest.raises(ArtifactError, match="notes.txt is a file, not a folder"):
            make_folder(path)
    with pytest.raises(ArtifactError, match="notes.txt is a file, and this output is a folder"):
        make_folder(tmp_path / "notes.txt")
    assert (tmp_path / "notes.txt").read_text() == "x" and sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]
    assert make_folder(tmp_path / "a" / "b").is_dir()
    # Checking an output creates nothing: a command refused after the check leaves no folder.
    check_output(tmp_path / "new" / "x.zarr", False)
    assert not (tmp_path / "new").exists()
    with atomic_path(tmp_path / "new" / "x.json") as tmp:
        tmp.write_text("{}")
    assert (tmp_path / "new" / "x.json").read_text() == "{}"


def test_a_file_output_naming_a_folder_is_refused_even_with_overwrite(tmp_path):
    """Replacing it would delete the folder and what it holds; a .zarr output is a folder."""
    for name, suffixes in (("d.png", (".png",)), ("m.pt", (".pt",)), ("x.h5", ARTIFACT_SUFFIXES)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "keep").write_text("x")
        with pytest.raises(ArtifactError, match=f"{name} is a folder, and a thing is a file; choose another"):
            check_output(tmp_path / name, True, suffixes=suffixes, what="a thing")
        assert (tmp_path / name / "keep").read_text() == "x"
    (tmp_path / "a.zarr").mkdir()
    assert check_output(tmp_path / "a.zarr", True, suffixes=ARTIFACT_SUFFIXES) == tmp_path / "a.zarr"


def test_an_output_in_an_unwritable_folder_is_refused_in_one_line(tmp_path, make_read_only):
    """A folder the user cannot write to is named up front, for an output in it or below it."""
    from navkit.artifacts import make_folder

    (tmp_path / "read-only").mkdir()
    read_only_folder = make_read_only(tmp_path / "read-only")

    for path in (read_only_folder / "out.zarr", read_only_folder / "deeper" / "out.png"):
        with pytest.raises(ArtifactError, match=r"read-only is not writable, so .* cannot be written there"):
            check_output(path, False)
        with pytest.raises(ArtifactError, match="read-only is not writable"):
            make_folder(path)
    assert list(read_only_folder.iterdir()) == []
