"""The fuzz suite of issue 30: every reader of untrusted input, under mutations of real files
(``scripts/fuzz.py``'s families: BVH, meshes, scenes, jobs lines, the request builder, HTTP bodies
and uploads) and under hypothesis-drawn values, must answer a one-line HoigenError (or a 4xx) or
accept; never raise anything else, hang, or leave an output behind.

The default run has a bounded budget (``BUDGET``: about 2,500 mutated inputs and a few hundred
hypothesis examples, seconds per family); ``HOIGEN_FUZZ_SCALE=10`` multiplies it, and
``scripts/fuzz.sh N`` runs N per family at length with a table of the counts. The seeds are real
files: the bundled room and its meshes, files the exporters write, and a SAMP clip's BVH and object
where ``../shared/data/samp`` holds them (skipped otherwise). A crash found later becomes a
known-answer test in ``test_hostile.py``.
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hoigen.errors import HoigenError
from hoigen.io.untrusted import MAX_JSON_DEPTH, check_path, load_json, numbers

REPO = Path(__file__).resolve().parents[1]
SCALE = float(os.environ.get("HOIGEN_FUZZ_SCALE", "1"))
# inputs per family in the default run: each family takes 1-4 s on one core of the 2-core machine
BUDGET = {"bvh": 500, "mesh": 300, "scene": 300, "jobs": 300, "request": 300, "http-body": 200, "upload": 200}
HTTP = ("http-body", "upload")


def _load_fuzz():
    spec = importlib.util.spec_from_file_location("hoigen_fuzz", REPO / "scripts" / "fuzz.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["hoigen_fuzz"] = module  # dataclasses look their module up while the class is made
    spec.loader.exec_module(module)
    return module


fuzz = _load_fuzz()


@pytest.fixture(scope="module")
def app():
    a = fuzz._App()
    yield a
    a.close()


def one_line(e: HoigenError) -> None:
    assert "\n" not in str(e) and "\r" not in str(e), str(e)


# ------------------------------------------------------------------------ mutations of real files


def test_every_family_is_budgeted():
    assert set(BUDGET) == set(fuzz.FAMILIES)


@pytest.mark.parametrize("name", fuzz.FAMILIES)
def test_mutated_real_files_give_clean_answers(name, request):
    family = fuzz.make_family(name, request.getfixturevalue("app") if name in HTTP else None)
    n = max(1, round(BUDGET[name] * SCALE))
    tally = fuzz.run_family(family, n, seed=int(os.environ.get("HOIGEN_FUZZ_SEED", "0")), hang_seconds=10)
    assert tally.tried == n
    assert (tally.crash, tally.hang, tally.leftover, tally.noise) == (0, 0, 0, 0), "\n".join(tally.findings)
    # the mutations reach both sides of every reader: some inputs still pass, most are refused
    assert tally.accepted > 0 and tally.clean > n // 2, tally


def test_the_seeds_are_real_files_and_pass_unmutated(tmp_path):
    """What the mutations start from is accepted as it is: a refusal is the mutation's doing."""
    from hoigen.pipeline.request import start_pose_features

    bvh = tmp_path / "t.bvh"
    for text in filter(None, (fuzz.tiny_bvh_text(), fuzz.samp_bvh_text())):
        bvh.write_bytes(text)
        assert np.isfinite(start_pose_features(bvh)).all()
    for suffix, data in fuzz.mesh_seeds():
        (tmp_path / "m").mkdir(exist_ok=True)
        (tmp_path / "m" / f"in{suffix}").write_bytes(data)
        assert fuzz.mesh_family().attempt(data, tmp_path / "m", suffix) == "accepted", suffix


def test_samp_seeds_are_used_where_the_data_is(samp_dir):
    assert fuzz.samp_bvh_text() is not None and fuzz.samp_mesh_bytes() is not None
    assert len(fuzz.bvh_family().seeds) == 2


def test_mutations_leave_the_hostile_values_alone():
    """A value put into a document is a copy: mutating the document later never changes the shared
    constants (which once made a document hold itself)."""
    import random

    before = repr(fuzz.HOSTILE_VALUES)
    rng = random.Random(1)
    doc = fuzz.room_doc()
    for _ in range(3000):
        fuzz.mutate_json(doc, rng)
    assert repr(fuzz.HOSTILE_VALUES) == before


def test_the_harness_counts_crashes_hangs_and_leftovers():
    """A fuzz that cannot see a failure proves nothing: each kind of failure is counted."""

    def attempt(data, work, variant):
        if variant == "crash":
            raise ValueError("a bug")
        if variant == "hang":
            time.sleep(5)
        if variant == "noisy":
            print("a second line", file=sys.stderr)
        if variant == "leave":
            (work / "stray.txt").write_text("x")
            return fuzz._clean(lambda: (_ for _ in ()).throw(HoigenError("refused, but wrote first")))
        return "accepted"

    def leftover(work):
        left = fuzz._new_entries(work, set())
        for p in work.iterdir():
            p.unlink()
        return left

    seeds = [("crash", b"a"), ("hang", b"b"), ("leave", b"c"), ("noisy", b"d"), ("fine", b"e")]
    family = fuzz.Family("test", seeds, attempt, leftover=leftover)
    tally = fuzz.run_family(family, 5, hang_seconds=0.2)
    assert (tally.crash, tally.hang, tally.leftover, tally.noise) == (1, 1, 1, 1)
    assert (tally.clean, tally.accepted) == (1, 2)
    assert any("ValueError" in f for f in tally.findings)


def test_a_hoigen_error_is_one_line_whatever_it_quotes():
    """Why the harness may count every HoigenError as a clean answer: none spans two lines."""
    e = HoigenError("a\nb\x00c\r", "f\ng.obj")
    assert str(e) == "f\\ng.obj: a\\nb\\x00c\\r" and len(str(e).splitlines()) == 1


@pytest.mark.slow  # the long-run script through a shell and a fresh interpreter: about 3 s
def test_fuzz_sh_prints_the_table(tmp_path):
    import subprocess

    r = subprocess.run(
        ["bash", str(REPO / "scripts" / "fuzz.sh"), "3", "--families", "bvh,jobs"],
        capture_output=True, text=True, timeout=300, env={**os.environ, "PYTHON": sys.executable},
    )  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    rows = [line for line in r.stdout.splitlines() if line.startswith("| bvh") or line.startswith("| jobs")]
    assert len(rows) == 2 and all(row.split("|")[2].strip() == "3" for row in rows), r.stdout
    assert all(row.split("|")[5:9] == [" 0 "] * 4 for row in rows), r.stdout  # crash, hang, left, noise


# ----------------------------------------------------------------------------------- hypothesis

# anything a JSON document can hold, and the Python values that no JSON parser of ours gives but a
# caller of the builder might: NaN, infinities, huge integers, tuples
SCALARS = st.one_of(
    st.none(), st.booleans(), st.integers(), st.integers(min_value=2**60, max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
    st.sampled_from(["sit", "lie", "none", "auto", "y", "z", "fp32", "0,3,180", "1e400,0,0", "nan,0,0"]),
)  # fmt: skip
VALUES = st.recursive(
    SCALARS,
    lambda inner: st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=5), inner, max_size=3),
    max_leaves=8,
)
NUMBERISH = st.one_of(
    st.integers(-20, 20), st.floats(-50, 50), st.floats(allow_nan=True, allow_infinity=True)
)
PLAIN_FIELDS = (
    "placement", "action", "start", "end", "goal", "goal_source", "samples", "hold_seconds",
    "foot_cleanup", "up_axis", "redraws", "steps", "seed", "precision", "milestone_guidance", "walk_speeds",
)  # fmt: skip


def _field_values():
    near = st.one_of(VALUES, st.lists(NUMBERISH, min_size=2, max_size=4), NUMBERISH)
    return st.dictionaries(st.sampled_from(PLAIN_FIELDS), near, max_size=6)


@pytest.fixture(scope="module")
def chair():
    from hoigen.geometry import furniture

    return furniture.chair()[0], "bundled chair"


@settings(max_examples=round(300 * SCALE), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(fields=_field_values())
def test_the_request_builder_checks_every_field(chair, fields):
    from hoigen.pipeline.request import build_request

    try:
        req = build_request(fields, mesh=chair)
    except HoigenError as e:
        one_line(e)
        return
    # accepted: every number the chain will see is finite and in range
    assert all(math.isfinite(v) for v in (*req.start, *(req.end or ()), *(req.goal or ()), req.hold_seconds))
    assert 0 <= req.sampling.seed < 2**64 and 1 <= req.sampling.steps <= 1000
    assert np.isfinite(req.scene.objects[0].placement).all()


@settings(max_examples=round(150 * SCALE), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(value=VALUES, field=st.sampled_from(("object", "scene", "start_pose", "tasks")))
def test_path_and_task_fields_of_any_type(chair, tmp_path_factory, value, field):
    from hoigen.pipeline.request import build_request

    base = tmp_path_factory.getbasetemp()
    try:
        build_request({field: value}, base=base, mesh=None if field == "object" else chair)
    except HoigenError as e:
        one_line(e)


FINITE_SCALARS = SCALARS.filter(lambda v: not (isinstance(v, float) and not math.isfinite(v)))
DOCUMENTS = st.recursive(
    FINITE_SCALARS,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=4), inner, max_size=3),
    max_leaves=12,
)


@settings(max_examples=round(300 * SCALE), deadline=None)
@given(doc=DOCUMENTS)
def test_load_json_reads_what_json_writes(doc):
    text = json.dumps(doc)
    try:
        assert load_json(text, "x") == doc
    except HoigenError as e:  # only past the documented bounds: an integer of more than 40 digits
        assert "digits" in str(e), str(e)


@settings(max_examples=round(300 * SCALE), deadline=None)
@given(data=st.binary(max_size=200) | st.text(alphabet='[]{}",:0123456789.eE-+ \\aNIfinty', max_size=200))
def test_load_json_of_any_bytes_is_a_value_or_one_line(data):
    try:
        load_json(data, "x")
    except HoigenError as e:
        one_line(e)


@settings(max_examples=round(100 * SCALE), deadline=None)
@given(depth=st.integers(MAX_JSON_DEPTH + 1, 200_000), bracket=st.sampled_from(["[", '{"a":']))
def test_load_json_refuses_any_depth_past_the_limit(depth, bracket):
    with pytest.raises(HoigenError, match="levels deep"):
        load_json(bracket * depth, "x")


@settings(max_examples=round(300 * SCALE), deadline=None)
@given(text=st.text(max_size=300) | st.text(alphabet="ab/.\x00\n\r\t é\u202e", min_size=250, max_size=600))
def test_an_accepted_path_never_makes_a_filesystem_call_raise(tmp_path_factory, text):
    base = tmp_path_factory.getbasetemp()
    try:
        p = check_path(text, "mesh")
    except HoigenError as e:
        one_line(e)
        return
    (base / p).exists()  # no ValueError (NUL), no OSError (ENAMETOOLONG), no UnicodeEncodeError
    (base / p).is_file()


@settings(max_examples=round(200 * SCALE), deadline=None)
@given(value=VALUES, sizes=st.sampled_from([(3,), (3, 4), (2,), (4,)]))
def test_numbers_of_any_value(value, sizes):
    try:
        out = numbers(value, sizes, "start")
    except HoigenError as e:
        one_line(e)
        return
    assert len(out) in sizes and all(math.isfinite(v) and abs(v) <= 1e4 for v in out)


@settings(max_examples=round(150 * SCALE), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(fields=st.dictionaries(st.sampled_from((*PLAIN_FIELDS, "object", "scene", "tasks", "start_pose")),
                              VALUES, max_size=5))  # fmt: skip
def test_http_bodies_drawn_by_hypothesis(app, fields):
    body = {"object": "chair", "samples": 1, "hold_seconds": 0, **fields}
    text = json.dumps(body, allow_nan=True).encode()
    answer = app.answer(app.client.post("/generate", content=text))
    assert answer in ("clean", "accepted")
