"""The console's Training page in real Chromium, with a real watch page: record prompted
gestures (the watch page performs each prompted gesture shortly after its prompt, from
the wrist model), open the recording, drag an epoch boundary, accept all, save, build a
template set, activate it and use it for the rig; then an "up" is recognised with it."""

from __future__ import annotations

import numpy as np

from server.recognition.synthetic import synth_gesture
from tests.support.pages import WAIT_MS, WAIT_S, open_console, open_paired_watch
from tests.support.stored_sets import rewrite_stored_set
from tests.support.streams import rest_stream

REACTION_ROWS = 20  # 0.4 s at 50 Hz

# Streams devicemotion at 50 Hz from a looping rest stream; whenever the watch shows a new
# prompt ("up 1/3"), performs that gesture REACTION_ROWS samples later. window.__perform
# queues a gesture by name.
WATCH_DRIVER = """
([rest, gestures, reactionRows]) => {
  const deg = 180 / Math.PI;
  const queue = [];
  let n = 0;
  let last = (document.querySelector('#gesture').textContent || '').trim();
  window.__performed = [];
  window.__perform = (name) => {
    for (let i = 0; i < reactionRows; i++) queue.push(rest[(n + i) % rest.length]);
    queue.push(...gestures[name]);
    window.__performed.push(name);
  };
  window.__driver = setInterval(() => {
    const text = (document.querySelector('#gesture').textContent || '').trim();
    const m = /^(\\w+) \\d+\\/\\d+$/.exec(text);
    if (text !== last && m && gestures[m[1]]) window.__perform(m[1]);
    last = text;
    const [ax, ay, az, gx, gy, gz] = queue.length ? queue.shift() : rest[n % rest.length];
    n += 1;
    window.dispatchEvent(new DeviceMotionEvent('devicemotion', {
      accelerationIncludingGravity: {x: ax, y: ay, z: az},
      acceleration: {x: 0, y: 0, z: 0},
      rotationRate: {alpha: gz * deg, beta: gx * deg, gamma: gy * deg},
      interval: 20}));
  }, 20);
}
"""


def _rows(samples: np.ndarray) -> list:
    return np.asarray(samples).round(5).tolist()


def test_record_review_build_and_use_templates(browser, server):
    console = open_console(browser, server)
    code = console.text_content("#pairing-code").strip()
    context, watch = open_paired_watch(browser, server, code)

    rng = np.random.default_rng(21)
    gestures = {name: _rows(synth_gesture(name, 50.0, "right", rng, margin=0.0))
                for name in ("up", "down")}
    watch.evaluate(WATCH_DRIVER, [_rows(rest_stream(10.0)), gestures, REACTION_ROWS])
    state = server.wait_for(lambda s: s["watch"]["connected"] and not s["stale"], WAIT_S)
    assert state["watch"]["connected"] and not state["stale"], state

    # Start a recording on the Training page.
    console.click("#nav a[data-page='training']")
    console.wait_for_selector("#tr-start", timeout=WAIT_MS)
    assert console.is_checked("#tr-g-circle")
    assert console.input_value("#tr-reps") == "20"
    console.fill("#tr-participant", "P01")
    console.uncheck("#tr-g-circle")
    console.check("#tr-g-up")
    console.check("#tr-g-down")
    console.fill("#tr-reps", "3")
    console.fill("#tr-period", "2")
    console.click("#tr-start")
    console.wait_for_selector("#tr-stop:not([hidden])", timeout=WAIT_MS)
    console.wait_for_function(
        "() => /\\d+ \\/ 6/.test(document.querySelector('#tr-progress').textContent)",
        timeout=WAIT_MS)

    # It finishes (6 prompts, 2 s apart) and opens by itself; it is in the list too.
    console.wait_for_selector("#tr-stop[hidden]", state="attached", timeout=40000)
    console.wait_for_selector("#tr-recordings [data-id]", timeout=WAIT_MS)
    console.wait_for_selector("#tr-epochs .tr-accept", timeout=WAIT_MS)
    assert len(watch.evaluate("window.__performed")) == 6
    recording_id = int(console.get_attribute(".tr-view", "data-recording"))
    console.click(f"#tr-recordings [data-id='{recording_id}']")
    console.wait_for_selector("#tr-epochs .tr-accept", timeout=WAIT_MS)
    with server.client(admin=True) as c:
        recording = c.get(f"/api/recordings/{recording_id}", params={"samples": False}).json()
    assert recording["participant"] == "P01"
    epochs = recording["epochs"]
    assert len(epochs) == 6 and {e["gesture"] for e in epochs} == {"up", "down"}

    # Drag the first epoch's end a little to the right.
    first = epochs[0]
    plot = console.locator("#tr-plot")
    box = plot.bounding_box()
    left, right, t0, t1 = (float(plot.get_attribute(f"data-{k}"))
                           for k in ("left", "right", "t0", "t1"))
    x = box["x"] + left + (first["end_ms"] - t0) / (t1 - t0) * (right - left)
    y = box["y"] + box["height"] / 2
    console.mouse.move(x, y)
    console.mouse.down()
    console.mouse.move(x + 10, y, steps=5)
    console.mouse.up()
    console.wait_for_function(
        "() => document.querySelector('[data-role=\"dirty\"]').textContent.includes('unsaved')",
        timeout=WAIT_MS)

    console.click("#tr-accept-all")
    console.click("#tr-save")
    console.wait_for_function(
        "() => document.querySelector('[data-role=\"dirty\"]').textContent === 'saved'",
        timeout=WAIT_MS)
    with server.client(admin=True) as c:
        saved = c.get(f"/api/recordings/{recording_id}", params={"samples": False}).json()
    assert all(e["status"] == "accepted" for e in saved["epochs"])
    moved = next(e for e in saved["epochs"] if e["id"] == first["id"])
    assert moved["end_ms"] > first["end_ms"]
    assert moved["start_ms"] == first["start_ms"]

    # Build: the report at once.
    console.click("#tr-build")
    console.wait_for_selector("#tr-report #tr-accuracy", timeout=WAIT_MS)
    accuracy = console.text_content("#tr-accuracy")
    assert accuracy.strip().endswith("%"), accuracy
    assert console.locator("#tr-report .tr-conf-cell").count() == 4
    assert console.locator("#tr-report .tr-gesture").count() == 2

    console.click("#tr-activate")
    console.wait_for_function(
        "() => document.querySelector('[data-role=\"set-state\"]').textContent"
        ".includes('active') && !document.querySelector('[data-role=\"set-state\"]')"
        ".textContent.includes('not active')", timeout=WAIT_MS)
    console.click("#tr-use")
    console.wait_for_function(
        "() => document.querySelector('#tr-source').textContent.includes('P01')", timeout=WAIT_MS)
    templates = server.rig()["templates"]
    assert templates["source"] in ("participant", "shared"), templates
    assert templates["participant"] == "P01"
    assert console.get_attribute("#tr-source", "data-source") == templates["source"]

    # An "up" is now recognised with the participant's templates and acknowledged.
    buzzes = len(watch.evaluate("window.__vibrations"))
    watch.evaluate("window.__perform('up')")
    watch.wait_for_function(
        "() => document.querySelector('#gesture').textContent.trim().toLowerCase() === 'up'",
        timeout=WAIT_MS)
    assert len(watch.evaluate("window.__vibrations")) > buzzes
    assert server.wait_for(lambda s: (s["last_gesture"] or {}).get("gesture") == "up",
                           WAIT_S)["last_gesture"]["gesture"] == "up"

    # Damaged in the database, the set is passed over: the rig falls back to the
    # starters (no shared set) and the page says which set and why.
    assert console.is_hidden("#tr-source-problems")
    with server.client(admin=True) as c:
        [built] = c.get("/api/template-sets").json()["template_sets"]
    rewrite_stored_set(server.data_dir, built["id"], lambda template: template.pop("signal"))
    console.click("#tr-use")
    console.wait_for_selector("#tr-source-problems", state="visible", timeout=WAIT_MS)
    problem = console.text_content("#tr-source-problems")
    who = "shared" if built["participant"] is None else "participant"
    assert f"template set {built['id']} ({who}) cannot be used" in problem, problem
    assert "signal" in problem, problem
    assert console.get_attribute("#tr-source", "data-source") == "starters"

    watch.evaluate("clearInterval(window.__driver)")
    context.close()
    console.close()
