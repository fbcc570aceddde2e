"""The dataset artifact's two layouts: schema 2 (labels on frontier cells, what the label stage
writes) read back to the same dense samples that were packed into it, schema-1 datasets (every
map dense) still read the same way, a resumed writer's cut back to its committed samples, and
the refusal to grow a schema-1 dataset."""

import numpy as np
import pytest

from navkit.artifacts import open_artifact, write_artifact
from navkit.dataset import (ARRAYS, CELL_ARRAYS, MAP_ARRAYS, SAMPLE_ARRAYS, VECTOR_ARRAYS, DatasetReader,
                            FrontierDataset, append_samples, create_dataset, num_samples, pack_sample,
                            truncate_dataset)
from navkit.errors import NavkitError
from navkit.grid import GridSpec
from navkit.stages.inspect import summarize_dataset

GRID = GridSpec(0.0, 0.0, 0.05, 9, 13)


def random_sample(rng, *, frontier_cells: int, index: int) -> dict:
    """A dense sample as make_sample builds one: labels and goal channels on a random set of
    cells only, P_S = 1 on some of them (with R_S), 0 on the rest (with R_E)."""
    shape = GRID.shape
    mask = np.zeros(shape, bool)
    mask.flat[rng.choice(mask.size, frontier_cells, replace=False)] = True
    success = mask & (rng.random(shape) < 0.4)
    sample = {"occupancy": rng.integers(0, 3, shape).astype(np.uint8),
              "semantic": rng.integers(0, 40, shape).astype(np.uint8),
              "label_ps": success.astype(np.float32),
              "label_rs": np.where(success, rng.uniform(0, 30, shape), 0).astype(np.float32),
              "label_re": np.where(mask & ~success, rng.uniform(0, 80, shape), 0).astype(np.float32),
              "mask_ps": mask, "mask_rs": success, "mask_re": mask & ~success,
              "goal_map": np.where(mask, rng.uniform(-20, 20, (2,) + shape), 0).astype(np.float32)}
    vectors = {"robot": rng.uniform(-5, 5, 3), "goal": rng.uniform(-5, 5, 3), "episode": index // 2, "step": index,
               "frontier_count": 1, "frontier_positive": int(success.any())}
    return sample, vectors


def samples(seed=0, sizes=(5, 0, 17, 1, 40)):
    rng = np.random.default_rng(seed)
    return [random_sample(rng, frontier_cells=k, index=i) for i, k in enumerate(sizes)]


def write_schema2(path, pairs, *, batches=(2, 3), commit=None):
    create_dataset(path, GRID, scene="synthetic", scene_path="", params={}, inputs=[])
    with open_artifact(path, "dataset", mode="a") as artifact:
        start = 0
        for size in batches:
            append_samples(artifact, [{**pack_sample(s), **v} for s, v in pairs[start:start + size]])
            start += size
        artifact.set_attrs(num_samples=len(pairs) if commit is None else commit, trials_done=len(batches))
    return path


def write_schema1(path, pairs):
    """A dataset as navkit wrote them before schema 2: every map dense, one sample a chunk."""
    with write_artifact(path, "dataset") as artifact:
        for name in SAMPLE_ARRAYS:
            data = np.stack([s[name] for s, _ in pairs])
            artifact.create_array(name, data, chunks=(1,) + data.shape[1:])
        for name, (shape, dtype) in VECTOR_ARRAYS.items():
            artifact.create_array(name, np.array([np.asarray(v[name], dtype).reshape(shape) for _, v in pairs]))
        artifact.set_attrs(grid=GRID.to_attrs(), scene="synthetic", num_samples=len(pairs), trials_done=1)
    with open_artifact(path, "dataset", mode="a") as artifact:  # as a schema-1 artifact says of itself
        artifact.set_attrs(schema_version=1)
    return path


@pytest.mark.parametrize("suffix", [".zarr", ".h5"])
def test_schema2_reads_back_every_sample_it_was_given(tmp_path, suffix):
    pairs = samples()
    path = write_schema2(tmp_path / f"d{suffix}", pairs)
    with open_artifact(path, "dataset") as artifact:
        assert artifact.attrs["schema_version"] == 2
        assert sorted(artifact.array_names()) == sorted(ARRAYS)  # no dense label map on disk
        assert artifact["cells"].shape == (5 + 0 + 17 + 1 + 40, 2)
        np.testing.assert_array_equal(artifact.read("cell_count"), [5, 0, 17, 1, 40])
        reader = DatasetReader(artifact)
        assert reader.sparse and len(reader) == 5
        for i, (sample, vectors) in enumerate(pairs):
            got = reader.sample(i)
            assert set(got) == set(SAMPLE_ARRAYS)
            for name in SAMPLE_ARRAYS:
                assert got[name].dtype == sample[name].dtype, name
                np.testing.assert_array_equal(got[name], sample[name], err_msg=f"{name} of sample {i}")
            np.testing.assert_array_equal(reader.frontier_cells(i), np.argwhere(sample["mask_ps"]))
            packed, want = reader.packed(i), pack_sample(sample)
            for name in want:
                np.testing.assert_array_equal(packed[name], want[name], err_msg=name)
            np.testing.assert_allclose(artifact.read("robot", i), vectors["robot"], rtol=1e-6)
            assert artifact.read("step", i) == vectors["step"]
        np.testing.assert_array_equal(reader.positive(), [bool(v["frontier_positive"]) for _, v in pairs])
    dataset = FrontierDataset([path])
    for i, (sample, _) in enumerate(pairs):
        cells, shape = dataset.frontier_cells(i)
        assert shape == GRID.shape
        np.testing.assert_array_equal(cells, np.argwhere(sample["mask_ps"]))


def test_schema1_datasets_read_as_before(tmp_path):
    """A dense schema-1 dataset gives the same samples, masks and summary as schema 2."""
    pairs = samples(seed=3)
    old, new = write_schema1(tmp_path / "old.zarr", pairs), write_schema2(tmp_path / "new.zarr", pairs)
    a, b = FrontierDataset([old]), FrontierDataset([new])
    assert len(a) == len(b) == len(pairs)
    for i in range(len(pairs)):
        for name in SAMPLE_ARRAYS:
            np.testing.assert_array_equal(a[i][name], b[i][name], err_msg=name)
        (cells_a, shape_a), (cells_b, shape_b) = a.frontier_cells(i), b.frontier_cells(i)
        assert shape_a == shape_b
        np.testing.assert_array_equal(cells_a, cells_b)
    assert a.has_positive() and b.has_positive()
    with open_artifact(old, "dataset") as x, open_artifact(new, "dataset") as y:
        assert not DatasetReader(x).sparse
        np.testing.assert_array_equal(DatasetReader(x).positive(), DatasetReader(y).positive())
        summary = summarize_dataset(x)
        assert summary == summarize_dataset(y)
    # The summary against the dense samples, counted here cell by cell.
    cells = sum(int(s["mask_ps"].sum()) for s, _ in pairs)
    positive = sum(int(s["mask_rs"].sum()) for s, _ in pairs)
    rs = np.concatenate([s["label_rs"][s["mask_rs"]] for s, _ in pairs])
    re = np.concatenate([s["label_re"][s["mask_re"]] for s, _ in pairs])
    assert summary["samples"] == len(pairs) and summary["frontier_pixels"] == cells
    assert summary["share_ps_1_pixels"] == pytest.approx(positive / cells)
    assert summary["rs_range_m"] == pytest.approx({"min": rs.min(), "max": rs.max()})
    assert summary["re_range_m"] == pytest.approx({"min": re.min(), "max": re.max()})


def test_summary_blocks_span_chunks_of_cells(tmp_path, monkeypatch):
    """Statistics read a chunk of cells at a time: with chunks of 7 cells, the same figures."""
    import navkit.dataset as dataset

    pairs = samples(seed=4)
    whole = summarize_dataset_of(write_schema2(tmp_path / "a.zarr", pairs))
    monkeypatch.setattr(dataset, "CELL_CHUNK", 7)
    path = write_schema2(tmp_path / "b.zarr", pairs)
    with open_artifact(path, "dataset") as artifact:
        assert artifact["label_ps"].chunks == (7,)
        blocks = list(DatasetReader(artifact).label_blocks())
    assert [len(b["label_ps"]) for b in blocks] == [7] * 9  # the 63 cells of the five samples
    assert summarize_dataset_of(path) == whole


def summarize_dataset_of(path):
    with open_artifact(path, "dataset") as artifact:
        return summarize_dataset(artifact)


def test_resumed_writer_cuts_back_to_the_committed_samples(tmp_path):
    """Samples appended after the last commit (a killed run) are cut, cells and all; appending
    after the cut gives the dataset a run without the kill would have written."""
    pairs = samples(seed=5)
    killed = write_schema2(tmp_path / "killed.zarr", pairs[:4], batches=(2, 2), commit=2)
    with open_artifact(killed, "dataset", mode="a") as artifact:
        assert artifact["cells"].shape[0] == 5 + 0 + 17 + 1
        truncate_dataset(artifact, 2)
        assert artifact["cells"].shape[0] == 5 and artifact["occupancy"].shape[0] == 2
        assert all(artifact[name].shape[0] == (5 if name in CELL_ARRAYS else 2) for name in ARRAYS)
        append_samples(artifact, [{**pack_sample(s), **v} for s, v in pairs[2:]])
        artifact.set_attrs(num_samples=5)
    clean = write_schema2(tmp_path / "clean.zarr", pairs)
    with open_artifact(killed, "dataset") as a, open_artifact(clean, "dataset") as b:
        for name in ARRAYS:
            np.testing.assert_array_equal(a.read(name), b.read(name), err_msg=name)


def test_a_chunk_that_no_longer_decompresses_is_the_artifacts_error(tmp_path):
    """A damaged map chunk (a truncated file) stops train and show with the artifact's one-line
    error, naming the array, not the codec's RuntimeError; the other samples still read."""
    from navkit.errors import ArtifactError

    path = write_schema2(tmp_path / "d.zarr", samples(seed=7)[:3], batches=(3,))
    chunks = sorted(p for p in (path / "occupancy").rglob("*") if p.is_file() and p.name != "zarr.json")
    assert len(chunks) == 3  # one map a chunk
    chunks[1].write_bytes(chunks[1].read_bytes()[:7])
    with open_artifact(path, "dataset") as artifact:
        reader = DatasetReader(artifact)
        reader.sample(0)
        with pytest.raises(ArtifactError, match="array 'occupancy' cannot be read .*damaged"):
            reader.sample(1)


def test_the_reader_serves_committed_samples_only(tmp_path):
    """A killed run's leftovers past num_samples, and negative indices, are refused, not read;
    without the attribute the count is what both the maps and the cell counts hold."""
    pairs = samples(seed=6)
    path = write_schema2(tmp_path / "d.zarr", pairs[:4], batches=(2, 2), commit=2)
    with open_artifact(path, "dataset") as artifact:
        reader = DatasetReader(artifact)
        assert len(reader) == 2
        assert [len(reader.frontier_cells(i)) for i in range(2)] == [5, 0]
        for bad in (2, 3, -1):
            for read in (reader.sample, reader.packed, reader.frontier_cells):
                with pytest.raises(IndexError, match=f"sample {bad} of .*d.zarr, which holds 2"):
                    read(bad)
    with open_artifact(path, "dataset", mode="a") as artifact:
        artifact["occupancy"].resize((5,) + artifact["occupancy"].shape[1:])  # a map appended, no counts
        del artifact._root.attrs["num_samples"]
    with open_artifact(path, "dataset") as artifact:
        assert num_samples(artifact) == 4


def test_a_schema1_dataset_is_not_grown(tmp_path):
    path = write_schema1(tmp_path / "old.zarr", samples(seed=6))
    before = {name: np.asarray(open_artifact(path, "dataset").read(name)) for name in MAP_ARRAYS}
    with open_artifact(path, "dataset", mode="a") as artifact:
        with pytest.raises(NavkitError, match="schema-1 dataset.*label into a new output or pass overwrite"):
            truncate_dataset(artifact, 2)
        with pytest.raises(NavkitError, match="schema-1"):
            append_samples(artifact, [{**pack_sample(s), **v} for s, v in samples(seed=7)[:1]])
    with open_artifact(path, "dataset") as artifact:
        for name, value in before.items():
            np.testing.assert_array_equal(artifact.read(name), value, err_msg=name)
