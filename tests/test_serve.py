"""`hoigen serve` through HTTP: the real app on the shipped weights (httpx's TestClient runs it in
process, lifespan included), and a real uvicorn driven by Chromium (Playwright) for the page."""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import socket
import subprocess
import sys
import threading
import time
import zipfile

import numpy as np
import pytest
import trimesh

from hoigen.export.files import read_npz
from hoigen.models.weights import default_weights_dir

pytest.importorskip("fastapi", reason="the serve extra is not installed: pip install 'hoigen[serve]'")
from fastapi.testclient import TestClient  # noqa: E402

from hoigen.serve.app import Limits, create_app  # noqa: E402

pytestmark = pytest.mark.skipif(
    not (default_weights_dir() / "motion" / "config.json").exists(), reason="no shipped weights"
)
LIMITS = Limits(
    upload_bytes=300_000, faces=5_000, samples=4, queue=1, keep_uploads=3, keep_results=3,
    total_frames=12_000, scene_objects=6, scene_faces=3_000, tasks=3,
)  # fmt: skip
# the cheapest real request: one sample, a short walk up to the chair, no hold, no leave
QUICK = {"object": "chair", "samples": 1, "start": "0.3,2.2,190", "hold_seconds": 0}
# the cheapest scene: a chair and a bed beside it, sit on one, lie on the other, walk to the end
TWO = [{"name": "chair", "object": "chair", "placement": [0, 0, 0]},
       {"name": "bed", "object": "bed", "placement": [2.5, -0.5, 0]}]  # fmt: skip
SCENE = {"scene": {"objects": TWO}, "tasks": ["sit:chair", "lie:bed"], "start": [0.3, 2.2, 190],
         "end": [1.2, 2.6, 0], "samples": 1, "hold_seconds": 0}  # fmt: skip


@pytest.fixture(scope="module", autouse=True)
def _field_cache(tmp_path_factory):
    """Scene fields are cached on disk: in a folder of this module's (the live server inherits it)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("HOIGEN_CACHE", str(tmp_path_factory.mktemp("cache")))
        yield


@pytest.fixture(scope="module")
def weights():
    from hoigen.models.weights import load_weights

    return load_weights()


@pytest.fixture(scope="module")
def client(weights):
    with TestClient(create_app(weights, LIMITS, threads=1)) as c:
        yield c


def server(client):
    return client.app.state.server


def stored(client) -> tuple[list[str], list[str]]:
    """What the server holds: result ids and the names in its uploads folder."""
    s = server(client)
    return list(s.store.results), sorted(p.name for p in (s.store.root / "uploads").iterdir())


def one_line_error(r, status: int, *words: str) -> str:
    assert r.status_code == status, (r.status_code, r.text)
    message = r.json()["error"]
    assert "\n" not in message and 0 < len(message) < 400, message
    for w in words:
        assert w in message, message
    return message


def obj_bytes(mesh) -> bytes:
    return mesh.export(file_type="obj").encode()


def test_generate_then_files(client, tmp_path):
    r = client.post("/generate", json={**QUICK, "seed": 3})
    assert r.status_code == 200, r.text
    d = r.json()
    assert len(d["joints"]) == 22 and len(d["samples"]) == 1 and d["seconds"]["total"] > 0
    frames = d["frames"][0]
    assert len(d["samples"][0]["positions"]) == frames * 22 * 3
    manifest = client.get(d["files"]).json()  # writes the files on this first ask
    assert {"sample_0.bvh", "sample_0.npz", "sample_0.glb", "object.obj", "summary.json", "all.zip"} <= set(
        manifest["files"]
    )
    npz = client.get(manifest["files"]["sample_0.npz"])
    assert npz.status_code == 200
    (tmp_path / "s.npz").write_bytes(npz.content)
    joints = read_npz(tmp_path / "s.npz").positions
    page = np.array(d["samples"][0]["positions"]).reshape(frames, 22, 3) / 1000.0
    # the page's motion is the file's, in mm (the file holds float32: about 2e-7 m of rounding at 2 m)
    assert np.abs(joints - page).max() <= 0.0005 + 1e-6
    bvh = client.get(manifest["files"]["sample_0.bvh"])
    assert bvh.text.startswith("HIERARCHY") and "attachment" in bvh.headers["content-disposition"]
    summary = client.get(manifest["files"]["summary.json"]).json()
    assert summary["seed"] == 3 and summary["request"]["start"] == [0.3, 2.2, 190.0]
    z = zipfile.ZipFile(io.BytesIO(client.get(manifest["files"]["all.zip"]).content))
    assert set(z.namelist()) == set(manifest["files"]) - {"all.zip"}
    smplx = client.get(f"/results/{d['id']}/sample_0.smplx.npz")  # served where write_result wrote it
    assert smplx.status_code == (200 if "sample_0.smplx.npz" in manifest["files"] else 404)
    if smplx.status_code == 200:
        with np.load(io.BytesIO(smplx.content)) as f:
            assert f["poses"].shape == (frames, 165)


def test_a_kept_object_field_gives_the_same_motion(client):
    s = server(client)
    body = {**QUICK, "placement": [0.1, -0.2, 15], "seed": 5}
    first = client.post("/generate", json=body).json()  # builds the field of this placement
    assert any(k[0] == "chair" for k in s.fields)
    again = client.post("/generate", json=body).json()  # uses the kept one
    assert again["samples"][0]["positions"] == first["samples"][0]["positions"]
    assert again["seconds"]["sensing"] < first["seconds"]["sensing"]


BAD_FIELDS = [
    ({**QUICK, "samples": -3}, "samples"),
    ({**QUICK, "samples": 5}, "samples"),  # this server's limit (4)
    ({**QUICK, "samples": "3"}, "samples"),
    ({**QUICK, "steps": 0}, "steps"),
    ({**QUICK, "steps": 51}, "steps"),
    ({**QUICK, "start": "1,2"}, "start"),
    ({**QUICK, "start": [0, 0, 0]}, "inside"),
    ({**QUICK, "start": "85,0,0"}, "start point"),
    ({**QUICK, "end": "nan,1,1"}, "end"),
    ({**QUICK, "action": "dance"}, "dance"),
    ({**QUICK, "placement": "0,0,0,1000"}, "scale"),
    ({**QUICK, "end": "2,2,0", "hold_seconds": 40}, "hold_seconds"),  # past the frame limit
    ({**QUICK, "hold_seconds": 1e9}, "hold"),
    ({**QUICK, "colour": "red"}, "colour"),
    ({**QUICK, "start_pose": "/etc/passwd"}, "start_pose"),
    ({**QUICK, "scene": "/etc/passwd"}, "scene"),
    ({**QUICK, "tasks": ["sit:chair"]}, "tasks"),
    ({**QUICK, "object": "../../etc/passwd"}, "object"),
    ({**QUICK, "object": None}, "object"),
    ([1, 2, 3], "JSON object"),
    # issue 30's classes: wrong types and numbers past what torch or a float takes
    ({**QUICK, "action": ["sit"]}, "unknown action"),
    ({**QUICK, "action": {"a": 1}}, "unknown action"),
    ({**QUICK, "milestone_guidance": "x"}, "milestone guidance"),
    ({**QUICK, "milestone_guidance": [1]}, "milestone guidance"),
    ({**QUICK, "seed": 2**64}, "seed"),
    ({**QUICK, "start_pose": 1}, "start_pose"),
    ({**QUICK, "object": "ch\u0000air"}, "object"),
]
# bodies that are no plain JSON document: each a 400 naming the body
HOSTILE_BODIES = [
    (b"[" * 30_000 + b"]" * 30_000, "30,000 levels deep"),  # under the size limit, past the stack
    (b'{"object": "chair", "seed": ' + b"7" * 5000 + b"}", "5,000 digits"),
    (b'{"object": "chair", "start": [1' + b"0" * 400 + b", 2, 180]}", "401 digits"),
    (b'{"object": "chair", "start": [1e400, 2, 180]}', "1e400"),
    (b'{"object": "chair", "start": [NaN, 2, 180]}', "NaN"),
    (b'{"object": "\xff\xfe"}', "UTF-8"),
]


@pytest.mark.parametrize("body,word", BAD_FIELDS, ids=[w for _, w in BAD_FIELDS])
def test_bad_fields_are_refused_and_nothing_is_stored(client, body, word):
    before = stored(client)
    one_line_error(client.post("/generate", json=body), 400, word)
    assert stored(client) == before


def test_bad_bodies(client):
    one_line_error(client.post("/generate", content=b"{not json"), 400, "not JSON")
    big = json.dumps({**QUICK, "goal_source": "x" * 70_000})
    one_line_error(client.post("/generate", content=big), 413, "65,536")


@pytest.mark.parametrize("body,word", HOSTILE_BODIES, ids=[w.split()[-1] for _, w in HOSTILE_BODIES])
def test_hostile_bodies_are_one_line_400s(client, body, word):
    before = stored(client)
    one_line_error(client.post("/generate", content=body), 400, "the body", word)
    assert stored(client) == before


def test_a_body_nested_100000_deep_is_past_the_size_limit(client):
    """Issue 30's request body: 200 kB of brackets is refused by its size before any parsing."""
    one_line_error(client.post("/generate", content=b"[" * 100_000 + b"]" * 100_000), 413, "65,536")
    assert client.post("/generate", json=QUICK).status_code == 200


def test_a_method_a_path_does_not_take_is_a_json_405(client):
    r = client.delete("/generate")
    one_line_error(r, 405, "DELETE /generate", "POST")
    assert r.headers["allow"] == "POST"
    one_line_error(client.put("/info"), 405, "PUT /info")


def test_an_internal_error_is_a_logged_500_without_its_traceback(client, monkeypatch, caplog):
    def broken(fields):
        raise RuntimeError("secret detail /srv/internal/path")

    monkeypatch.setattr(server(client), "build", broken)
    r = client.post("/generate", json=QUICK)
    one_line_error(r, 500, "internal error")
    assert "secret" not in r.text and "Traceback" not in r.text
    [record] = [r for r in caplog.records if r.name == "hoigen.serve"]
    assert record.levelname == "ERROR" and record.exc_info is not None  # the log has the traceback
    monkeypatch.undo()
    assert client.post("/generate", json=QUICK).status_code == 200  # and it keeps serving


def test_a_client_gone_mid_body_is_one_log_line(client, caplog):
    import asyncio

    part = {"type": "http.request", "body": b'{"object": "ch', "more_body": True}
    messages = [part, {"type": "http.disconnect"}]
    sent = []

    async def receive():
        return messages.pop(0) if messages else {"type": "http.disconnect"}

    async def send(message):
        sent.append(message)

    scope = {
        "type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1", "method": "POST",
        "scheme": "http", "path": "/generate", "raw_path": b"/generate", "query_string": b"",
        "root_path": "", "headers": [(b"host", b"testserver"), (b"content-length", b"100")],
        "client": ("127.0.0.1", 5000), "server": ("testserver", 80),
    }  # fmt: skip
    asyncio.run(client.app(scope, receive, send))
    records = [r for r in caplog.records if r.name.startswith(("hoigen", "uvicorn", "starlette"))]
    assert len(records) == 1 and records[0].levelname == "WARNING" and records[0].exc_info is None, records
    assert "mid-body" in records[0].getMessage() and "\n" not in records[0].getMessage()


def test_bad_uploads_leave_nothing_and_the_server_keeps_serving(client):
    box = trimesh.creation.box((0.5, 0.45, 0.5))
    huge = box.copy()
    huge.vertices[0] = [1e300, 0.0, 0.0]
    dense = trimesh.creation.icosphere(subdivisions=4)  # 5,120 faces, past the test limit of 5,000
    cases = [
        ("notes.obj", b"this is not a mesh\n", 400, "notes.obj"),
        ("empty.stl", b"", 400, "empty"),
        ("huge.obj", obj_bytes(huge), 400, "absurdly large"),
        ("room.obj", obj_bytes(trimesh.creation.box((100.0, 3.0, 100.0))), 400, "absurdly large"),
        ("dust.obj", obj_bytes(trimesh.creation.box((0.01, 0.01, 0.01))), 400, "absurdly small"),
        ("dense.ply", dense.export(file_type="ply"), 400, "faces"),
        ("big.obj", b"v 0 0 0\n" * 40_000, 413, "300,000"),
        ("chair.exe", b"MZ", 400, "unsupported"),
        ("../../x.obj", b"garbage", 400, "x.obj"),
    ]
    for name, data, status, word in cases:
        message = one_line_error(client.post("/objects", params={"name": name}, content=data), status, word)
        assert str(server(client).store.root) not in message  # the user's name, not the server's path
        assert stored(client)[1] == [], name
    one_line_error(client.post("/objects", content=b"x"), 400, "name")
    r = client.post("/objects", params={"name": "box.obj"}, content=obj_bytes(box))
    assert r.status_code == 200, r.text
    up = r.json()
    assert up["name"] == "box.obj" and len(up["faces"]) == 3 * len(box.faces)
    assert client.get(f"/objects/{up['id']}").json()["vertices"] == up["vertices"]
    g = client.post("/generate", json={**QUICK, "object": up["id"], "placement": [0.2, 0, 30]})
    assert g.status_code == 200, g.text


def test_uploads_and_results_are_bounded(client):
    s = server(client)
    ids = []
    for k in range(LIMITS.keep_uploads + 1):
        box = trimesh.creation.box((0.5 + 0.01 * k, 0.45, 0.5))
        ids.append(client.post("/objects", params={"name": f"b{k}.stl"}, content=box.export(file_type="stl")))
    ids = [r.json()["id"] for r in ids]
    assert list(s.store.uploads) == ids[1:] and stored(client)[1] == sorted(ids[1:])
    one_line_error(client.post("/generate", json={**QUICK, "object": ids[0]}), 400, "upload")
    results = []
    for seed in range(LIMITS.keep_results + 1):
        r = client.post("/generate", json={**QUICK, "seed": seed})
        results.append(r.json()["id"])
        client.get(f"/results/{results[-1]}")  # write its files
    assert list(s.store.results) == results[1:]
    one_line_error(client.get(f"/results/{results[0]}/sample_0.bvh"), 404, "kept")
    assert sorted(p.name for p in (s.store.root / "results").iterdir()) == sorted(results[1:])


def test_no_path_from_a_request_reaches_the_files(client):
    rid = client.post("/generate", json=QUICK).json()["id"]
    for url in [
        "/results/..%2F..%2Fetc%2Fpasswd",
        f"/results/{rid}/..%2F..%2F..%2Fetc%2Fpasswd",
        f"/results/{rid}/%2E%2E",
        f"/results/{rid}/sample_0.bvh%2F..%2Fsummary.json",
        f"/results/{rid}/sample_7.bvh",  # one sample only
        f"/results/{rid}/app.py",
        "/assets/..%2Fapp.py",
        "/assets/%2E%2E%2F%2E%2E%2Fcli.py",
        "/objects/..%2F..%2Fetc%2Fpasswd",
    ]:
        r = client.get(url)
        assert r.status_code == 404, (url, r.status_code, r.text[:200])
    assert client.get("/results/../../etc/passwd").status_code == 404


def test_queue_full_is_refused_and_the_waiting_request_completes(client):
    s = server(client)
    release = threading.Event()
    blocker = client.portal.start_task_soon(s.generation.run, release.wait)  # the worker is busy
    waiting = {}
    t = threading.Thread(target=lambda: waiting.update(r=client.post("/generate", json=QUICK)))
    t.start()
    deadline = time.monotonic() + 10
    while s.generation.waiting < 1 and time.monotonic() < deadline:  # a second tab queued behind it
        time.sleep(0.01)
    assert s.generation.waiting == 1
    before = stored(client)
    r = client.post("/generate", json=QUICK)  # a third: the queue (depth 1) is full
    one_line_error(r, 503, "busy")
    assert r.headers["retry-after"] == "1" and stored(client) == before
    release.set()
    blocker.result(timeout=10)
    t.join(timeout=60)
    assert waiting["r"].status_code == 200, waiting["r"].text
    assert client.get("/info").json()["waiting"] == 0


def test_page_and_api_schema(client):
    page = client.get("/")
    assert page.status_code == 200 and 'id="generate"' in page.text
    assert "https://" not in page.text and "http://" not in page.text  # nothing from the network
    for name in ("app.js", "skeleton.js", "three.module.min.js"):
        asset = client.get(f"/assets/{name}")
        assert asset.status_code == 200 and "javascript" in asset.headers["content-type"]
        assert "https://cdn" not in asset.text
    api = client.get("/openapi.json").json()
    fields = api["paths"]["/generate"]["post"]["requestBody"]["content"]["application/json"]["schema"]
    from hoigen.pipeline.request import FIELDS

    assert list(fields["properties"]) == list(FIELDS)
    assert fields["anyOf"] == [{"required": ["object"]}, {"required": ["scene"]}]
    scene = fields["properties"]["scene"]
    assert scene["type"] == "object" and scene["properties"]["objects"]["items"]["required"] == ["object"]
    routes = {"/objects", "/results/{rid}", "/results/{rid}/{name}", "/info", "/scenes/{name}"}
    assert routes <= set(api["paths"])
    assert client.get("/docs").status_code == 404  # its page would load from a CDN


# ---- scenes: several of the server's objects, walls, tasks


@pytest.mark.slow  # two tasks in a room, generated through the server: 5-11 s
def test_a_scene_request_plays_every_task_in_one_motion(client):
    r = client.post("/generate", json=SCENE)
    assert r.status_code == 200, r.text
    d = r.json()
    phases = d["samples"][0]["phases"]
    assert list(phases) == ["approach_1", "interaction_1", "approach_2", "interaction_2", "leave"]
    assert phases["leave"][1] == d["frames"][0] - 1 and phases["approach_2"][0] == phases["interaction_1"][1]
    assert [(t["action"], t["object"]) for t in d["tasks"]] == [("sit", "chair"), ("lie", "bed")]
    bed_goal = np.array(d["tasks"][1]["goals"][0]["position"])
    assert np.abs(bed_goal[[0, 2]] - [2.5, -0.5]).max() < 1.1  # on the bed, not on the chair
    files = client.get(d["files"]).json()["files"]
    summary = client.get(files["summary.json"]).json()
    assert [t["object"] for t in summary["tasks"]] == ["chair", "bed"]
    drawn = client.get(files["object.obj"]).text.count("\nv ")
    bundled = server(client).bundled
    assert drawn >= len(bundled["chair"].vertices) + len(bundled["bed"].vertices) - 16  # both, as one mesh


@pytest.mark.slow  # 3-6 s: runs in CI's slow set
def test_the_bundled_room_is_a_scene_of_the_bundled_objects(client):
    from hoigen.io.scene import read_scene
    from hoigen.serve.scenes import ROOM

    room = client.get("/scenes/room").json()
    info = client.get("/info").json()
    assert info["scenes"] == ["room"] and {o["object"] for o in room["objects"]} <= set(info["objects"])
    cli_room = read_scene(ROOM)  # what hoigen demo --scene reads: the same shapes, placed the same
    for o, cli in zip(room["objects"], cli_room.objects, strict=True):
        assert o["name"] == cli.name
        np.testing.assert_allclose(server(client).bundled[o["object"]].bounds, cli.mesh.bounds, atol=1e-4)
    assert room["tasks"] == ["sit:chair", "lie:bed", "sit:sofa"] and len(room["walls"]) == 4
    r = client.post("/generate", json={"scene": room, "tasks": ["lie:bed"], "samples": 1, "hold_seconds": 0})
    assert r.status_code == 200, r.text
    assert list(r.json()["samples"][0]["phases"]) == ["approach", "interaction", "leave"]  # the room's end
    one_line_error(client.get("/scenes/kitchen"), 404, "room")


WALLS = [[-2, -3, 5, -3], [5, -3, 5, 3], [5, 3, -2, 3], [-2, 3, -2, -3]]  # around TWO
BOX = [[-0.45, -0.45, 0.45, -0.45], [0.45, -0.45, 0.45, 0.45], [0.45, 0.45, -0.45, 0.45],
       [-0.45, 0.45, -0.45, -0.45]]  # fmt: skip


def scene(objects=TWO, **fields):
    """SCENE with its scene's objects (and walls) or other fields replaced."""
    walls = fields.pop("walls", None)
    doc = {"objects": objects} if walls is None else {"objects": objects, "walls": walls}
    return {**SCENE, "scene": doc, **fields}


BAD_SCENES = [
    (scene(tasks=["sit:sofa"]), "names no object"),  # the CLI's checks, in its words
    (scene(tasks=["sit:wall_0"], walls=WALLS), "names no object"),
    (scene(tasks=["sit-chair"]), "ACTION:OBJECT"),
    (scene(tasks=["dance:chair"]), "dance"),
    (scene(tasks=[]), "no tasks"),
    (scene(start=[0, 0, 0]), "inside or against 'chair'"),
    (scene(end=[2.5, -0.5, 0]), "inside or against 'bed'"),
    (scene(start=[7, 0, 0], walls=WALLS), "outside the walls"),
    (scene([TWO[0], {**TWO[1], "placement": [0.4, 0.1, 0]}]), "overlap"),
    (scene(TWO[:1], tasks=["sit:chair"], walls=BOX, start=[0, 2, 180], end=None), "be reached"),  # boxed in
    (scene([TWO[0], {**TWO[1], "name": "chair"}], tasks=["sit:chair"]), "unique"),
    (scene([{**TWO[0], "name": "my chair"}]), "object name"),
    (scene([{**TWO[0], "placement": [0, 0, 0, -1]}]), "scale"),
    (scene([{**TWO[0], "object": "piano"}]), "piano"),
    (scene([{**TWO[0], "object": "../../etc/passwd"}]), "neither"),
    (scene([{**TWO[0], "mesh": "/etc/passwd"}]), '"object": ID'),
    (scene([]), "non-empty"),
    (scene(walls=[[0, 3, 0, 3.05]]), "wall 0"),
    ({**SCENE, "scene": {"objects": TWO, "lights": 1}}, "unknown scene fields lights"),
    ({**SCENE, "scene": "/work/room.json"}, "scene file"),
    ({**SCENE, "scene": [TWO]}, "must be an object"),
    ({**SCENE, "object": "chair"}, "object: not with a scene"),
    ({**SCENE, "placement": [1, 1, 0]}, "placement: not with a scene"),
    ({**SCENE, "action": "lie"}, "action: not with a scene"),
    (scene([{**TWO[0], "name": f"c{i}", "placement": [2 * i, 0, 0]} for i in range(7)]), "at most 6"),
    (scene(tasks=["sit:chair", "lie:bed", "sit:chair", "lie:bed"]), "tasks: this server takes at most 3"),
    (scene(samples=4, hold_seconds=3), "frames in all"),  # 4 x (3 walks of 36 s + 2 holds) > 12,000
]


@pytest.mark.parametrize("body,word", BAD_SCENES, ids=[w for _, w in BAD_SCENES])
def test_bad_scenes_are_refused_in_one_line_and_nothing_is_stored(client, body, word):
    before = stored(client)
    one_line_error(client.post("/generate", json=body), 400, word)
    assert stored(client) == before


def test_a_scene_of_an_upload_and_a_bundled_object(client):
    stool = trimesh.creation.cylinder(radius=0.2, height=0.5)
    stool.apply_translation([0, 0.25, 0])
    up = client.post("/objects", params={"name": "stool.stl"}, content=stool.export(file_type="stl")).json()
    objects = [TWO[1], {"name": "stool", "object": up["id"], "placement": [0, 0.5, 0]}]
    r = client.post("/generate", json=scene(objects, tasks=["sit:stool"], end=None))
    assert r.status_code == 200, r.text
    assert r.json()["tasks"][0]["object"] == "stool"
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.3)  # 1,280 faces, three of them: past 3,000
    ball.apply_translation([0, 0.3, 0])
    up = client.post("/objects", params={"name": "ball.ply"}, content=ball.export(file_type="ply")).json()
    balls = [{"name": f"ball{i}", "object": up["id"], "placement": [2 * i, 0, 0]} for i in range(3)]
    before = stored(client)
    one_line_error(client.post("/generate", json=scene(balls, tasks=["sit:ball0"])), 400, "3,840 faces")
    assert stored(client) == before


# ---- cross-site requests


def test_posts_from_another_sites_page_are_refused(client):
    before = stored(client)
    box = obj_bytes(trimesh.creation.box((0.5, 0.45, 0.5)))
    for origin in ("https://evil.example", "http://testserver.evil.example", "http://testserver:81", "null"):
        headers = {"origin": origin}
        one_line_error(client.post("/generate", json=QUICK, headers=headers), 403, "cross-site", origin)
        r = client.post("/objects", params={"name": "box.obj"}, content=box, headers=headers)
        one_line_error(r, 403, "cross-site")
    assert stored(client) == before
    assert client.get("/info", headers={"origin": "https://evil.example"}).status_code == 200  # reads pass
    own = client.post("/generate", json=QUICK, headers={"origin": "http://testserver"})  # the page's own
    assert own.status_code == 200, own.text
    assert client.post("/generate", json=QUICK).status_code == 200  # curl and scripts send no Origin


def test_same_origin_compares_scheme_host_and_port():
    from hoigen.serve.origin import same_origin

    assert same_origin("http://127.0.0.1:8000", "http", "127.0.0.1:8000")
    assert same_origin("http://LOCALHOST:8000", "http", "localhost:8000")
    assert same_origin("http://example.org", "http", "example.org:80")
    assert same_origin("http://[::1]:8000", "http", "[::1]:8000")
    foreign = ["https://127.0.0.1:8000", "http://127.0.0.1:8001", "http://localhost:8000", "null", "",
               "http://127.0.0.1:8000/path", "http://127.0.0.1:x", "http://u@127.0.0.1:8000"]  # fmt: skip
    for origin in foreign:
        assert not same_origin(origin, "http", "127.0.0.1:8000"), origin


def test_a_loopback_server_answers_its_own_names_only(weights):
    from hoigen.serve.app import LOOPBACK

    app = create_app(weights, LIMITS, hosts=list(LOOPBACK))  # not started: the check comes first
    c = TestClient(app, base_url="http://127.0.0.1:8000")
    assert c.get("/favicon.ico").status_code == 204
    assert c.get("/favicon.ico", headers={"host": "localhost:8000"}).status_code == 204
    r = c.get("/favicon.ico", headers={"host": "rebound.example:8000"})
    one_line_error(r, 400, "unknown Host", "rebound.example")  # the JSON of every other refusal
    assert c.get("/favicon.ico", headers={"host": "[::1]:8000"}).status_code == 204


def test_temporary_folder_goes_at_shutdown(weights):
    with TestClient(create_app(weights, LIMITS, threads=1)) as c:
        root = c.app.state.server.store.root
        rid = c.post("/generate", json=QUICK).json()["id"]
        assert c.get(f"/results/{rid}/all.zip").status_code == 200
        assert root.is_dir()
    assert not root.exists()


def test_a_taken_port_is_one_line_before_anything_loads():
    from hoigen.errors import HoigenError
    from hoigen.serve.app import serve

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        with pytest.raises(HoigenError, match="cannot listen on 127.0.0.1:"):
            serve("127.0.0.1", taken.getsockname()[1], weights_dir="/no/such/weights")


def test_cli_serve_binds_localhost_by_default():
    from hoigen.cli import build_parser

    args = build_parser().parse_args(["serve"])
    assert (args.host, args.port) == ("127.0.0.1", 8000)
    help_text = build_parser()._subparsers._group_actions[0].choices["serve"].format_help()
    assert "127.0.0.1" in help_text


# ---- the page in a real browser

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def started_server():
    """`hoigen serve` as a user starts it, on a free port, once it says it is ready: (port, the
    process); stopped (and waited for) afterwards unless the caller stopped it."""
    port = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "hoigen.cli", "serve", "--port", str(port), "--device", "cpu"],
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = proc.stderr.readline()  # the ready line, after the weights and the warm-up
        assert "ready" in line, line + proc.stderr.read() if proc.poll() is not None else line
        yield port, proc
    finally:
        if proc.poll() is None:
            proc.terminate()
        proc.wait(timeout=60)


@pytest.fixture
def live_server():
    with started_server() as (port, _):
        yield f"http://127.0.0.1:{port}/"


@contextlib.contextmanager
def chromium_page(url: str):
    """The page at ``url`` in a headless Chromium with software WebGL: (page, the console errors and
    page errors seen, a list that grows)."""
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright not installed (the test extra)")
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=CHROMIUM,
            args=["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"],
        )
        page = browser.new_page(viewport={"width": 1100, "height": 700})
        problems = []
        page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: problems.append(str(e)))
        page.goto(url)
        yield page, problems
        browser.close()


def canvas_signature(page) -> np.ndarray:
    """A coarse greyscale of the 3D view (the WebGL canvas) as numbers."""
    data = page.evaluate(
        """() => { const c = document.querySelector('canvas'), s = document.createElement('canvas');
        s.width = 64; s.height = 40; const g = s.getContext('2d'); g.drawImage(c, 0, 0, 64, 40);
        return Array.from(g.getImageData(0, 0, 64, 40).data); }"""
    )
    return np.array(data, dtype=float).reshape(40, 64, 4)[..., :3].mean(-1)


@pytest.mark.slow  # a browser with software WebGL next to a generation: 15-30 s on 2 cores
@pytest.mark.skipif(CHROMIUM is None, reason="chromium not installed (apt-get install chromium)")
def test_page_in_chromium(live_server, tmp_path):
    stool = trimesh.creation.cylinder(radius=0.2, height=0.5)
    stool.apply_translation([0, 0.25, 0])
    mesh_file = tmp_path / "stool.stl"
    stool.export(mesh_file)
    with chromium_page(live_server) as (page, problems):
        page.wait_for_function("document.querySelector('#object').options.length >= 5", timeout=20_000)
        page.set_input_files("#file", str(mesh_file))  # upload
        page.wait_for_function("document.querySelector('#object').value.length === 16", timeout=20_000)
        page.fill("#placement", "0.5, 0.2, 45, 1.2")  # place it
        page.dispatch_event("#placement", "change")
        canvas = page.locator("canvas").bounding_box()
        page.check("#tool-start")  # click the floor for the start, drag for the heading
        x, y = canvas["x"] + 0.58 * canvas["width"], canvas["y"] + 0.82 * canvas["height"]
        page.mouse.move(x, y)
        page.mouse.down()
        page.mouse.move(x, y - 60, steps=4)
        page.mouse.up()
        page.check("#tool-end")
        page.mouse.click(canvas["x"] + 0.8 * canvas["width"], canvas["y"] + 0.6 * canvas["height"])
        start, end = page.input_value("#start"), page.input_value("#end")
        assert start != "0, 3, 180" and end != "2.5, 2.5, 60", (start, end)
        page.fill("#samples", "99")  # past the limit: the server's one-line message, in the page
        page.click("#generate")
        page.wait_for_function("document.querySelector('#error').textContent.length > 0", timeout=20_000)
        assert "samples" in page.inner_text("#error"), page.inner_text("#error")
        assert all("status of 400" in m for m in problems), problems  # the browser logs the 400 itself
        problems.clear()
        page.fill("#samples", "2")
        page.click("#generate")
        page.wait_for_function("document.querySelector('#sample').options.length === 3", timeout=60_000)
        assert page.inner_text("#error") == "", page.inner_text("#error")
        page.wait_for_function("document.querySelector('#status').textContent.includes('first frame')")
        a = canvas_signature(page)
        page.wait_for_timeout(700)
        b = canvas_signature(page)
        assert np.abs(a - b).max() > 40, "the view did not change between frames: not playing"
        page.wait_for_function(
            "document.querySelector('#downloads').textContent.includes('zip')", timeout=30_000
        )
        assert page.locator("#downloads a").count() >= 7  # 2 x (BVH, GLB, npz) + the zip
        assert "stool.stl" in page.inner_text("#object")
    assert problems == [], problems


@pytest.mark.slow  # a browser with software WebGL next to a two-task generation: 20-40 s on 2 cores
@pytest.mark.skipif(CHROMIUM is None, reason="chromium not installed (apt-get install chromium)")
def test_a_scene_in_chromium(live_server):
    """Two objects (the chair there at start, a bed added), two tasks, Generate: one motion through
    both, played over both objects; then the bundled room fills the page."""
    with chromium_page(live_server) as (page, problems):
        sent = []  # the bodies the page posts to /generate (its requests come after the page loads)
        page.on("request", lambda r: sent.append(r.post_data_json) if r.url.endswith("/generate") else None)
        rows = "document.querySelectorAll('#objects .object').length"
        page.wait_for_function(f"{rows} === 1", timeout=20_000)
        page.select_option("#add", "bed")  # a second object, selected on the gizmo
        page.wait_for_function(f"{rows} === 2")
        page.fill("#placement", "2.5, -0.5, 0, 1")
        page.dispatch_event("#placement", "change")
        # the bed leaves the chair first (it was added over it): a click there too early hits the bed
        apart = "(([a, b]) => Math.hypot(a.x - b.x, a.y - b.y) > 50)(['chair', 'bed'].map(hoigenPage.screen))"
        page.wait_for_function(apart, timeout=20_000)
        chair = page.evaluate("hoigenPage.screen('chair')")  # a click on the chair selects it
        page.mouse.click(chair["x"], chair["y"])
        assert page.input_value("#objects .object.sel .object-name") == "chair"
        assert page.input_value("#placement") == "0, 0, 0, 1"
        page.click("#add-task")  # sit on the chair is there from the start; lie on the bed next
        page.locator("#tasks .task-action").nth(1).select_option("lie")
        page.locator("#tasks .task-object").nth(1).select_option(label="bed")
        fields = {"#start": "0.3, 2.2, 190", "#end": "1.2, 2.6, 0", "#samples": "1", "#hold": "0"}
        for field, value in fields.items():
            page.fill(field, value)
            page.dispatch_event(field, "change")
        page.click("#generate")
        page.wait_for_function("document.querySelector('#sample').options.length === 2", timeout=90_000)
        assert page.inner_text("#error") == "", page.inner_text("#error")
        placed = sent[-1]["scene"]["objects"]  # the page sent a scene of the two
        assert [(o["name"], o["object"], o["placement"][:2]) for o in placed] == [
            ("chair", "chair", [0, 0]), ("bed", "bed", [2.5, -0.5])]  # fmt: skip
        assert sent[-1]["tasks"] == ["sit:chair", "lie:bed"]
        page.wait_for_function("document.querySelector('#status').textContent.includes('first frame')")
        assert "2 tasks" in page.inner_text("#status")
        a = canvas_signature(page)
        page.wait_for_timeout(700)
        assert np.abs(a - canvas_signature(page)).max() > 40, "the view did not change between frames"
        page.click("#play")  # paused: only what the test changes changes the view
        scrub = """(f) => { const s = document.querySelector('#scrub');
            s.value = String(f === 'end' ? s.max : f); s.dispatchEvent(new Event('input'));
            return document.querySelector('#labels').textContent; }"""
        assert "approach_1" in page.evaluate(scrub, 0) and "leave" in page.evaluate(scrub, "end")
        page.wait_for_timeout(200)
        shown = canvas_signature(page)
        for name in ("chair", "bed"):  # each object is drawn: hiding it changes the view
            page.evaluate("(n) => hoigenPage.setVisible(n, false)", name)
            page.wait_for_timeout(200)
            assert np.abs(shown - canvas_signature(page)).max() > 40, f"{name} is not drawn"
            page.evaluate("(n) => hoigenPage.setVisible(n, true)", name)
        page.click("#room")  # the bundled room in place of the two
        page.wait_for_function(f"{rows} === 6", timeout=20_000)
        names = [o["name"] for o in page.evaluate("hoigenPage.objects()")]
        assert names == ["desk", "chair", "bed", "sofa", "coffee_table", "stool"]
        assert page.locator("#tasks .task").count() == 3 and page.is_checked("#walls-on")
    assert problems == [], problems


@pytest.mark.slow  # a real `hoigen serve` (weights and warm-up): 10-20 s on 2 cores
def test_a_real_server_logs_a_hang_up_in_one_line_and_keeps_answering():
    """Through uvicorn, not the in-process client: a client that sends half its body and hangs up
    leaves one log line and no traceback; bad requests get the JSON shape; it goes on serving."""
    import httpx

    with started_server() as (port, proc):
        for _ in range(3):
            with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
                s.sendall(
                    b'POST /generate HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: 400\r\n\r\n{"object": "ch'
                )
                time.sleep(0.1)
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=120) as c:
            one_line_error(c.delete("/generate"), 405, "DELETE /generate")
            one_line_error(c.get("/info", headers={"host": "rebound.example"}), 400, "unknown Host")
            one_line_error(c.post("/generate", content=b"[" * 30_000), 400, "levels deep")
            one_line_error(c.post("/generate", json={**QUICK, "seed": 2**64}), 400, "seed")
            assert c.post("/generate", json=QUICK).status_code == 200
        proc.terminate()
        err = proc.communicate(timeout=60)[1]
    lines = [x for x in err.splitlines() if x.strip()]
    assert "Traceback" not in err, err
    assert len(lines) == 3 and all("client went away mid-body: POST /generate" in x for x in lines), err


def test_an_uploaded_room_shows_its_seats_and_generates_on_one(client, tmp_path):
    from hoigen.geometry.triangle_mesh import concatenate, obj_text
    from test_room_tasks import CHAIR_AT, room_parts

    m = concatenate(room_parts())
    data = obj_text(m.vertices, m.faces).encode()
    r = client.post("/rooms", params={"name": "my room.obj"}, content=data)
    assert r.status_code == 200, r.text
    up = r.json()
    assert up["line"].startswith("my room.obj: Y up (detected), metres (detected)")
    chair = next(a for a in up["affordances"] if a["backrest"])
    assert np.hypot(chair["position"][0] - CHAIR_AT[0], chair["position"][2] - CHAIR_AT[1]) < 0.15
    assert len(up["faces"]) == 3 * len(m.faces) and len(up["start"]) == 3
    quick = {"samples": 1, "hold_seconds": 0, "start": up["start"]}
    g = client.post("/generate", json={**quick, "room": up["id"], "tasks": [f"sit:{chair['number']}"]})
    assert g.status_code == 200, g.text
    goal = g.json()["tasks"][0]["goals"][0]
    assert goal["source"] == "given" and goal["position"] == pytest.approx(chair["position"], abs=1e-3)
    files = client.get(f"/results/{g.json()['id']}")  # summary.json's room record is plain JSON
    assert files.status_code == 200, files.text
    # a room is no object, an object no room, and a bad room upload leaves nothing
    one_line_error(client.post("/generate", json={**QUICK, "object": up["id"]}), 400, "neither")
    one_line_error(
        client.post("/generate", json={**QUICK, "room": "nope", "tasks": ["sit"]}), 400, "no uploaded room"
    )
    before = stored(client)[1]
    for name, body, word in (
        ("walls.obj", obj_text(*_walls_only()).encode(), "no place to sit or lie"),
        ("room.stl", data, "unsupported room format"),
        ("empty.ply", b"", "empty"),
    ):
        one_line_error(client.post("/rooms", params={"name": name}, content=body), 400, word)
        assert stored(client)[1] == before, name


def _walls_only():
    from hoigen.geometry.triangle_mesh import concatenate
    from test_room_tasks import _walls

    m = concatenate(_walls())
    return m.vertices, m.faces


@pytest.mark.slow  # a browser with software WebGL next to a generation: 15-30 s on 2 cores
@pytest.mark.skipif(CHROMIUM is None, reason="chromium not installed (apt-get install chromium)")
def test_a_room_in_chromium(live_server, tmp_path):
    """A room file chosen: its seats and beds listed and drawn, one clicked as a task, Generate."""
    from hoigen.geometry.triangle_mesh import concatenate, obj_text
    from test_room_tasks import room_parts

    m = concatenate(room_parts())
    room_file = tmp_path / "my_room.obj"
    room_file.write_text(obj_text(m.vertices, m.faces))
    shot = os.environ.get("HOIGEN_ROOM_SHOT")  # where to keep a screenshot of the page, to look at
    with chromium_page(live_server) as (page, problems):
        page.wait_for_function("document.querySelector('#object').options.length >= 5", timeout=20_000)
        page.set_input_files("#room-file", str(room_file))
        page.wait_for_function("document.querySelectorAll('.affordance').length > 1", timeout=30_000)
        assert "my_room.obj: Y up (detected)" in page.inner_text("#room-info")
        assert page.locator(".task").count() == 1  # the best place, to begin with
        page.locator(".affordance button").nth(1).click()  # + task on the second
        assert page.locator(".task").count() == 2
        page.fill("#samples", "1")
        page.click("#generate")
        page.wait_for_function("document.querySelector('#sample').options.length === 2", timeout=90_000)
        assert page.inner_text("#error") == "", page.inner_text("#error")
        page.wait_for_function("document.querySelector('#status').textContent.includes('2 tasks')")
        if shot:
            page.screenshot(path=shot)
    assert problems == [], problems
