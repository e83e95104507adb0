"""The one player both pages share (``hoigenPlayer`` in ``viz/assets/skeleton.js``), run in node
with stand-ins for the page's elements (skipped without node): the viewer's page and ``hoigen
serve``'s call it and no longer carry a player of their own."""

import json
import shutil
import subprocess
from pathlib import Path

import pytest

ASSETS = Path(__file__).resolve().parents[1] / "src" / "hoigen"
NODE = shutil.which("node")

SCRIPT = r"""
const fs = require('fs'), vm = require('vm');
const el = () => ({value: 'all', max: '0', textContent: '', innerHTML: '', onclick: null, oninput: null});
const keys = [];
const ctx = {
  document: {createElement: () => {  // esc(): a span whose innerHTML is its text (no markup in the tests)
    const d = {};
    Object.defineProperty(d, 'innerHTML', {get: () => d.textContent});
    return d;
  }},
  window: {addEventListener: (k, f) => keys.push(f)},
  console,
};
vm.createContext(ctx);
vm.runInContext(fs.readFileSync(process.argv[2], 'utf8'), ctx);
const ui = {sel: el(), play: el(), scrub: el(), time: el(), labels: el()};
const posed = [];
const sample = (name, T) => ({name, T, fps: 30, color: '#000', labels: Array(T).fill(0),
  phases: {approach: [0, T - 1]}, group: {}, path: {}, pose: (f) => posed.push([name, f])});
const samples = [sample('a', 31), sample('b', 61)];
const p = ctx.hoigenPlayer(ui, () => samples, () => ['Idle']);
const out = {};
p.t = 0.5; p.show();
out.half = {posed: posed.splice(0), scrubMax: ui.scrub.max, scrub: ui.scrub.value, time: ui.time.textContent,
  play: ui.play.textContent, lines: ui.labels.innerHTML.split('</div>').length - 1};
ui.sel.value = '0'; let called = 0; p.onSample = () => called++; ui.sel.onchange();
out.one = {posed: posed.splice(0), visible: [samples[0].group.visible, samples[1].group.visible], called,
  scrubMax: ui.scrub.max};
p.advance(0.6); out.looped = p.t;
ui.scrub.value = '15'; ui.scrub.oninput(); out.scrubbed = [p.t, p.playing, ui.play.textContent];
p.advance(0.3); out.paused = p.t;
keys[0]({code: 'Space', target: {tagName: 'CANVAS'}, preventDefault: () => {}}); out.space = p.playing;
keys[0]({code: 'Space', target: {tagName: 'INPUT'}, preventDefault: () => {}}); out.spaceInInput = p.playing;
console.log(JSON.stringify(out));
"""


@pytest.mark.skipif(NODE is None, reason="node not installed")
def test_the_shared_player_poses_selects_loops_scrubs_and_pauses(tmp_path):
    script = tmp_path / "player.js"
    script.write_text(SCRIPT)
    run = subprocess.run([NODE, str(script), str(ASSETS / "viz" / "assets" / "skeleton.js")],
                         capture_output=True, text=True, check=True)  # fmt: skip
    out = json.loads(run.stdout)
    half = out["half"]
    assert half["posed"] == [["a", 15], ["b", 15]] and half["lines"] == 2
    assert (half["scrubMax"], half["scrub"], half["play"]) == ("60", "15", "pause")  # 2 s of b at 30 fps
    assert half["time"] == "t = 0.50 s / 2.00 s"
    one = out["one"]  # sample 0 alone: only it is posed and shown, its 1 s is the timeline
    assert one["posed"] == [["a", 15]] and one["visible"] == [True, False] and one["called"] == 1
    assert one["scrubMax"] == "30"
    assert out["looped"] == 0  # 0.5 + 0.6 s passes sample 0's end: back to the start
    assert out["scrubbed"] == [0.5, False, "play"] and out["paused"] == 0.5  # a scrub pauses
    assert out["space"] is True and out["spaceInInput"] is True  # space plays; in a field it types


def test_both_pages_use_the_shared_player_and_carry_none_of_their_own():
    from hoigen.viz.viewer import _JS

    app = (ASSETS / "serve" / "assets" / "app.js").read_text()
    for page in (_JS, app):
        assert "hoigenPlayer(" in page and "function show()" not in page and "const duration" not in page
