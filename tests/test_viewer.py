"""The HTML viewer: page content and size, view_dir, and a real headless Chromium rendering it
(skipped where ``chromium`` is not installed: apt-get install chromium)."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from hoigen.export.files import write_npz
from hoigen.viz import viewer
from hoigen.viz.viewer import OBJECT_COLOUR, SAMPLE_COLOURS, THREE_JS, view_dir, write_viewer
from test_export import real_clip_sequence, stool, synthetic_sequence

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
REPO = Path(__file__).resolve().parents[1]


def page_data(path: Path) -> dict:
    text = path.read_text(encoding="utf-8")
    m = re.search(r'<script type="application/json" id="hoigen-data">(.*?)</script>', text, re.S)
    return json.loads(m.group(1))


def test_vendored_three_is_small_and_licensed():
    head = THREE_JS.read_text(encoding="utf-8")[:800]
    assert "0.187.0" in head and "MIT" in head
    assert THREE_JS.stat().st_size < 700_000
    assert "MIT License" in (THREE_JS.parent / "LICENSE-three.txt").read_text(encoding="utf-8")


def test_page_is_self_contained_and_small(tmp_path):
    seqs = [synthetic_sequence(T=720, seed=s, start=(0.3 * s, 0.0)) for s in range(3)]
    seqs[0].labels[:] = -1
    path = write_viewer(tmp_path / "v.html", seqs, stool(), title="three <samples>")
    text = path.read_text(encoding="utf-8")
    assert path.stat().st_size < 5_000_000
    assert not re.search(r"<script[^>]*\bsrc=|<link\b|<img\b|@import|fetch\(", text)  # nothing loaded
    assert "<title>three &lt;samples&gt;</title>" in text
    data = page_data(path)
    assert [s["name"] for s in data["samples"]] == ["sample_0", "sample_1", "sample_2"]
    pos = np.array(data["samples"][1]["positions"]).reshape(720, 22, 3) / 1000.0
    assert np.abs(pos - seqs[1].positions).max() <= 0.0005 + 1e-9  # rounded to mm
    assert data["samples"][0]["labels"][0] == -1 and data["samples"][1]["phases"]["approach"] == [0, 359]
    assert len(data["object"]["faces"]) == 3 * len(stool().faces)
    assert not list(tmp_path.glob("*.tmp"))


def test_view_dir(tmp_path):
    for i in (10, 2):
        write_npz(tmp_path / f"sample_{i}.npz", synthetic_sequence(T=5, seed=i))
    stool().export(tmp_path / "object.obj")
    path = view_dir(tmp_path)
    assert path == tmp_path / "viewer.html"
    data = page_data(path)
    assert [s["name"] for s in data["samples"]] == ["sample_2", "sample_10"]  # natural order
    assert data["object"] is not None
    (tmp_path / "empty").mkdir()
    with pytest.raises(viewer.HoigenError, match="sample_"):
        view_dir(tmp_path / "empty")


def _hue_sat_val(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """HSV of (N, 3) uint8 pixels: hue in degrees [0, 360), saturation, value in [0, 1]."""
    c = rgb.astype(np.float64) / 255.0
    mx, mn = c.max(axis=1), c.min(axis=1)
    d = np.where(mx - mn > 1e-9, mx - mn, 1.0)
    r, g, b = c.T
    h = np.select([mx == r, mx == g], [((g - b) / d) % 6, (b - r) / d + 2], (r - g) / d + 4) * 60.0
    return h, np.where(mx > 0, (mx - mn) / np.maximum(mx, 1e-9), 0.0), mx


def colour_counts(png: Path, colours: dict[str, str]) -> dict[str, int]:
    """Pixels per named colour, matched by hue (+-12 degrees) among saturated pixels: lighting
    scales a lit surface's RGB but keeps its hue; the grey grid and background have none."""
    from PIL import Image

    with Image.open(png) as im:
        rgb = np.asarray(im.convert("RGB")).reshape(-1, 3)
    h, s, v = _hue_sat_val(rgb)
    strong = (s > 0.3) & (v > 0.15)
    out = {}
    for name, hexc in colours.items():
        ref = _hue_sat_val(np.array([[int(hexc[i : i + 2], 16) for i in (1, 3, 5)]]))[0][0]
        dh = np.abs((h - ref + 180.0) % 360.0 - 180.0)
        out[name] = int(np.sum(strong & (dh < 12.0)))
    return out


def chromium_screenshot(url: str, png: Path, size=(800, 600)) -> list[str]:
    """Load ``url`` in headless Chromium (SwiftShader WebGL), screenshot it; the CONSOLE lines."""
    cmd = [
        CHROMIUM, "--headless=new", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
        "--disable-background-networking", "--enable-logging=stderr", "--virtual-time-budget=8000",
        f"--window-size={size[0]},{size[1]}", f"--user-data-dir={png.parent / 'chromium-profile'}",
        f"--screenshot={png}", url,
    ]  # fmt: skip
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=90, cwd=png.parent)
    assert png.exists(), run.stderr[-3000:]
    return [ln for ln in run.stderr.splitlines() if "CONSOLE" in ln]


@pytest.mark.slow  # more than 2 s: CI runs it (.ci/run), the default run does not
@pytest.mark.skipif(CHROMIUM is None, reason="chromium not installed (apt-get install chromium)")
def test_viewer_renders_in_chromium(tmp_path):
    samp = Path(os.environ.get("HOIGEN_DATA", REPO.parent / "shared" / "data")) / "samp"
    if (samp / "index.json").exists():  # a real clip sitting down on an armchair
        pairs = [real_clip_sequence(samp, start=s, T=150) for s in (300, 330)]
        seqs, mesh, t = [p[0] for p in pairs], pairs[0][1], 4.0
    else:
        seqs, mesh, t = (
            [synthetic_sequence(T=60), synthetic_sequence(T=60, seed=1, start=(0.4, 0.3))],
            stool(),
            1.0,
        )
    page = write_viewer(tmp_path / "viewer.html", seqs, mesh)
    colours = {"sample_0": SAMPLE_COLOURS[0], "sample_1": SAMPLE_COLOURS[1], "object": OBJECT_COLOUR}

    shots = {}
    for key, query in (("all", f"?t={t}&paused=1"), ("one", f"?t={t}&paused=1&sample=1")):
        png = tmp_path / f"shot_{key}.png"
        console = chromium_screenshot(page.as_uri() + query, png)
        assert len(console) == 1 and "hoigen viewer ready: 2 samples" in console[0], console
        shots[key] = colour_counts(png, colours)
    all_, one = shots["all"], shots["one"]
    assert all_["sample_0"] > 300 and all_["sample_1"] > 300 and all_["object"] > 1500, shots
    assert one["sample_0"] < 20 and one["sample_1"] > 300 and one["object"] > 1500, shots  # selection works
