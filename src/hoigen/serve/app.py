"""The HTTP side of ``hoigen serve``: the page, the API, and validation as the CLI's.

The API (OpenAPI schema at ``/openapi.json``; no docs page, which would load from a CDN):

- ``POST /objects?name=FILE.obj`` with the mesh file as the body: upload a mesh (OBJ, PLY, STL, GLB);
  answers its ``id`` and its triangles for drawing.
- ``POST /generate`` with a JSON object of the request fields of ``hoigen.pipeline.request`` (the
  CLI's options: ``placement``, ``start``, ``end``, ``samples``, ``seed``, ``steps``, ...; ``object``
  is a bundled object's name or an upload's id; or ``scene``, several of them placed, with walls,
  and ``tasks``: ``hoigen.serve.scenes``). Answers the motion at once (joint positions in
  millimetres, the viewer's format), its ``id`` and the seconds taken.
- ``GET /results/{id}``: the names of its files (written on this first ask); ``GET
  /results/{id}/{file}``: ``sample_<k>.bvh`` / ``.npz`` / ``.glb`` / ``.smplx.npz`` (where written),
  ``object.obj``, ``summary.json``, ``viewer.html`` or ``all.zip``.
- ``POST /rooms?name=FILE.ply`` with one room mesh as the body (PLY, OBJ, GLB; any up axis and units,
  unsegmented): its seats and beds found (``hoigen.pipeline.room``); answers its ``id``, what was
  detected, the numbered affordances, a default start and its triangles for drawing. ``POST
  /generate`` with ``room`` (that id) and ``tasks`` (``sit``, ``sit:N``, ``lie@X,Z``) runs in it.
- ``GET /scenes/room``: the bundled room as a ``scene`` for ``POST /generate``.
- ``GET /info``: the bundled objects, the fields, the limits and the queue.

Every problem is ``{"error": "one line"}``: 400 for a bad field, scene, upload or body (the message
of the CLI's checks; JSON bodies are read by ``hoigen.io.untrusted.load_json``, bounded) or an
unknown Host, 403 for a POST from another site's page (``hoigen.serve.origin``), 404 for an unknown
id or file, 405 for a method a path does not take, 413 past a size limit, 503 when the queue is full.
A refused request stores nothing. Anything else is a bug: a 500 with a generic message, its
traceback logged by the server only. A client that goes away mid-body is logged in one line.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import socket
import sys
import tempfile
import time
from collections import OrderedDict
from contextlib import asynccontextmanager
from dataclasses import asdict, dataclass
from pathlib import Path

from fastapi import FastAPI, Query, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse, Response
from starlette.exceptions import HTTPException
from starlette.requests import ClientDisconnect

from hoigen.errors import HoigenError
from hoigen.io.untrusted import load_json, shown
from hoigen.serve.objects import bundled_meshes, display_name, read_upload, upload_suffix
from hoigen.serve.origin import KnownHostsOnly, SameOriginOnly
from hoigen.serve.scenes import room, scene_file
from hoigen.serve.store import NotFound, Store, Upload
from hoigen.serve.work import Busy, Worker

ASSETS = Path(__file__).resolve().parent / "assets"
VIZ_ASSETS = Path(__file__).resolve().parents[1] / "viz" / "assets"
# the page's files: GET /assets/{name} serves these and nothing else
PAGE_FILES = {
    "app.js": ASSETS / "app.js",
    "skeleton.js": VIZ_ASSETS / "skeleton.js",
    "three.module.min.js": VIZ_ASSETS / "three.module.min.js",
}
MEDIA = {
    ".bvh": "text/plain", ".npz": "application/octet-stream", ".glb": "model/gltf-binary",
    ".obj": "text/plain", ".json": "application/json", ".html": "text/html", ".zip": "application/zip",
}  # fmt: skip


@dataclass(frozen=True)
class Limits:
    """What one request may ask of the server."""

    upload_bytes: int = 50 * 2**20
    faces: int = 500_000  # of an uploaded mesh
    samples: int = 8
    steps: int = 50
    frames: int = 3000  # the most a one-object sample can reach (walks of up to 36 s and the hold)
    total_frames: int = 24_000  # the most all samples of a request can reach together (scenes: 2+ tasks)
    scene_objects: int = 16
    scene_faces: int = 1_000_000  # of a scene's objects together
    scene_walls: int = 32
    tasks: int = 8
    redraws: int = 2  # batches drawn again for samples failing a plausibility check
    queue: int = 4  # generations waiting behind the running one
    keep_uploads: int = 16
    keep_results: int = 32
    body_bytes: int = 64 * 2**10  # of a JSON request


# the request fields that name files (the CLI's and a jobs file's), refused by the server; a scene
# comes as the scene itself (a scene file's path is refused by ``scenes.scene_file``)
PATH_FIELDS = {"start_pose": "start-pose BVH"}
# single-object fields that a scene gives per object or per task
NOT_WITH_SCENE = {"object": "its objects name them", "placement": "each object has its own",
                  "action": "each task has its own: tasks [\"sit:NAME\", ...]"}  # fmt: skip
FIELDS_KEPT = 8  # object fields of recent placements (a chair's is 0.5 MB)
LOG = logging.getLogger("hoigen.serve")
INTERNAL = "internal error: the server could not answer this request (the server's log has the details)"


class TooLarge(Exception):
    """A body past its limit (HTTP 413)."""


def default_threads() -> int:
    """Torch threads for generation: all cores but one, which the event loop and downloads keep."""
    return max(1, (os.cpu_count() or 1) - 1)


class Server:
    """What the routes share: weights, objects, store, workers, limits (made at start-up)."""

    def __init__(self, weights, limits: Limits, threads: int | None):
        self.weights, self.limits = weights, limits
        self.bundled = bundled_meshes()
        self.store = Store(Path(tempfile.mkdtemp(prefix="hoigen-serve-")), limits.keep_uploads,
                           limits.keep_results)  # fmt: skip
        self.generation = Worker("hoigen-generate", depth=limits.queue, threads=threads)
        # (object, placement) -> its ObjectField: one who changes the start or the seed keeps the
        # object where it is, and its field is the same; used from the generation thread only
        self.fields: OrderedDict[tuple[str, bytes], object] = OrderedDict()
        self.files = Worker("hoigen-files")

    def close(self) -> None:
        self.generation.close()
        self.files.close()
        self.store.close()

    def mesh(self, oid) -> tuple[object, str]:
        """The mesh named by a request's ``object``: a bundled name or an upload's id."""
        if isinstance(oid, str) and oid in self.bundled:
            return self.bundled[oid], oid
        if isinstance(oid, str) and oid in self.store.uploads and self.store.uploads[oid].room is None:
            up = self.store.uploads[oid]
            return up.mesh, up.name
        raise HoigenError(
            f"object: {shown(oid)} is neither a bundled object ({', '.join(self.bundled)}) nor an upload's "
            f"id (the last {self.limits.keep_uploads} uploads are kept)"
        )

    def build(self, fields):
        """A checked Request from a JSON body, through the CLI's path (``build_request``, whose
        ``check`` takes this server's limits); HoigenError otherwise. The request's mesh
        is the server's object ``fields["object"]``."""
        from hoigen.pipeline.request import Limits as RequestLimits
        from hoigen.pipeline.request import build_request

        if not isinstance(fields, dict):
            raise HoigenError("the body must be a JSON object of request fields (GET /info lists them)")
        for name, what in PATH_FIELDS.items():  # paths on the server's disk: never from a request
            if fields.get(name) is not None:
                raise HoigenError(f"{name}: the server takes no {what} (hoigen generate does)")
        lim = self.limits
        limits = RequestLimits(lim.samples, lim.steps, lim.tasks, lim.frames, lim.total_frames, lim.redraws)
        if fields.get("room") is not None:
            rid = fields["room"]
            up = self.store.uploads.get(rid) if isinstance(rid, str) else None
            if up is None or up.room is None:
                raise HoigenError(
                    f"room: {shown(rid)} is no uploaded room's id (POST /rooms; the last "
                    f"{lim.keep_uploads} uploads are kept)"
                )
            return build_request(fields, room=up.room, limits=limits)
        if fields.get("scene") is not None:
            for name, why in NOT_WITH_SCENE.items():
                if fields.get(name) is not None:
                    raise HoigenError(f"{name}: not with a scene ({why})")
            sf = scene_file(fields["scene"], self.mesh, lim.scene_objects, lim.scene_walls, lim.scene_faces)
            return build_request(fields, scene=sf, limits=limits)
        return build_request(fields, mesh=self.mesh(fields.get("object")), limits=limits)

    def generate(self, req, oid: str, t0: float) -> bytes:
        """Generate (in the generation thread) on the object ``oid``, keep the result, answer the
        page's JSON."""
        from hoigen.pipeline.generate import generate, prepare
        from hoigen.viz.viewer import viewer_data

        queued = time.perf_counter() - t0
        if req.scene.alone:
            key = (oid, req.scene.objects[0].placement.tobytes())
            prepared = prepare(req, self.fields.get(key))
            self.fields[key] = prepared.field
            self.fields.move_to_end(key)
            while len(self.fields) > FIELDS_KEPT:
                self.fields.popitem(last=False)
        else:  # a scene's checks that need geometry; its objects' fields come from the disk cache
            prepared = prepare(req)
        res = generate(req, self.weights, prepared)
        rid, dropped = self.store.add_result(req, res)
        self.store.discard(dropped)
        data = viewer_data(res.sequences)
        data.update(
            id=rid,
            frames=[s.num_frames for s in res.sequences],
            goals=[_goal(g) for g in res.task_goals[0]],
            tasks=[
                {"action": a, "object": n, "goals": [_goal(g) for g in goals]}
                for (a, n), goals in zip(req.tasks, res.task_goals, strict=True)
            ],
            seconds=res.seconds,
            checks=res.checks,
            queued_s=round(queued, 4),
            files=f"/results/{rid}",
        )
        data["server_s"] = round(time.perf_counter() - t0, 4)
        return json.dumps(data, separators=(",", ":")).encode()

    def upload_room(self, path: Path, name: str) -> dict:
        """Read an uploaded room and find its affordances (in the files thread); its page data."""
        from hoigen.geometry.affordances import find_affordances
        from hoigen.geometry.triangle_mesh import TriangleMesh
        from hoigen.io.room import read_room
        from hoigen.pipeline.room import affordance_record, default_start
        from hoigen.viz.viewer import object_data

        shown_name = display_name(name)
        try:
            try:
                room = read_room(path)
                found = find_affordances(room.vertices, room.faces)
            except HoigenError as e:
                raise HoigenError(
                    str(e).replace(str(path), shown_name).replace(path.name, shown_name)
                ) from None
            if len(room.faces) > self.limits.scene_faces:
                raise HoigenError(
                    f"the room has {len(room.faces):,} faces; this server takes at most "
                    f"{self.limits.scene_faces:,}",
                    shown_name,
                )
            if not found.items:
                raise HoigenError("no place to sit or lie found in the room", shown_name)
        except BaseException:
            shutil.rmtree(path.parent, ignore_errors=True)
            raise
        mesh = TriangleMesh(room.vertices, room.faces)
        uid = path.parent.name
        self.store.add_upload(uid, Upload(mesh, shown_name, path.parent, room=(room, found)))
        return {
            "id": uid,
            "name": shown_name,
            "line": room.describe().replace(path.name, shown_name),
            "affordances": [affordance_record(a) for a in found.items],
            "start": list(default_start(found, found.items[0])),
            **object_data(mesh),
        }

    def upload(self, path: Path, name: str) -> dict:
        """Check an upload (in the files thread); its page data."""
        from hoigen.viz.viewer import object_data

        mesh = read_upload(path, name, self.limits.faces)
        self.store.add_upload(path.parent.name, Upload(mesh, display_name(name), path.parent))
        return {"id": path.parent.name, "name": display_name(name), **object_data(mesh)}


async def _receive(request: Request, limit: int, sink) -> int:
    """Stream the body into ``sink`` (a writer), refusing it past ``limit`` bytes; its size."""
    declared = request.headers.get("content-length", "")
    if declared.isascii() and declared.isdigit() and int(declared) > limit:  # "²".isdigit() too
        raise TooLarge(f"the body is {int(declared):,} bytes; this server takes at most {limit:,}")
    size = 0
    async for chunk in request.stream():
        size += len(chunk)
        if size > limit:
            raise TooLarge(f"the body is over {limit:,} bytes, this server's limit")
        sink(chunk)
    return size


def _goal(g) -> dict:
    return {"position": g.position.round(4).tolist(), "source": g.source}


def _error(status: int, message: str, **headers) -> JSONResponse:
    return JSONResponse({"error": message}, status_code=status, headers=headers or None)


class InternalErrors:
    """ASGI middleware: an exception no handler turned into an answer is a bug; it is logged once
    with its traceback, and the client gets a 500 with the generic ``INTERNAL`` message (or, where
    the answer had started, a cut connection), never the traceback."""

    def __init__(self, app):
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        started = False

        async def tracked(message):
            nonlocal started
            started = started or message["type"] == "http.response.start"
            await send(message)

        try:
            await self.app(scope, receive, tracked)
        except Exception:
            LOG.exception("internal error on %s %s", scope["method"], scope["path"])
            if not started:
                await _error(500, INTERNAL)(scope, receive, send)


def _field_doc() -> dict:
    """The JSON schema of POST /generate's body, from the request module's field list."""
    from hoigen.pipeline.request import FIELDS, HOLD_HELP

    numbers = {"type": "array", "items": {"type": "number"}}
    kinds = {
        "object": ({"type": "string"}, "a bundled object (GET /info) or an upload's id (POST /objects)"),
        "placement": (numbers, "x, z, yaw[, scale] of the object on the floor (m, m, degrees)"),
        "action": ({"type": "string", "enum": ["sit", "lie"]}, "sit (default) or lie"),
        "start": (numbers, "x, z, yaw where the person starts (default 0, 3, 180)"),
        "end": ({"anyOf": [numbers, {"type": "string", "enum": ["none"]}]}, "x, z, yaw to walk to after"),
        "goal": (numbers, "explicit pelvis goal x, y, z, yaw instead of finding one"),
        "samples": ({"type": "integer"}, "how many motions (default 3)"),
        "hold_seconds": ({"type": "number"}, HOLD_HELP),
        "up_axis": ({"type": "string", "enum": ["y", "z"]}, "the mesh's up axis (default y; z: a Z-up mesh)"),
        "foot_cleanup": ({"type": "boolean"}, "hold planted feet (default true)"),
        "steps": ({"type": "integer"}, "DDIM steps per stage"),
        "seed": ({"type": "integer"}, "random seed (default 0)"),
    }
    props = {}
    for name in FIELDS:
        schema, text = kinds.get(name, ({}, "as the CLI's option of this name (hoigen generate --help)"))
        props[name] = {**schema, "description": text}
    for name, what in PATH_FIELDS.items():
        props[name]["description"] = f"not taken by the server (a {what} of the CLI)"
    placed = {
        "type": "object",
        "required": ["object"],
        "additionalProperties": False,
        "properties": {
            "name": {"type": "string", "pattern": "^[A-Za-z0-9_.-]{1,64}$", "description": "or object_i"},
            "object": {"type": "string", "description": "a bundled object (GET /info) or an upload's id"},
            "placement": {**numbers, "description": "x, z, yaw[, scale] on the floor (m, m, degrees)"},
        },
    }
    task = {"anyOf": [
        {"type": "string", "pattern": "^(sit|lie):[A-Za-z0-9_.-]+$"},
        {"type": "object", "properties": {"action": {"enum": ["sit", "lie"]}, "object": {"type": "string"}}},
    ]}  # fmt: skip
    props["tasks"] = {"type": "array", "items": task, "description": "with a scene: ACTION:NAME in order"}
    props["scene"] = {
        "type": "object",
        "required": ["objects"],
        "additionalProperties": False,
        "description": "several objects, walls and tasks (README: Scenes; a scene file's JSON whose objects "
        "name the server's objects); instead of object, placement and action; GET /scenes/room is one",
        "properties": {
            "objects": {"type": "array", "items": placed, "minItems": 1},
            "walls": {"type": "array", "items": numbers, "description": "floor segments x0, z0, x1, z1 (m)"},
            "tasks": props["tasks"],
            "start": numbers,
            "end": numbers,
        },
    }
    schema = {
        "type": "object",
        "anyOf": [{"required": ["object"]}, {"required": ["scene"]}],
        "properties": props,
        "additionalProperties": False,
    }
    return {"requestBody": {"required": True, "content": {"application/json": {"schema": schema}}}}


LOOPBACK = ("127.0.0.1", "localhost", "::1", "[::1]")


def create_app(
    weights,
    limits: Limits = Limits(),
    threads: int | None = None,
    announce: str | None = None,
    hosts: list[str] | None = None,
) -> FastAPI:
    """The ASGI app around loaded ``weights`` (``ChainWeights``); one warm-up generation runs when
    it starts, and its temporary folder goes when it stops.

    ``threads``: torch threads for generation (None: torch's default); ``announce``: a line printed
    to stderr once it serves; ``hosts``: the Host headers answered (None: any).
    """

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        from hoigen.pipeline.generate import generate
        from hoigen.pipeline.request import build_request

        t0 = time.perf_counter()
        server = Server(weights, limits, threads)
        app.state.server = server
        try:  # one generation first: torch's first calls are slow, and no user should wait for them
            warm = build_request({"samples": 1}, mesh=(server.bundled["chair"], "chair"))
            await server.generation.run(generate, warm, server.weights)
            if announce:
                print(f"{announce} (ready in {time.perf_counter() - t0:.1f} s)", file=sys.stderr, flush=True)
            yield
        finally:
            server.close()

    app = FastAPI(
        title="hoigen serve",
        summary="Human-object interaction motions: place an object, a start and an end; get the motion.",
        version="1",
        lifespan=lifespan,
        docs_url=None,
        redoc_url=None,
    )

    # another site's page may send POSTs here (they need no permission); refused by their Origin
    app.add_middleware(SameOriginOnly)
    if hosts is not None:
        # a web page elsewhere can point a name of its own at 127.0.0.1 (DNS rebinding) and then
        # read this API as its own origin; its requests carry that name, not ours
        app.add_middleware(KnownHostsOnly, hosts=hosts)
    app.add_middleware(InternalErrors)  # added last: the outermost of these, so it sees every bug
    for add in (_error_handlers, _page_routes, _object_routes, _room_routes, _generation_routes):
        add(app)
    return app


def _error_handlers(app: FastAPI) -> None:
    """Every error as a status and one JSON line (``_error``)."""

    @app.exception_handler(HoigenError)
    async def _bad_input(request, e: HoigenError):
        return _error(400, str(e))

    @app.exception_handler(NotFound)
    async def _not_found(request, e: NotFound):
        return _error(404, str(e))

    @app.exception_handler(TooLarge)
    async def _too_large(request, e: TooLarge):
        return _error(413, str(e))

    @app.exception_handler(Busy)
    async def _busy(request, e: Busy):
        return _error(503, str(e), **{"Retry-After": "1"})

    @app.exception_handler(HTTPException)
    async def _http(request, e: HTTPException):
        if e.status_code == 405:
            allow = (e.headers or {}).get("Allow", "")
            where = f"{request.method} {request.url.path}"[:200]
            return _error(405, f"method not allowed: {where} (allowed: {allow or 'none'})", Allow=allow)
        return _error(e.status_code, str(e.detail))

    @app.exception_handler(ClientDisconnect)
    async def _gone(request, e: ClientDisconnect):  # nobody reads the answer; the log gets one line
        LOG.warning("client went away mid-body: %s %s", request.method, request.url.path)
        return _error(400, "the client disconnected before sending the whole body")

    @app.exception_handler(RequestValidationError)
    async def _invalid(request, e: RequestValidationError):
        first = e.errors()[0]
        return _error(400, f"{'.'.join(str(x) for x in first['loc'][1:])}: {first['msg']}")


def _page_routes(app: FastAPI) -> None:
    """The page and its scripts, what the page asks first (/info) and the bundled room."""

    @app.get("/", response_class=HTMLResponse, include_in_schema=False)
    async def page():
        return HTMLResponse((ASSETS / "index.html").read_text(encoding="utf-8"))

    @app.get("/favicon.ico", include_in_schema=False)
    async def favicon():  # browsers ask for one; no content, rather than a 404 in the console
        return Response(status_code=204)

    @app.get("/assets/{name}", include_in_schema=False)
    async def asset(name: str):
        if name not in PAGE_FILES:
            raise NotFound(f"no asset {shown(name)}")
        return FileResponse(PAGE_FILES[name], media_type="text/javascript")

    @app.get("/info", summary="Bundled objects, request fields, limits and the queue")
    async def info(request: Request):
        from hoigen.pipeline.request import FIELDS

        server: Server = request.app.state.server
        return {
            "objects": list(server.bundled),
            "scenes": ["room"],
            "fields": list(FIELDS),
            "limits": asdict(server.limits),
            "waiting": server.generation.waiting,
        }

    @app.get("/scenes/{name}", summary="A bundled scene (the room) as POST /generate's scene field")
    async def bundled_scene(name: str):
        if name != "room":
            raise NotFound(f"no scene {shown(name)}: the bundled one is 'room'")
        return room()


def _object_routes(app: FastAPI) -> None:
    """An object's triangles for drawing, and uploads."""

    @app.get("/objects/{oid}", summary="An object's triangles (vertices in mm, flat) for drawing")
    async def object_mesh(oid: str, request: Request):
        from hoigen.viz.viewer import object_data

        server: Server = request.app.state.server
        try:
            mesh, name = server.mesh(oid)
        except HoigenError as e:
            raise NotFound(str(e)) from None
        return {"id": oid, "name": name, **object_data(mesh)}

    @app.post(
        "/objects",
        summary="Upload a mesh (the file as the body)",
        openapi_extra={"requestBody": {"required": True, "content": {
            "application/octet-stream": {"schema": {"type": "string", "format": "binary"}}}}},
    )  # fmt: skip
    async def upload(
        request: Request, name: str = Query(..., max_length=255, description="the file's name: its format")
    ):
        server: Server = request.app.state.server
        path = await _stored_body(request, server, f"mesh{upload_suffix(name)}", name)
        return await server.files.run(server.upload, path, name)  # removes the folder when refused


async def _stored_body(request: Request, server: Server, file_name: str, name: str) -> Path:
    """An upload's body streamed into a new upload folder as ``file_name``; its path (the folder
    removed when the body is refused: too large, empty, or the client gone)."""
    uid, folder = server.store.upload_folder()
    path = folder / file_name
    try:
        with path.open("wb") as f:
            size = await _receive(request, server.limits.upload_bytes, f.write)
        if size == 0:
            raise HoigenError("the upload is empty", display_name(name))
    except BaseException:
        shutil.rmtree(folder, ignore_errors=True)
        raise
    return path


def _room_routes(app: FastAPI) -> None:
    """Room uploads: one mesh, its seats and beds found."""

    @app.post(
        "/rooms",
        summary="Upload a room mesh (the file as the body): its seats and beds found",
        openapi_extra={"requestBody": {"required": True, "content": {
            "application/octet-stream": {"schema": {"type": "string", "format": "binary"}}}}},
    )  # fmt: skip
    async def upload_room(
        request: Request, name: str = Query(..., max_length=255, description="the file's name: its format")
    ):
        from hoigen.io.room import ROOM_SUFFIXES

        server: Server = request.app.state.server
        suffix = Path(display_name(name)).suffix.lower()
        if suffix not in ROOM_SUFFIXES or suffix == ".gltf":  # a .gltf names other files
            raise HoigenError(
                f"unsupported room format {suffix or '(none)'!r} (upload .ply, .obj or .glb)",
                display_name(name),
            )
        path = await _stored_body(request, server, f"room{suffix}", name)
        return await server.files.run(server.upload_room, path, name)  # removes the folder when refused


def _generation_routes(app: FastAPI) -> None:
    """Generating, and the files of a result."""

    @app.post("/generate", summary="Generate motions (the CLI's request fields)", openapi_extra=_field_doc())
    async def generate_route(request: Request):
        t0 = time.perf_counter()
        server: Server = request.app.state.server
        body = bytearray()
        await _receive(request, server.limits.body_bytes, body.extend)
        fields = load_json(bytes(body), None, "the body", max_bytes=server.limits.body_bytes)
        req = server.build(fields)
        answer = await server.generation.run(server.generate, req, fields.get("object"), t0)
        return Response(answer, media_type="application/json")

    @app.get("/results/{rid}", summary="A result's files (written on the first ask)")
    async def result(rid: str, request: Request):
        server: Server = request.app.state.server
        names = await server.files.run(server.store.written, rid)
        entry = server.store.result(rid)
        return {
            "id": rid,
            "frames": [s.num_frames for s in entry.res.sequences],
            "files": {n: f"/results/{rid}/{n}" for n in [*names, "all.zip"]},
        }

    @app.get("/results/{rid}/{name}", summary="One of a result's files, or all.zip")
    async def result_file(rid: str, name: str, request: Request):
        server: Server = request.app.state.server
        path = await server.files.run(server.store.file, rid, name)
        download = f"hoigen-{rid}.zip" if name == "all.zip" else name
        media = MEDIA.get(path.suffix, "application/octet-stream")
        return FileResponse(path, media_type=media, filename=download)


def listen(host: str, port: int) -> socket.socket:
    """A socket bound to ``host:port``, or a one-line HoigenError (taken port, unknown address)."""
    sock = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except (OSError, OverflowError) as e:
        sock.close()
        raise HoigenError(f"cannot listen on {host}:{port} ({getattr(e, 'strerror', None) or e})") from None
    return sock


def serve(host: str, port: int, weights_dir=None, device: str = "cpu", threads: int | None = None) -> None:
    """Bind, load the weights (a taken port or a bad folder is a HoigenError before anything
    loads or listens), then run the app on uvicorn until interrupted."""
    import uvicorn

    from hoigen.models.weights import load_weights

    sock = listen(host, port)
    weights = load_weights(weights_dir, device)
    hosts = list(LOOPBACK) if host in LOOPBACK else None  # on another address: whatever names it has
    app = create_app(weights, threads=threads, announce=f"hoigen serve: http://{host}:{port}/", hosts=hosts)
    # listening before uvicorn starts: the ready line comes from the app's startup, before uvicorn
    # listens, and a client that connected on it was refused; now it waits in the queue instead
    sock.listen(2048)
    uvicorn.Server(uvicorn.Config(app, log_level="warning", access_log=False)).run(sockets=[sock])
