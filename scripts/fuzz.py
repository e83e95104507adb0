"""Fuzz every reader of untrusted input: mutations of real files, counted per family.

Usage: ``python scripts/fuzz.py N [--families bvh,mesh,...] [--seed S] [--keep DIR]`` (or
``scripts/fuzz.sh N``): N inputs per family, then a table of what happened to them; the exit code
is 1 when anything crashed (an exception other than HoigenError, or a 5xx from the server), hung
(past ``--hang-seconds``), left an output behind, or wrote to stderr or warned on the way (through
the CLI that would be a second line beside the one error).

Families, each seeded from real files (made by the code, or the bundled room):

- ``bvh``: a BVH file read, mapped to the body and made a start pose (``start_pose_features``);
- ``mesh``: an OBJ / PLY / STL / GLB file loaded and checked as a request's object;
- ``scene``: a JSON or GLB scene file read, built into a request and checked, then prepared (the
  checks that need the objects' fields: seats, paths, overlaps);
- ``jobs``: a jobs file run up to where the weights would load (``run_jobs``, weights stubbed);
- ``request``: the request builder (``build_request``) on fields parsed by plain ``json.loads``
  (NaN, Infinity and long integers reach it), on the bundled chair;
- ``http-body``: ``POST /generate`` bodies through the real app (generation stubbed);
- ``upload``: ``POST /objects`` bodies and file names through the real app.

A mutation is one to three byte edits (bit flips, spans cut, copied or inserted, numbers swapped
for hostile ones, truncation, a nesting bomb) or, for JSON, a value somewhere in the document
replaced by a hostile one (wrong types, huge or tiny numbers, NaN, NUL bytes, long names, ...).
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import io
import json
import os
import random
import re
import shutil
import signal
import sys
import tempfile
import time
import traceback
import warnings
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
ROOM = REPO / "src" / "hoigen" / "assets" / "room"
SAMP = Path(os.environ.get("HOIGEN_DATA", REPO.parent / "shared" / "data")) / "samp"
FAMILIES = ("bvh", "mesh", "scene", "jobs", "request", "http-body", "upload")

# numbers that broke, or could break, a reader: past float range, denormal, past int parsing, NaN
HOSTILE_NUMBERS = [
    b"1e400", b"-1e400", b"1e-320", b"1e300", b"-1e300", b"NaN", b"Infinity", b"-0", b"0", b"-1",
    b"1" + b"0" * 400, b"7" * 5000, b"18446744073709551616", b"9223372036854775808", b"1e", b".",
    b"0x10", b"1_000", b"4294967296", b"-2147483649", b"3.4e38", b"2.2250738585072014e-308",
]  # fmt: skip
HOSTILE_BYTES = [
    b"\x00", b"\n", b"\r\n", b"\xff\xfe", b"\xed\xa0\x80", b'"', b"\\", b"{", b"}", b"[", b"]", b",", b":",
    b" ", b"\t", b"#", b"/", b"..", b"ROOT", b"JOINT", b"End Site", b"MOTION", b"Frames: 99999999",
    b"CHANNELS 6", b"OFFSET", b"v ", b"f ", b"vt ", b"solid", b"endsolid", b"facet", b"ply", b"element",
    b"glTF", b"\x00" * 64, b"x" * 300,
]  # fmt: skip
# JSON values to put anywhere in a document: wrong types, out of range, paths that no file has
HOSTILE_VALUES = [
    None, True, False, 0, -1, 1, 0.5, 2**63, 2**64, 2**64 - 1, 1e300, -1e300, 1e-320, 1e308,
    float("nan"), float("inf"), "", "x", "x" * 300, "a\x00b", "a\nb", "\ud800", "../../etc/passwd",
    "/etc/passwd", "/dev/zero", "sit", "lie", "none", "auto", "chair", "0,0,0", "1e400,0,0", "nan,1,1",
    [], {}, [1, 2], [1, 2, 3], [1, 2, 3, 4], [1, 2, 3, 4, 5], ["sit"], {"a": 1}, [[1, 2, 3]],
    ["sit:chair"], ["lie:bed", "sit:sofa"], {"action": "sit", "object": "chair"}, [None, None, None],
    "\u202e", "é" * 200, ["x" * 300], "sit:" + "x" * 300,
]  # fmt: skip
HOSTILE_NAMES = ["a\x00b.obj", "x" * 255 + ".obj", "../../etc/passwd.obj", "con.obj", "\u202e.obj",
                 "noext", ".obj", "a.OBJ", "a\nb.ply", "é" * 100 + ".stl", "", "/", "a.obj/"]  # fmt: skip
RAW_MARKER = "__RAW_TEXT__"  # a string replaced after dumping by text json.dumps cannot write
RAW_VALUES = ["[" * 100_000 + "]" * 100_000, "7" * 5000, "1" + "0" * 400, "1e400", "NaN", "-Infinity"]
NUMBER = re.compile(rb"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")


class Hang(Exception):
    """An input that took longer than the family's time limit."""


class ReachedWeights(Exception):
    """A jobs file got past every check to where the weights load: accepted."""


# ------------------------------------------------------------------------------------ mutations


def mutate_bytes(data: bytes, rng: random.Random) -> bytes:
    """One to three byte-level edits of ``data``."""
    b = bytearray(data)
    for _ in range(rng.choice((1, 1, 1, 2, 3))):  # mostly one edit: the rest of the file stays valid
        op = rng.randrange(8)
        at = rng.randrange(len(b) + 1)
        if op == 0 and b:  # flip a bit
            i = min(at, len(b) - 1)
            b[i] ^= 1 << rng.randrange(8)
        elif op == 1:  # cut a span
            del b[at : at + rng.choice((1, 2, 8, 64, 1024))]
        elif op == 2:  # insert a hostile token
            b[at:at] = rng.choice(HOSTILE_BYTES)
        elif op == 3 and b:  # copy a span elsewhere
            span = bytes(b[at : at + rng.choice((4, 32, 512))])
            j = rng.randrange(len(b) + 1)
            b[j:j] = span * rng.choice((1, 2, 50))
        elif op == 4:  # a number swapped for a hostile one
            numbers = list(NUMBER.finditer(bytes(b)))
            if numbers:
                m = rng.choice(numbers)
                b[m.start() : m.end()] = rng.choice(HOSTILE_NUMBERS)
        elif op == 5:  # truncate
            del b[at:]
        elif op == 6:  # a nesting bomb
            depth = rng.choice((70, 1000, 100_000))
            b[at:at] = rng.choice((b"[", b"{", b'{"a":[')) * depth
        else:  # random bytes
            b[at:at] = bytes(rng.randrange(256) for _ in range(rng.choice((1, 4, 16))))
    return bytes(b)


def _nodes(doc, path=()):
    """Every (path, value) of a JSON document, the root included."""
    out, todo = [], [(path, doc)]
    while todo:
        p, v = todo.pop()
        out.append((p, v))
        if isinstance(v, dict):
            todo.extend(((*p, k), x) for k, x in v.items())
        elif isinstance(v, list):
            todo.extend(((*p, i), x) for i, x in enumerate(v))
    return out


def mutate_json(doc, rng: random.Random) -> bytes:
    """``doc`` with one to three values replaced (or keys added or removed), as JSON text."""
    doc = json.loads(json.dumps(doc))
    raw = None
    for _ in range(rng.choice((1, 1, 1, 2, 3))):
        nodes = _nodes(doc)
        path, old = rng.choice(nodes)
        roll = rng.random()
        if roll < 0.05:
            raw = rng.choice(RAW_VALUES)
            value = RAW_MARKER
        elif roll < 0.35 and isinstance(old, int | float) and not isinstance(old, bool):
            # a near miss: the same number scaled, negated or shifted, often still in range
            value = rng.choice((old * 10 ** rng.randint(-3, 3), -old, old + rng.choice((-1, 1)), old / 3))
        elif roll < 0.45:
            value = copy.deepcopy(rng.choice([v for _, v in nodes]))  # one of its own values, elsewhere
        else:
            value = copy.deepcopy(rng.choice(HOSTILE_VALUES))  # never the shared constant itself
        if not path:
            doc = value
            continue
        parent = doc
        for k in path[:-1]:
            parent = parent[k]
        if isinstance(parent, dict) and rng.random() < 0.15:
            if rng.random() < 0.5:
                parent.pop(path[-1], None)
            else:
                parent[rng.choice(("colour", "id", "scene", "object", "tasks", "seed", ""))] = value
        else:
            parent[path[-1]] = value
    text = json.dumps(doc, ensure_ascii=rng.random() < 0.5)
    if raw is not None:
        text = text.replace(json.dumps(RAW_MARKER), raw, 1)
    return text.encode("utf-8", "surrogatepass")


# ---------------------------------------------------------------------------------------- seeds


def tiny_bvh_text() -> bytes:
    """A real two-frame BVH of the body skeleton, written by the exporter."""
    from hoigen.data.skeleton import body_motion_to_bvh
    from hoigen.io.bvh import write_bvh

    with np.load(REPO / "src" / "hoigen" / "assets" / "skeleton.npz") as d:
        offsets = d["offsets"]
    rot = np.broadcast_to(np.eye(3), (2, 22, 3, 3))
    with tempfile.TemporaryDirectory() as tmp:
        bvh = body_motion_to_bvh(np.array([[0, 0.9, 0]] * 2), rot, offsets, 30.0)
        return write_bvh(Path(tmp) / "t.bvh", bvh).read_bytes()


def samp_bvh_text(frames: int = 3) -> bytes | None:
    """The first ``frames`` frames of a real SAMP clip, when ../shared holds them."""
    clips = sorted(SAMP.glob("*/motion.bvh"))[:1] if SAMP.is_dir() else []
    if not clips:
        return None
    text = clips[0].read_bytes()
    head, _, motion = text.partition(b"MOTION")
    rows = motion.split(b"\n")
    body = [r for r in rows[3:] if r.strip()][:frames]
    return head + b"MOTION\nFrames: %d\n" % len(body) + rows[2] + b"\n" + b"\n".join(body) + b"\n"


def samp_mesh_bytes(most: int = 64_000) -> bytes | None:
    """The smallest SAMP clip's object OBJ (a scanned armchair, 15 kB), when ../shared holds them."""
    meshes = sorted(SAMP.glob("*/object.obj"), key=lambda p: (p.stat().st_size, p)) if SAMP.is_dir() else []
    return meshes[0].read_bytes() if meshes and meshes[0].stat().st_size <= most else None


def mesh_seeds() -> list[tuple[str, bytes]]:
    """(suffix, bytes) of small real meshes: the room's chair OBJ, a stool as PLY, STL and GLB, and
    a SAMP object OBJ where the data is."""
    from hoigen.geometry import furniture

    stool = furniture.stool()[0].to_trimesh()
    out = [(".obj", (ROOM / "meshes" / "chair.obj").read_bytes())]
    for kind in ("ply", "stl", "glb"):
        out.append((f".{kind}", stool.export(file_type=kind)))
    samp = samp_mesh_bytes()
    if samp is not None:
        out.append((".obj", samp))
    return out


def room_doc() -> dict:
    return json.loads((ROOM / "room.json").read_text())


def room_glb() -> bytes:
    """The bundled room as a GLB scene: one named node per object, walls left out."""
    import trimesh

    from hoigen.io.mesh import load_mesh, placement_matrix

    scene = trimesh.Scene()
    for o in room_doc()["objects"][:3]:
        scene.add_geometry(load_mesh(ROOM / o["mesh"]), node_name=o["name"], geom_name=o["name"],
                           transform=placement_matrix(*o["placement"]))  # fmt: skip
    return scene.export(file_type="glb")


# ------------------------------------------------------------------------------------- families


@dataclass
class Family:
    """One reader: its seeds and how one input is tried in a scratch folder ``work``.

    ``attempt(data, work, variant)`` returns "accepted" or "clean" (a HoigenError or a 4xx) and
    raises on a crash; ``leftover(work)`` names what a refused input left behind (None: nothing).
    """

    name: str
    seeds: list[tuple[str, object]]  # (variant, seed: bytes, or a JSON document to mutate as such)
    attempt: Callable[[bytes, Path, str], str]
    setup: Callable[[Path], None] = lambda work: None
    leftover: Callable[[Path], str | None] = lambda work: None
    close: Callable[[], None] = lambda: None
    json_only: bool = False  # JSON seeds mutated as documents only (not as bytes)


def _clean(call) -> str:
    from hoigen.errors import HoigenError

    try:
        call()
    except HoigenError as e:
        if "\n" in str(e):
            raise AssertionError(f"a HoigenError of {len(str(e).splitlines())} lines") from e
        return "clean"
    return "accepted"


def _room_folder(work: Path) -> None:
    (work / "meshes").symlink_to(ROOM / "meshes")
    (work / "chair.obj").symlink_to(ROOM / "meshes" / "chair.obj")


def _new_entries(work: Path, kept: set[str]) -> str | None:
    extra = sorted({p.name for p in work.iterdir()} - kept)
    return ", ".join(extra) if extra else None


def bvh_family() -> Family:
    from hoigen.pipeline.request import start_pose_features

    seeds = [("tiny", tiny_bvh_text())]
    samp = samp_bvh_text()
    if samp is not None:
        seeds.append(("samp", samp))

    def attempt(data, work, variant):
        path = work / "in.bvh"
        path.write_bytes(data)

        def run():  # an accepted start pose must be one the sampler can take
            if not np.isfinite(start_pose_features(path)).all():
                raise AssertionError("a start pose accepted with non-finite features")

        return _clean(run)

    return Family("bvh", seeds, attempt, leftover=lambda w: _new_entries(w, {"in.bvh"}))


def mesh_family() -> Family:
    from hoigen.io.mesh import load_mesh
    from hoigen.pipeline.request import new_request, one_object

    def attempt(data, work, suffix):
        path = work / f"in{suffix}"
        path.write_bytes(data)

        def run():  # loaded, then checked as a request's one object (its size, the start's distance)
            mesh = load_mesh(path)
            new_request(one_object(mesh, np.eye(4), "sit", path.name), start=(0.0, 2.0, 180.0))

        return _clean(run)

    names = {f"in{s}" for s, _ in mesh_seeds()}
    return Family("mesh", mesh_seeds(), attempt, leftover=lambda w: _new_entries(w, names))


def scene_family() -> Family:
    from hoigen.pipeline.generate import prepare
    from hoigen.pipeline.request import build_request

    def attempt(data, work, suffix):
        path = work / f"in{suffix}"
        path.write_bytes(data)
        # read, built and checked, then the checks that need geometry (the room's fields, its paths)
        return _clean(lambda: prepare(build_request({"scene": str(path)})))

    seeds = [(".json", room_doc()), (".glb", room_glb())]
    kept = {"in.json", "in.glb", "meshes", "chair.obj"}
    return Family("scene", seeds, attempt, setup=_room_folder, leftover=lambda w: _new_entries(w, kept))


def jobs_family() -> Family:
    import hoigen.models.weights as weights_module
    from hoigen.pipeline.jobs import run_jobs

    real_load = weights_module.load_weights

    def reached(*args, **kwargs):
        raise ReachedWeights

    def attempt(data, work, variant):
        path = work / "jobs.jsonl"
        path.write_bytes(data)
        weights_module.load_weights = reached
        try:
            return _clean(lambda: run_jobs(path, work / "out", progress=False))
        except ReachedWeights:
            return "accepted"
        finally:
            weights_module.load_weights = real_load

    def setup(work):
        _room_folder(work)
        (work / "room.json").symlink_to(ROOM / "room.json")
        (work / "pose.bvh").write_bytes(tiny_bvh_text())

    line = {"id": "a", "object": "chair.obj", "placement": [0.5, 0, 30, 1], "action": "sit",
            "start": [0, 3, 180], "end": [2, 2, 60], "samples": 1, "seed": 7, "steps": 2,
            "hold_seconds": 1.5, "milestone_guidance": 0.5, "start_pose": "pose.bvh"}  # fmt: skip
    scene = {"id": "s", "scene": "room.json", "tasks": ["sit:chair", "lie:bed"], "seed": 3}
    kept = {"jobs.jsonl", "meshes", "chair.obj", "room.json", "pose.bvh"}
    return Family("jobs", [("object", line), ("scene", scene)], attempt, setup=setup,
                  leftover=lambda w: _new_entries(w, kept))  # fmt: skip


def request_family() -> Family:
    import json as plain_json

    from hoigen.geometry import furniture
    from hoigen.pipeline.request import build_request

    chair = (furniture.chair()[0], "bundled chair")

    def attempt(data, work, variant):
        try:  # the builder takes Python values: here NaN, Infinity and 5,000-digit integers too
            fields = plain_json.loads(data)
        except (ValueError, RecursionError):
            return "clean"  # no JSON at all: refused before any builder (the other families' loader)
        if not isinstance(fields, dict):
            fields = {"object": fields}

        def run():  # an accepted request holds only finite numbers in range
            req = build_request(fields, base=work, mesh=None if "object" in fields else chair)
            plain = [*req.start, *(req.end or ()), *(req.goal or ()), req.hold_seconds]
            if not (all(map(np.isfinite, plain)) and np.isfinite(req.scene.objects[0].placement).all()):
                raise AssertionError(f"a request accepted with non-finite numbers: {plain}")
            if not (0 <= req.sampling.seed < 2**64 and 1 <= req.sampling.steps <= 1000):
                raise AssertionError(f"a request accepted with {req.sampling}")

        return _clean(run)

    fields = {"placement": [0.5, 0, 30, 1], "action": "sit", "start": [0, 3, 180], "end": [2, 2, 60],
              "samples": 2, "seed": 7, "steps": 2, "hold_seconds": 1.5, "milestone_guidance": 0.5,
              "walk_speeds": [0.8, 1.6], "goal_source": "geometric", "foot_cleanup": False,
              "precision": "fp32", "redraws": 1, "up_axis": "y", "goal": [0.1, 0.5, 0.2, 180]}  # fmt: skip
    return Family("request", [("fields", fields), ("object", {"object": "chair.obj", "seed": 1})], attempt,
                  setup=_room_folder, json_only=True)  # fmt: skip


class _App:
    """The real app, its Server made without weights or warm-up (``generate`` stubbed: the fuzz is
    of what comes before it), driven in process."""

    def __init__(self):
        from fastapi.testclient import TestClient

        from hoigen.pipeline.generate import prepare
        from hoigen.serve.app import Limits, Server, create_app

        app = create_app(None)
        self.server = Server(None, Limits(), threads=1)

        def checked_only(req, oid, t0):  # the checks a generation runs first, then no motion
            prepare(req)
            return b"{}"

        self.server.generate = checked_only
        app.state.server = self.server
        self.client = TestClient(app, raise_server_exceptions=False)

    def stored(self) -> tuple[int, int]:
        uploads = self.server.store.root / "uploads"
        return len(self.server.store.results), len(list(uploads.iterdir()))

    def answer(self, r) -> str:
        if r.status_code >= 500 and r.status_code != 503:
            raise AssertionError(f"HTTP {r.status_code}: {r.text[:200]}")
        if r.status_code >= 400:
            message = r.json()["error"]
            if not isinstance(message, str) or "\n" in message:
                raise AssertionError(f"HTTP {r.status_code} with error {message!r:.100}")
            return "clean"
        return "accepted"

    def close(self):
        self.client.close()
        self.server.close()


def http_body_family(app: _App) -> Family:
    from hoigen.serve.scenes import room

    before = {}

    def attempt(data, work, variant):
        before["stored"] = app.stored()
        return app.answer(app.client.post("/generate", content=data))

    def leftover(work):
        return None if app.stored() == before["stored"] else f"stored {app.stored()}"

    quick = {"object": "chair", "samples": 1, "start": [0.3, 2.2, 190], "hold_seconds": 0, "seed": 5}
    scene = {"scene": room(), "samples": 1, "hold_seconds": 0}
    everything = {**quick, "placement": [0.2, 0.1, 20, 1.1], "end": [2, 2, 0], "steps": 3,
                  "goal_source": "geometric", "foot_cleanup": False, "milestone_guidance": 0.7,
                  "precision": "fp32"}  # fmt: skip
    return Family("http-body", [("quick", quick), ("scene", scene), ("all", everything)], attempt,
                  leftover=leftover)  # fmt: skip


def upload_family(app: _App) -> Family:
    before = {}

    def attempt(data, work, suffix):
        before["stored"] = app.stored()
        name = "upload" + suffix
        if zlib.crc32(data) % 8 == 0:  # an eighth of the inputs carry a hostile file name instead
            name = HOSTILE_NAMES[zlib.crc32(data) // 8 % len(HOSTILE_NAMES)]
        state = app.answer(app.client.post("/objects", params={"name": name}, content=data))
        if state == "clean":
            before["refused"] = True
        return state

    def leftover(work):
        results, uploads = app.stored()
        if before.pop("refused", False) and uploads > before["stored"][1]:
            return f"{uploads - before['stored'][1]} upload folder(s) of a refused upload"
        if uploads > app.server.limits.keep_uploads:
            return f"{uploads} upload folders, past the {app.server.limits.keep_uploads} kept"
        return None

    return Family("upload", mesh_seeds(), attempt, leftover=leftover)


# -------------------------------------------------------------------------------------- running


@dataclass
class Tally:
    family: str
    tried: int = 0
    accepted: int = 0
    clean: int = 0
    crash: int = 0
    hang: int = 0
    leftover: int = 0
    noise: int = 0  # inputs during which a reader wrote to stderr or warned (the CLI's line is its only one)
    seconds: float = 0.0
    findings: list[str] = field(default_factory=list)  # the first few crashes, hangs and leftovers


@contextlib.contextmanager
def _time_limit(seconds: float):
    def ring(signum, frame):
        raise Hang(f"past {seconds:g} s")

    old = signal.signal(signal.SIGALRM, ring)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def _input(seed, rng: random.Random, json_only: bool = False) -> bytes:
    if isinstance(seed, bytes):
        return mutate_bytes(seed, rng)
    if json_only or rng.random() < 0.7:
        return mutate_json(seed, rng)
    return mutate_bytes(json.dumps(seed).encode(), rng)


def run_family(family: Family, n: int, seed: int = 0, hang_seconds: float = 10.0, keep=None) -> Tally:
    """Try ``n`` mutated inputs of ``family``; what became of them."""
    rng = random.Random(f"{family.name}:{seed}")
    tally = Tally(family.name)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix=f"hoigen-fuzz-{family.name}-") as tmp:
        work = Path(tmp)
        family.setup(work)
        for i in range(n):
            variant, base = family.seeds[i % len(family.seeds)]
            data = _input(base, rng, family.json_only)
            tally.tried += 1
            problem = None
            try:
                err = io.StringIO()
                with (
                    _time_limit(hang_seconds),
                    contextlib.redirect_stderr(err),
                    warnings.catch_warnings(record=True) as caught,
                ):
                    warnings.simplefilter("always")
                    state = family.attempt(data, work, variant)
                setattr(tally, state, getattr(tally, state) + 1)
                # the CLI's error is its one stderr line: a reader's own warning or log line would be a second
                noise = err.getvalue().strip() or "\n".join(str(w.message) for w in caught)
                if noise:
                    tally.noise += 1
                    problem = f"wrote to stderr: {noise[:160]!r}"
                gone = family.leftover(work)
                if gone:
                    tally.leftover += 1
                    problem = f"left {gone}"
            except Hang as e:
                tally.hang += 1
                problem = f"hang: {e}"
            except Exception as e:  # noqa: BLE001  (what the fuzz is for)
                tally.crash += 1
                where = traceback.extract_tb(e.__traceback__)[-1]
                at = f"{Path(where.filename).name}:{where.lineno}"
                problem = f"{type(e).__name__}: {str(e)[:160]!r} at {at}"
            if problem is not None:
                if len(tally.findings) < 20:
                    tally.findings.append(f"input {i} ({variant}): {problem}")
                if keep is not None:
                    (keep / family.name).mkdir(parents=True, exist_ok=True)
                    (keep / family.name / f"{i}-{variant}.bin").write_bytes(data)
            for p in work.glob("out*"):  # a refused job's folder, counted above; the next starts clean
                shutil.rmtree(p, ignore_errors=True)
    family.close()
    tally.seconds = time.perf_counter() - t0
    return tally


def make_family(name: str, app: _App | None = None) -> Family:
    if name in ("http-body", "upload"):
        return (http_body_family if name == "http-body" else upload_family)(app)
    makers = {"bvh": bvh_family, "mesh": mesh_family, "scene": scene_family, "jobs": jobs_family,
              "request": request_family}  # fmt: skip
    return makers[name]()


def table(tallies: list[Tally]) -> str:
    head = (
        "| family | tried | accepted | clean error | crash | hang | outputs left | stderr noise | seconds "
        "| per s |"
    )
    rows = [head, "|---|---|---|---|---|---|---|---|---|---|"]
    for t in tallies:
        rate = t.tried / t.seconds if t.seconds else 0.0
        rows.append(f"| {t.family} | {t.tried:,} | {t.accepted:,} | {t.clean:,} | {t.crash} | {t.hang} | "
                    f"{t.leftover} | {t.noise} | {t.seconds:.0f} | {rate:.0f} |")  # fmt: skip
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("n", type=int, help="inputs per family")
    p.add_argument("--families", default=",".join(FAMILIES), help=f"comma-separated: {', '.join(FAMILIES)}")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--hang-seconds", type=float, default=10.0)
    p.add_argument("--keep", type=Path, default=None, help="write each crashing or hanging input here")
    args = p.parse_args(argv)
    names = [f for f in args.families.split(",") if f]
    unknown = sorted(set(names) - set(FAMILIES))
    if unknown:
        p.error(f"unknown families {', '.join(unknown)}")
    os.environ.setdefault("HOIGEN_CACHE", tempfile.mkdtemp(prefix="hoigen-fuzz-cache-"))
    app = _App() if {"http-body", "upload"} & set(names) else None
    tallies = []
    try:
        for name in names:
            tally = run_family(make_family(name, app), args.n, args.seed, args.hang_seconds, args.keep)
            tallies.append(tally)
            print(f"{name}: {tally.tried:,} in {tally.seconds:.0f} s", file=sys.stderr, flush=True)
            for f in tally.findings:
                print(f"  {name}: {f}", file=sys.stderr, flush=True)
    finally:
        if app is not None:
            app.close()
    print(table(tallies))
    return 1 if any(t.crash or t.hang or t.leftover or t.noise for t in tallies) else 0


if __name__ == "__main__":
    sys.exit(main())
