"""One small I/O layer for navkit artifacts: Zarr v3 by default, HDF5 where the path ends in ``.h5``.

Every artifact is a group of named arrays whose attributes hold ``kind``, ``schema_version``,
``navkit_version``, the stage's ``params`` and its ``inputs``. Writes are atomic: an artifact
is built beside its target under a hidden temporary name and renamed into place only when
complete, so an interrupted stage never leaves anything at the target path.

Attributes are JSON values. Zarr stores them natively; HDF5 stores each one as a JSON string,
decoded again on reading, so both formats read back the same Python values.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import shutil
import warnings
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from navkit import __version__
from navkit.errors import ArtifactError

# Snakemake marks finished directory outputs with a ``.snakemake_timestamp`` file inside them,
# which zarr warns about on every open of a pipeline's dataset artifacts; it is harmless.
warnings.filterwarnings("ignore", message=r"Object at \.snakemake_timestamp")

#: Newest schema version of every artifact kind this navkit writes and reads.
SCHEMA_VERSIONS = {
    "scene_maps": 1,
    "frames": 1,
    "maps": 1,
    "frontiers": 1,
    "dataset": 2,
}

HDF5_SUFFIXES = (".h5", ".hdf5")


def is_hdf5(path) -> bool:
    return str(path).lower().endswith(HDF5_SUFFIXES)


def describe_input(path) -> dict:
    """Provenance of one input: its path and, for files under 64 MiB, a sha256 of the content."""
    path = Path(path)
    entry: dict[str, Any] = {"path": str(path)}
    if path.is_file() and path.stat().st_size < 64 * 2**20:
        entry["sha256"] = hashlib.sha256(path.read_bytes()).hexdigest()
    return entry


def describe_differences(before: dict, now: dict, *, limit: int = 6) -> str:
    """The keys whose values differ between two configurations, with both values, e.g.
    ``"max_steps 60 (recorded) vs 59 (now); oracle_map False (recorded) vs True (now)"``.

    A key only one side has reads ``missing`` on the other. Nested dicts are compared key by
    key (``grid.resolution``). At most ``limit`` keys are listed, then how many more differ.

    >>> describe_differences({"a": 1, "b": 2}, {"a": 1, "b": 3})
    'b 2 (recorded) vs 3 (now)'
    """
    missing = object()

    def flat(data, prefix=""):
        out = {}
        for key, value in (data or {}).items():
            if isinstance(value, dict) and value:
                out.update(flat(value, f"{prefix}{key}."))
            else:
                out[f"{prefix}{key}"] = value
        return out

    def show(value):
        return "missing" if value is missing else repr(value) if isinstance(value, str) else str(value)

    a, b = flat(before), flat(now)
    keys = [k for k in dict.fromkeys([*a, *b]) if a.get(k, missing) != b.get(k, missing)]
    parts = [f"{k} {show(a.get(k, missing))} (recorded) vs {show(b.get(k, missing))} (now)" for k in keys[:limit]]
    if len(keys) > limit:
        parts.append(f"{len(keys) - limit} more")
    return "; ".join(parts) if parts else "no key differs"


# --------------------------------------------------------------------------- atomic files


def _temporary_sibling(path: Path) -> Path:
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


def remove_path(path: Path) -> None:
    """Remove a file or a folder (a Zarr store) at ``path``, if there is one."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    elif path.exists() or path.is_symlink():
        path.unlink()


#: What a navkit artifact's path ends in: a Zarr store or an HDF5 file (the suffix picks the backend).
ARTIFACT_SUFFIXES = (".zarr", *HDF5_SUFFIXES)


def check_output(path, overwrite: bool, *, suffixes=None, what: str = "this output", inputs=()) -> Path:
    """Refuse to replace an existing output unless ``overwrite``, (with ``suffixes``) a name
    that does not end in one of them or (a file) names an existing folder, a path through an
    existing file or in a folder that cannot be written to, and (with ``inputs``, paths or
    None) an output that is one of the stage's inputs or a folder holding one, which replacing
    it would delete, or (with ``overwrite``) an existing output in a scene or store of an input
    (:func:`check_not_an_input`), which replacing it would damage. The parent folder is
    created by the write (:func:`atomic_path`), so a command refused later leaves none."""
    path = Path(path)
    check_not_an_input(path, inputs, overwrite=overwrite)
    if suffixes and path.is_dir() and not path.name.lower().endswith(".zarr"):  # --overwrite would delete it
        raise ArtifactError(f"{path} is a folder, and {what} is a file; choose another output path")
    if path.exists() and not overwrite:
        raise ArtifactError(f"{path} already exists; pass {{overwrite}} to replace it", flags=["overwrite"])
    if suffixes:
        check_suffix(path, suffixes, what)
    check_parent(path)
    return path


def check_not_an_input(output, inputs, *, overwrite: bool = False) -> None:
    """Refuse an ``output`` that is one of ``inputs`` (paths, None skipped) or a folder holding
    one: the stage would delete its own input when replacing the output. With ``overwrite``,
    also refuse an existing ``output`` that is, or lies inside, a scene directory or a Zarr
    store within an input folder (a scene's ``gt_maps.zarr``, a scene of ``--scenes-dir``):
    replacing it would damage the input. An output inside a Zarr store of an input is refused
    whether or not it exists (a stray object in the store). Other outputs may be written, and
    replaced, inside an input folder (``episodes suite/ -o suite/test.json.gz``); paths are
    compared resolved, so give the scenes a stage reads among ``inputs`` where they may be
    reached through links.

    >>> import tempfile, pathlib
    >>> suite = pathlib.Path(tempfile.mkdtemp()); (suite / "apt").mkdir(); (suite / "apt" / "scene.json").touch()
    >>> (suite / "test.json").touch(); (suite / "apt" / "gt_maps.zarr").mkdir()
    >>> check_not_an_input(suite / "test.json", [suite], overwrite=True)  # not in a scene: allowed
    >>> check_not_an_input(suite / "apt" / "gt_maps.zarr", [suite])  # not replaced: allowed
    >>> check_not_an_input(suite / "apt" / "gt_maps.zarr", [suite], overwrite=True)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    navkit.errors.ArtifactError: the output .../gt_maps.zarr lies inside the scene .../apt of the input ...; replacing it would damage the scene: write the output elsewhere
    """
    path = Path(output)
    target = path.resolve()
    exists = path.exists() or path.is_symlink()
    for given in inputs:
        if given is None:
            continue
        source = Path(given).resolve()
        if source == target or target in source.parents:
            how = "is" if source == target else "holds"
            raise ArtifactError(f"the output {output} {how} the input {given}; write the output elsewhere")
        store = next((folder for folder in target.parents if (folder / "zarr.json").is_file()
                      and (folder == source or source in folder.parents)), None)
        if store is not None:  # anything written into a store is a stray object in its hierarchy
            raise ArtifactError(f"the output {output} lies inside the Zarr store {store} of the input {given}; "
                                "write the output elsewhere")
        if overwrite and exists and source in target.parents:
            part = _scene_or_store_between(target, source)
            if part is not None:
                how = "is" if part == target else "lies inside"
                what = "scene" if (part / "scene.json").is_file() else "store"
                raise ArtifactError(f"the output {output} {how} the {what} {part} of the input {given}; replacing "
                                    f"it would damage the {what}: write the output elsewhere")


def _scene_or_store_between(target: Path, source: Path) -> Path | None:
    """The first folder from ``target`` up to ``source`` (both included) that is a scene
    directory (``scene.json`` in it) or, above ``target``, a Zarr store (``zarr.json``: an
    output replacing a store is not inside one), or None."""
    for folder in (target, *target.parents):
        if (folder / "scene.json").is_file() or (folder != target and (folder / "zarr.json").is_file()):
            return folder
        if folder == source:
            return None
    return None


def check_suffix(path, suffixes, what: str = "this output") -> None:
    """Refuse an output named ``path`` that does not end in one of ``suffixes``."""
    path = Path(path)
    if not str(path).lower().endswith(tuple(suffixes)):
        raise ArtifactError(f"{path}: {what} is written as {' or '.join(suffixes)}; name it so "
                            f"(e.g. {path.name.split('.')[0] or 'out'}{suffixes[0]})")


def relative_record(path, base) -> str:
    """``path`` relative to the folder ``base`` (an output's folder), recorded beside its
    absolute path so that a project moved whole, or mounted elsewhere, still names its inputs."""
    return os.path.relpath(os.path.abspath(str(path)), os.path.abspath(str(base)))


def names_same_file(now, recorded, relative=None, base=None) -> bool:
    """Whether the path ``now`` names the file a run recorded as ``recorded`` (as given, or
    absolute) and ``relative`` (to the folder ``base`` of its output, as it is now): resolved
    from here, or through ``base`` (the project moved as a whole since).

    >>> names_same_file("/p2/data/d.zarr", "/p1/data/d.zarr", "../data/d.zarr", "/p2/models")
    True
    >>> names_same_file("/p2/data/e.zarr", "/p1/data/d.zarr", "../data/d.zarr", "/p2/models")
    False
    """
    target = os.path.realpath(str(now))
    if target == os.path.realpath(str(recorded)):
        return True
    return relative is not None and base is not None and \
        target == os.path.realpath(os.path.join(str(base), str(relative)))


def recorded_pairs(recorded, relative) -> list[tuple]:
    """``(path, relative path)`` of each recorded path, the relative one None where the record
    lacks them (older records) or holds a list of another length."""
    recorded = list(recorded or ())
    relative = list(relative or ())
    return list(zip(recorded, relative if len(relative) == len(recorded) else [None] * len(recorded)))


def first_repeated(paths) -> Path | None:
    """The first of ``paths`` that names the same file as another of them (after resolving
    each), or None: an input given twice would count twice."""
    paths = [Path(p) for p in paths]
    resolved = [p.resolve() for p in paths]
    return next((p for p, r in zip(paths, resolved) if resolved.count(r) > 1), None)


def make_folder(path) -> Path:
    """Create the output folder ``path`` (and its parents), refusing one that is, or lies
    under, an existing file, or that cannot be written to, with one line rather than an OSError."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ArtifactError(f"{path} is a file, and this output is a folder; choose another output path")
    if path.is_dir():  # written inside: the folder itself must be writable, not its parent
        _require_writable(path, path)
        return path
    check_parent(path)
    path.mkdir(parents=True, exist_ok=True)
    return path


def check_parent(path) -> None:
    """Refuse an output whose folder, or the nearest folder above it that exists, is a file or
    cannot be written to: said up front, not by the OS at the final write."""
    path = Path(path)
    for parent in path.absolute().parents:
        if parent.exists():
            if not parent.is_dir():
                raise ArtifactError(f"{parent} is a file, not a folder, so {path} cannot be written there; "
                                    f"choose another output path")
            _require_writable(parent, path)
            return


def _require_writable(folder: Path, path: Path) -> None:
    """Refuse ``path`` (an output in or below the existing ``folder``, or ``folder`` itself)
    when this process cannot write to ``folder``."""
    if not os.access(folder, os.W_OK | os.X_OK):
        where = "" if folder == path else f", so {path} cannot be written there"
        raise ArtifactError(f"{folder} is not writable{where}; choose another output path, or make the folder "
                            "writable")


@contextlib.contextmanager
def atomic_path(path, *, overwrite: bool = False) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` if the block succeeds.

    On an exception the temporary is removed and ``path`` is untouched.
    """
    path = check_output(path, overwrite)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temporary_sibling(path)
    remove_path(tmp)
    try:
        yield tmp
    except BaseException:
        remove_path(tmp)
        raise
    if path.exists() and (path.is_dir() or tmp.is_dir()):
        # A folder (a Zarr store) cannot be renamed over a non-empty one, nor over a file, or a
        # file over a folder: move the old one aside first. A file over a file is one rename.
        old = path.with_name(f".{path.name}.old-{os.getpid()}")
        os.replace(path, old)
        os.replace(tmp, path)
        remove_path(old)
    else:
        os.replace(tmp, path)


def json_safe(value):
    """NaN / inf -> None (recursively through dicts, lists and tuples), so the JSON is strict."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def strict_json(data, **kwargs) -> str:
    """``json.dumps`` of :func:`json_safe` data: what a ``--json`` option prints, which strict
    parsers (``jq``, JavaScript) read; Python's own NaN is no JSON."""
    return json.dumps(json_safe(data), allow_nan=False, **kwargs)


def write_json(path, data, *, overwrite: bool = False) -> None:
    """Atomically write JSON (gzip-compressed when the name ends in ``.gz``)."""
    import gzip

    text = json.dumps(data, indent=None if str(path).endswith(".gz") else 2).encode()
    with atomic_path(path, overwrite=overwrite) as tmp:
        if str(path).endswith(".gz"):
            # No time stamp or name in the gzip header: the same data gives the same bytes, so
            # that a regenerated file keeps the hash the runs that read it recorded.
            with open(tmp, "wb") as raw, gzip.GzipFile(filename="", mode="wb", fileobj=raw, mtime=0) as handle:
                handle.write(text)
        else:
            tmp.write_bytes(text)


def read_json(path):
    """Read JSON written by :func:`write_json` (gzip when the name ends in ``.gz``)."""
    import gzip

    path = Path(path)
    if not path.exists():
        raise ArtifactError(f"{path} does not exist")
    try:
        if str(path).endswith(".gz"):
            with gzip.open(path, "rb") as handle:
                return json.loads(handle.read())
        return json.loads(path.read_text())
    except UnicodeDecodeError:
        what = "a model checkpoint" if path.suffix == ".pt" else "binary data"
        raise ArtifactError(f"{path} is {what}, not JSON; check the path") from None
    except (OSError, ValueError, EOFError) as exc:
        raise ArtifactError(f"{path} is not valid JSON ({exc}); regenerate it") from None


# --------------------------------------------------------------------------- groups


def _encode_attr(value, hdf5: bool):
    value = json.loads(json.dumps(value, default=json_default))
    return json.dumps(value) if hdf5 else value


def json_default(value):
    """``json.dumps(default=...)`` for the values navkit metadata holds: numpy scalars and
    arrays, paths, sets and tuples; anything else is a TypeError naming its type."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, (set, frozenset, tuple)):
        return list(value)
    raise TypeError(f"cannot store a {type(value).__name__} as JSON")


def _decode_attrs(raw, hdf5: bool) -> dict:
    out = {}
    for key, value in raw.items():
        if hdf5:
            if isinstance(value, bytes):
                value = value.decode()
            try:
                value = json.loads(value)
            except (TypeError, ValueError):
                pass
        out[key] = value
    return out


#: Root attribute of a Zarr artifact whose arrays were written with every chunk on disk, a
#: chunk of fill values too (Zarr leaves those out by default, and testing for them costs
#: several times the write of a large chunk: about 7 ms for 1.5 MB). A missing chunk of such
#: a store is damage, not zeros: reading it raises (:class:`_ChunkStore`).
EVERY_CHUNK = "every_chunk_stored"
_EVERY_CHUNK_CONFIG = {"write_empty_chunks": True}


def _is_chunk_key(key: str) -> bool:
    """Whether a store key names a chunk: ``<array>/c/<i>/<j>...`` (``<array>/c`` for a 0-d
    array), not metadata such as ``<array>/zarr.json``; an array may itself be named ``c``."""
    parts = key.split("/")
    if "c" not in parts:
        return False
    last = len(parts) - 1 - parts[::-1].index("c")
    return all(part.isdigit() for part in parts[last + 1:])


def _chunk_store_class():
    """:class:`_ChunkStore`, built on first use (importing zarr takes about 0.6 s)."""
    global _ChunkStore
    if "_ChunkStore" in globals():
        return _ChunkStore
    from zarr.storage import LocalStore

    class _ChunkStore(LocalStore):
        """A Zarr directory store that, while ``strict``, raises ArtifactError for a chunk it
        lacks instead of answering "absent" (which Zarr reads as fill values). Only the chunks
        a read touches are looked up, so a killed label run's uncommitted tail still reads;
        :meth:`Artifact._writing` lifts ``strict`` while a write reads a chunk it will fill."""

        strict = False

        async def get(self, key, prototype=None, byte_range=None):
            value = await super().get(key, prototype=prototype, byte_range=byte_range)
            if value is None and self.strict and _is_chunk_key(key):
                raise ArtifactError(f"{self.root}: chunk {key} is missing (an incomplete copy?); copy the "
                                    "artifact again, or regenerate it")
            return value

    _ChunkStore.__module__, _ChunkStore.__qualname__ = __name__, "_ChunkStore"  # picklable
    return _ChunkStore


def __getattr__(name):  # (PEP 562) navkit.artifacts._ChunkStore for pickle, built on first use
    if name == "_ChunkStore":
        return _chunk_store_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class Artifact:
    """An open artifact: named arrays (read lazily) and decoded attributes.

    ``artifact["occupancy"]`` returns the backend's array (``zarr.Array`` or ``h5py.Dataset``),
    which supports numpy slicing, ``.shape``, ``.dtype`` and ``.chunks``. Nested names use ``/``.
    """

    def __init__(self, path, root, hdf5: bool, writable: bool):
        self.path = Path(path)
        self._root = root
        self.hdf5 = hdf5
        self.writable = writable

    # -- reading
    @property
    def attrs(self) -> dict:
        """The root attributes, decoded (without the storage mark :data:`EVERY_CHUNK`)."""
        return _decode_attrs({k: v for k, v in self._root.attrs.items() if k != EVERY_CHUNK}, self.hdf5)

    @property
    def kind(self) -> str:
        return self.attrs.get("kind")

    def _damaged(self, what: str, exc: Exception) -> ArtifactError:
        return ArtifactError(f"{self.path}: {what} cannot be read ({exc.__class__.__name__}: {exc}); "
                             "the artifact is damaged, regenerate it")

    def __getitem__(self, name):
        try:
            return self._root[name]
        except KeyError:
            raise ArtifactError(f"{self.path} has no array {name!r}; it holds {', '.join(self.array_names())}") from None
        except Exception as exc:  # the backends raise many types for damaged metadata
            raise self._damaged(f"array {name!r}", exc) from None

    def __contains__(self, name) -> bool:
        """Whether ``name`` is an array of the artifact (a group is not). Looks up that name
        alone: listing every array reads each one's metadata (in Zarr 3 about 30 ms for a
        dataset's 16 arrays, where one lookup costs about 1 ms)."""
        try:
            node = self._root[name]
        except KeyError:
            return False
        except Exception as exc:  # the backends raise many types for damaged metadata
            raise self._damaged(f"array {name!r}", exc) from None
        return hasattr(node, "shape") and hasattr(node, "dtype")

    def read(self, name, index=Ellipsis) -> np.ndarray:
        """``artifact[name][index]`` as a numpy array; a damaged chunk raises ArtifactError."""
        return self.read_array(self[name], name, index)

    def read_array(self, array, name, index=Ellipsis) -> np.ndarray:
        """``array[index]`` (an array of this artifact, looked up once by the caller, named
        ``name``) as a numpy array; a damaged or missing chunk raises ArtifactError."""
        try:
            return np.asarray(array[index])
        except ArtifactError:  # a missing chunk (_ChunkStore)
            raise
        except Exception as exc:  # e.g. a chunk that no longer decompresses
            raise self._damaged(f"array {name!r}", exc) from None

    def group_attrs(self, name) -> dict:
        return _decode_attrs(dict(self._root[name].attrs), self.hdf5)

    def array_names(self) -> list[str]:
        """Every array in the artifact, as ``/``-joined paths, sorted."""
        names: list[str] = []

        def walk(group, prefix):
            for key in sorted(group.keys()):
                node = group[key]
                if hasattr(node, "shape") and hasattr(node, "dtype"):
                    names.append(prefix + key)
                else:
                    walk(node, prefix + key + "/")

        try:
            walk(self._root, "")
        except Exception as exc:  # the backends raise many types for damaged metadata
            raise self._damaged("the list of arrays", exc) from None
        return names

    # -- writing
    def create_array(self, name: str, data=None, *, shape=None, dtype=None, chunks=None, fill_value=0):
        """Create array ``name`` (``/`` makes groups) from ``data`` or empty with ``shape``/``dtype``.

        ``chunks`` defaults to the whole array; pass e.g. ``(1, H, W)`` for one sample a chunk.
        A leading dimension of size 0 is allowed and can grow with :meth:`append`.
        """
        if not self.writable:
            raise ArtifactError(f"{self.path} is open read-only")
        if data is not None:
            data = np.asarray(data)
            shape, dtype = data.shape, data.dtype
        shape = tuple(int(s) for s in shape)
        dtype = np.dtype(dtype)
        if chunks is None:
            chunks = tuple(max(1, s) for s in shape) if shape else None
        chunks = tuple(max(1, int(c)) for c in chunks) if chunks else chunks
        parent, _, leaf = name.rpartition("/")
        group = self._root.require_group(parent) if parent else self._root
        if self.hdf5:
            maxshape = (None,) + shape[1:] if shape else None
            array = group.create_dataset(leaf, shape=shape, dtype=dtype, chunks=chunks if shape else None,
                                         maxshape=maxshape, fillvalue=fill_value,
                                         compression="gzip" if shape else None, compression_opts=1 if shape else None)
        else:
            # zarr wants "auto" rather than None for a 0-d array's chunks
            array = group.create_array(leaf, shape=shape, dtype=dtype, chunks=chunks if chunks else "auto",
                                       fill_value=fill_value, config=_EVERY_CHUNK_CONFIG)
        with self._writing():
            if data is not None and data.size:
                array[...] = data
            elif data is None and not self.hdf5 and math.prod(shape):
                array[...] = fill_value  # every chunk on disk (EVERY_CHUNK), of fill values
        return array

    def append(self, name: str, data) -> int:
        """Append ``data`` along axis 0 of array ``name``; return the new length. Every chunk
        is written, one of fill values too (:data:`EVERY_CHUNK`)."""
        array = self[name]
        if not self.hdf5:
            array = array.with_config(_EVERY_CHUNK_CONFIG)
        data = np.asarray(data, dtype=array.dtype)
        start = array.shape[0]
        new_shape = (start + data.shape[0],) + tuple(array.shape[1:])
        with self._writing():
            array.resize(new_shape)
            array[start:] = data
        return new_shape[0]

    @contextlib.contextmanager
    def _writing(self):
        """Lift the store's ``strict`` (:class:`_ChunkStore`) for a write: one that fills part
        of a new chunk reads it first, and finds it absent."""
        store = None if self.hdf5 else self._root.store
        strict = bool(getattr(store, "strict", False))
        if strict:
            store.strict = False
        try:
            yield
        finally:
            if strict:
                store.strict = True

    def set_attrs(self, **attrs) -> None:
        """Set root attributes together, a commit point: on Zarr one atomic rewrite of the
        root's metadata (never one of them without the others), on HDF5 flushed to the file
        (a killed process keeps what was set; HDF5 has no journal, so a kill during a write
        may still damage the file, which Zarr's file-per-chunk layout rules out)."""
        encoded = {key: _encode_attr(value, self.hdf5) for key, value in attrs.items()}
        if self.hdf5:
            for key, value in encoded.items():
                self._root.attrs[key] = value
            self._root.flush()
        else:
            self._root.update_attributes(encoded)

    def set_group_attrs(self, name: str, **attrs) -> None:
        group = self._root.require_group(name)
        for key, value in attrs.items():
            group.attrs[key] = _encode_attr(value, self.hdf5)

    def close(self) -> None:
        if self.hdf5:
            self._root.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _open_root(path: Path, mode: str, hdf5: bool):
    if hdf5:
        import h5py

        return h5py.File(path, {"r": "r", "a": "r+", "w": "w"}[mode]), True
    import zarr

    if mode == "w":
        return zarr.open_group(store=str(path), mode="w", zarr_format=3), False
    store = _chunk_store_class()(path, read_only=(mode == "r"))
    root = zarr.open_group(store=store, mode={"r": "r", "a": "r+"}[mode])
    store.strict = bool(root.attrs.get(EVERY_CHUNK))
    return root, False


def _not_a_zarr_store(path: Path) -> str | None:
    """What ``path`` is, when plainly something other than a Zarr store (which a folder with
    a ``zarr.json`` or ``.zgroup`` is): "a file", "a scene directory", "a folder of scenes"."""
    if path.is_file():
        with open(path, "rb") as handle:
            if handle.read(8) == b"\x89HDF\r\n\x1a\n":
                return None  # HDF5 under another name: left to the backends' own message
        if path.suffix == ".pt":
            return "a model checkpoint (a command that takes one has --model)"
        return "a file" + (" (JSON)" if path.name.endswith((".json", ".json.gz")) else "")
    if (path / "zarr.json").exists() or (path / ".zgroup").exists() or (path / ".zarray").exists():
        return None
    from navkit.scene.io import SCENE_JSON, is_scene_folder  # (scene.io builds on this module)

    if (path / SCENE_JSON).is_file():
        return "a scene directory"
    if is_scene_folder(path):
        return "a folder of scenes"
    if (path / "table1.json").is_file():
        return "a report folder (navkit report wrote it: its table is table1.md)"
    children = [child for child in path.iterdir() if not child.name.startswith(".")]
    if any((child / "run.json").is_file() for child in children if child.is_dir()):
        return (f"a folder of eval runs (navkit inspect {path}/RUN for one; navkit report {path}/*/summary.json "
                "tabulates them)")
    if any(child.name.endswith(ARTIFACT_SUFFIXES) for child in children):
        return f"a folder of artifacts (give them one by one, e.g. {path}/*.zarr)"
    if path.suffix == ".zarr":
        return None  # a store without its metadata: left to the damaged-store message
    return "a folder"


def open_artifact(path, kind=None, *, mode: str = "r") -> Artifact:
    """Open an existing artifact, checking that it is a finished navkit artifact of ``kind``.

    ``kind`` may be a string or a tuple of accepted kinds. ``mode`` is ``"r"`` or ``"a"``
    (append in place, used by stages that resume).
    """
    path = Path(path)
    if not path.exists():
        raise ArtifactError(f"{path} does not exist; check the path or run the stage that writes it")
    if not is_hdf5(path):
        what = _not_a_zarr_store(path)
        if what:
            raise ArtifactError(f"{path} is {what}, not a navkit artifact (a .zarr folder or an .h5 file); "
                                "check the path")
    try:
        root, hdf5 = _open_root(path, mode, is_hdf5(path))
    except Exception as exc:  # the backends raise many types for damaged stores
        raise ArtifactError(f"{path} cannot be read as {'HDF5' if is_hdf5(path) else 'Zarr'} ({exc.__class__.__name__}: {exc}); "
                            "it is damaged or not a navkit artifact, regenerate it") from None
    artifact = Artifact(path, root, hdf5, writable=(mode == "a"))
    found = artifact.kind
    if found is None:
        artifact.close()
        raise ArtifactError(f"{path} is not a navkit artifact (no 'kind' attribute); regenerate it with navkit")
    accepted = (kind,) if isinstance(kind, str) else kind
    if accepted and found not in accepted:
        artifact.close()
        raise ArtifactError(f"{path} is a {found!r} artifact, expected {' or '.join(repr(k) for k in accepted)}")
    version = artifact.attrs.get("schema_version")
    newest = SCHEMA_VERSIONS.get(found)
    if newest is not None and (not isinstance(version, int) or version > newest):
        artifact.close()
        raise ArtifactError(f"{path} has {found} schema version {version}, newer than this navkit reads ({newest}); "
                            "upgrade navkit")
    return artifact


@contextlib.contextmanager
def write_artifact(path, kind: str, *, params: dict | None = None, inputs: list | None = None,
                   overwrite: bool = False) -> Iterator[Artifact]:
    """Create an artifact atomically; yields a writable :class:`Artifact`.

    The identifying attributes are written last, after every array, so a half-written store
    never looks finished even before the final rename.
    """
    if kind not in SCHEMA_VERSIONS:
        raise ValueError(f"unknown artifact kind {kind!r}")
    check_output(path, overwrite, suffixes=ARTIFACT_SUFFIXES, what=f"a {kind} artifact")
    with atomic_path(path, overwrite=overwrite) as tmp:
        root, hdf5 = _open_root(tmp, "w", is_hdf5(path))
        artifact = Artifact(tmp, root, hdf5, writable=True)
        try:
            yield artifact
            artifact.set_attrs(params=params or {}, inputs=inputs or [], navkit_version=__version__,
                               schema_version=SCHEMA_VERSIONS[kind], **({} if hdf5 else {EVERY_CHUNK: True}))
            artifact.set_attrs(kind=kind)
        finally:
            artifact.close()
