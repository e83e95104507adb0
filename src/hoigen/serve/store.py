"""The server's temporary folder: uploaded meshes and generation results, bounded, removed at shutdown.

Nothing a request sends becomes a path: uploads and results are kept under ids made here
(``secrets.token_urlsafe``), looked up in a dict, and a result's files are named from the fixed
pattern ``RESULT_FILE``. The oldest upload or result beyond the limits is forgotten and its folder
removed. A result's files (``hoigen.pipeline.outputs.write_result``: BVH, npz, GLB per sample, and
whatever else that writer writes, such as SMPL-X) are written on the first request for them, not with
the generation: the page gets its motion without waiting for files that it may never download.
"""

from __future__ import annotations

import os
import re
import secrets
import shutil
import threading
import zipfile
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path

from hoigen.io.untrusted import shown

# a result's file names (the run folder's, and the zip of it); a sample's files carry its index
RESULT_FILE = re.compile(
    r"sample_(?P<k>\d{1,4})\.(bvh|npz|glb|smplx\.npz)|object\.obj|summary\.json|viewer\.html|all\.zip"
)
ID = re.compile(r"[A-Za-z0-9_-]{16}")


class NotFound(LookupError):
    """No such upload, result or file (HTTP 404); the message says what there is."""


def new_id() -> str:
    return secrets.token_urlsafe(12)  # 16 characters of ID


@dataclass
class Upload:
    mesh: object
    name: str  # the user's file name, as shown
    folder: Path
    room: tuple | None = None  # an uploaded room: its (Room, Affordances) (``POST /rooms``); None: an object


@dataclass
class StoredResult:
    req: object  # hoigen.pipeline.generate.Request
    res: object  # hoigen.pipeline.generate.Result
    folder: Path
    lock: threading.Lock = field(default_factory=threading.Lock)


class Store:
    """Uploads and results under ``root`` (made here, removed by ``close``)."""

    def __init__(self, root: Path, keep_uploads: int, keep_results: int):
        self.root = root
        (root / "uploads").mkdir(parents=True)
        (root / "results").mkdir()
        self.keep_uploads, self.keep_results = keep_uploads, keep_results
        self.uploads: OrderedDict[str, Upload] = OrderedDict()
        self.results: OrderedDict[str, StoredResult] = OrderedDict()
        self._lock = threading.Lock()  # the dicts are changed from the event loop and the file thread

    def upload_folder(self) -> tuple[str, Path]:
        """A fresh id and its empty folder for an upload being received."""
        uid = new_id()
        folder = self.root / "uploads" / uid
        folder.mkdir()
        return uid, folder

    def add_upload(self, uid: str, upload: Upload) -> None:
        with self._lock:
            self.uploads[uid] = upload
            dropped = self._trim(self.uploads, self.keep_uploads)
        for old in dropped:
            shutil.rmtree(old.folder, ignore_errors=True)

    def add_result(self, req, res) -> tuple[str, list[StoredResult]]:
        """Keep a result; its id, and the oldest results it pushed out (for ``discard``)."""
        rid = new_id()
        with self._lock:
            self.results[rid] = StoredResult(req, res, self.root / "results" / rid)
            return rid, self._trim(self.results, self.keep_results)

    @staticmethod
    def discard(dropped: list[StoredResult]) -> None:
        """Remove the files of forgotten results (blocking: waits for a write in progress)."""
        for old in dropped:
            with old.lock:
                shutil.rmtree(old.folder, ignore_errors=True)
                _remove(old.folder.with_suffix(".zip"))

    @staticmethod
    def _trim(items: OrderedDict, keep: int) -> list:
        dropped = []
        while len(items) > keep:
            dropped.append(items.popitem(last=False)[1])
        return dropped

    def result(self, rid: str) -> StoredResult:
        found = self.results.get(rid) if ID.fullmatch(rid) else None
        if found is None:
            raise NotFound(f"no result {shown(rid)} (results are kept for the last {self.keep_results} runs)")
        return found

    def written(self, rid: str) -> list[str]:
        """Write the result's files if not yet (blocking: run it off the event loop); their names."""
        from hoigen.pipeline.outputs import write_result

        entry = self.result(rid)
        with entry.lock:
            self.result(rid)  # not forgotten meanwhile: its folder would outlive it
            if not entry.folder.is_dir():
                write_result(entry.req, entry.res, entry.folder)
            return sorted(p.name for p in entry.folder.iterdir() if RESULT_FILE.fullmatch(p.name))

    def file(self, rid: str, name: str) -> Path:
        """The path of a result's file ``name`` (written first if need be; blocking), or NotFound."""
        entry = self.result(rid)
        m = RESULT_FILE.fullmatch(name)
        if m is None:
            raise NotFound(f"no file {shown(name)}: results hold sample_<k>.bvh/.npz/.glb/.smplx.npz, "
                           "object.obj, summary.json, viewer.html and all.zip")  # fmt: skip
        if m["k"] is not None and int(m["k"]) >= len(entry.res.sequences):
            raise NotFound(f"no sample {int(m['k'])}: this result has {len(entry.res.sequences)}")
        names = self.written(rid)
        if name == "all.zip":
            return self._zip(entry, names)
        if name not in names:
            raise NotFound(f"this result has no {name}" + (
                " (this hoigen writes no SMPL-X files)" if name.endswith(".smplx.npz") else ""))  # fmt: skip
        return entry.folder / name

    @staticmethod
    def _zip(entry: StoredResult, names: list[str]) -> Path:
        """The result's files as one zip beside its folder, made once (temporary name, then renamed)."""
        out = entry.folder.with_suffix(".zip")
        with entry.lock:
            if not out.exists():
                tmp = out.with_suffix(f".zip.tmp-{os.getpid()}")
                try:
                    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as z:
                        for n in names:
                            z.write(entry.folder / n, n)
                    os.replace(tmp, out)
                finally:
                    _remove(tmp)
        return out

    def close(self) -> None:
        shutil.rmtree(self.root, ignore_errors=True)


def _remove(path: Path) -> None:
    try:
        path.unlink()
    except FileNotFoundError:
        pass
