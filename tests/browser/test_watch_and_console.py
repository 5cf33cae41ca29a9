"""The watch page and the console in real Chromium: pair, Start, synthetic devicemotion
for a Circle and a tilt; the robot moves on the console and the watch vibrated."""

from __future__ import annotations

import math

from tests.support.pages import WAIT_MS, WAIT_S, open_console, open_paired_watch
from tests.support.streams import drive_stream

# Dispatches W3C devicemotion events from (ax, ay, az, gx, gy, gz) rows at the given
# period: rotationRate in deg/s with alpha about z, beta about x, gamma about y.
PLAY_MOTION = """
([rows, periodMs]) => new Promise((resolve) => {
  const deg = 180 / Math.PI;
  let i = 0;
  const timer = setInterval(() => {
    if (i >= rows.length) { clearInterval(timer); resolve(i); return; }
    const [ax, ay, az, gx, gy, gz] = rows[i++];
    window.dispatchEvent(new DeviceMotionEvent('devicemotion', {
      accelerationIncludingGravity: {x: ax, y: ay, z: az},
      acceleration: {x: 0, y: 0, z: 0},
      rotationRate: {alpha: gz * deg, beta: gx * deg, gamma: gy * deg},
      interval: periodMs}));
  }, periodMs);
})
"""


def _pose(page) -> tuple[float, float]:
    x = float(page.text_content("#pose [data-role='x']").replace("\u2212", "-"))
    y = float(page.text_content("#pose [data-role='y']").replace("\u2212", "-"))
    return x, y


def test_drive_from_the_watch_page_seen_on_theopen_console(browser, server):
    console = open_console(browser, server)
    assert console.text_content("#mode").strip() == "Autonomous"
    code = console.text_content("#pairing-code").strip()
    assert code == server.pairing_code()

    context, watch = open_paired_watch(browser, server, code)
    # Connected; stale until samples flow.
    console.wait_for_selector("#watch:not([data-state='disconnected'])", timeout=WAIT_MS)

    samples, _ = drive_stream(roll_angle=math.radians(30.0), hold=2.0)
    before = _pose(console)
    watch.evaluate(PLAY_MOTION, [samples.round(5).tolist(), 20])

    assert watch.text_content("#mode").strip() == "Teleoperated"
    assert watch.text_content("#gesture").strip().lower() == "circle"
    vibrations = watch.evaluate("window.__vibrations")
    assert [80] in vibrations, vibrations
    # The console shows the robot having driven forward.
    console.wait_for_function(
        "() => parseFloat(document.querySelector(\"#pose [data-role='x']\").textContent"
        ".replace('\u2212', '-')) > 0.3", timeout=WAIT_MS)
    after = _pose(console)
    assert after[0] - before[0] > 0.3
    assert console.text_content("#mode").strip() == "Teleoperated"
    assert server.rig()["pose"]["x"] > 0.3
    # The stream stops: the watch and the console say stale, the robot stops.
    console.wait_for_selector("#watch[data-state='stale']", timeout=WAIT_MS)
    watch.wait_for_selector("#stale:not([hidden])", timeout=WAIT_MS)
    assert server.wait_for(lambda s: s["v"] == 0.0, WAIT_S)["v"] == 0.0
    context.close()
    console.close()


def test_console_estop_stops_and_blocks_teleoperation(browser, server):
    console = open_console(browser, server)
    # The page's timers stand still until told (Playwright's clock: installed, it still
    # runs with the wall clock, so it is paused a second ahead): the release guard's
    # 1.5 s is then the page's own, however slowly a loaded machine runs this test.
    console.clock.install()
    console.clock.pause_at(console.evaluate("Date.now()") + 1000)
    console.click("#estop")
    console.wait_for_selector("#estop-banner:not([hidden])", timeout=WAIT_MS)
    assert server.rig()["estop"] is True
    assert console.text_content("#estop").strip() == "Release E-STOP"
    # The second tap of a double press does not release it...
    console.click("#estop")
    assert server.rig()["estop"] is True
    assert console.get_attribute("#estop", "data-guard") == "on"
    # ...a tap once the button offers release does.
    console.clock.run_for(2000)
    console.wait_for_selector("#estop:not([data-guard])", timeout=WAIT_MS)
    console.click("#estop")
    console.wait_for_function("() => document.querySelector('#estop').textContent.trim()"
                              " === 'E-STOP'", timeout=WAIT_MS)
    assert server.rig()["estop"] is False
    console.close()


def test_the_study_training_and_devices_pages_have_an_estop_and_esc(browser, server):
    console = open_console(browser, server)
    for page in ("study", "training", "devices"):
        console.goto(f"{server.base_url}/console/#/{page}")
        button = console.locator("#shell-estop")
        button.wait_for(state="visible", timeout=WAIT_MS)
        if page == "training":
            console.keyboard.press("Escape")
        else:
            button.click()
        console.wait_for_selector("#estop-banner:not([hidden])", timeout=WAIT_MS)
        assert server.rig()["estop"] is True
        with server.client(admin=True) as api:
            assert api.post("/api/rigs/sim/estop", json={"engaged": False}).status_code == 200
        console.wait_for_selector("#estop-banner[hidden]", state="attached", timeout=WAIT_MS)
    console.goto(f"{server.base_url}/console/#/live")
    console.wait_for_selector("#estop")
    assert console.locator("#shell-estop").is_hidden()  # the big one is there
    console.close()


def test_watch_page_rejects_a_wrong_code_plainly(browser, server):
    page = browser.new_page(viewport={"width": 360, "height": 360})
    page.goto(f"{server.base_url}/watch/")
    wrong = f"{(int(server.pairing_code()) + 1) % 1000000:06d}"
    page.fill("#code", wrong)
    page.click("#pair")
    page.wait_for_function("() => document.querySelector('#message').textContent"
                           ".includes('wrong or expired')", timeout=WAIT_MS)
    page.close()
