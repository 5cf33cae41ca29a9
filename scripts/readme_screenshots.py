"""The README's pictures of the Training and Study pages, made from a real server and
Chromium: `python scripts/readme_screenshots.py` (after `make test` has installed
everything) writes docs/images/training-epochs.png, training-report.png,
study-results.png, study-trial.png, study-tlx.png and study-history.png.

The data are made up for the pictures: the training recording is the wrist model's
gestures performed by a synthetic watch (as tests/browser/test_training.py does), and
the study's trial times and SUS answers are drawn at random around plausible values.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
from playwright.sync_api import sync_playwright

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from server.recognition.synthetic import synth_gesture  # noqa: E402
from tests.browser.conftest import ARGS, CHROMIUM  # noqa: E402
from tests.browser.test_training import REACTION_ROWS, WATCH_DRIVER  # noqa: E402
from tests.support.pages import open_console, open_paired_watch  # noqa: E402
from tests.support.server import ServerProcess  # noqa: E402
from tests.support.streams import rest_stream  # noqa: E402

IMAGES = ROOT / "docs" / "images"
COURSE_MEANS = {"slalom": (34.0, 41.0), "targets": (52.0, 60.0), "building": (95.0, 104.0)}


def rows(samples: np.ndarray) -> list:
    return np.asarray(samples).round(5).tolist()


def study_csv(rng: np.random.Generator, participants: int = 10) -> str:
    # Timed Start to Stop (manual): the run-sheet picture's trial is stopped where it
    # started, which a course-timed study refuses.
    lines = ["participant,interface,course,travel_time_s,pins,study_timing"]
    for p in range(1, participants + 1):
        skill = rng.normal(1.0, 0.12)
        for course, (watch, remote) in COURSE_MEANS.items():
            for interface, mean in (("smartwatch", watch), ("remote", remote)):
                time_s = mean * skill * rng.normal(1.0, 0.08)
                pins = int(rng.poisson(0.6 if course == "slalom" else 0.2))
                lines.append(f"P{p:02d},{interface},{course},{time_s:.1f},{pins},manual")
    return "\n".join(lines) + "\n"


def sus_items(rng: np.random.Generator, leaning: float) -> list[int]:
    """Ten SUS answers (1..5); leaning > 0 is kinder to the interface."""
    out = []
    for item in range(1, 11):
        positive = item % 2 == 1
        centre = 3.0 + (leaning if positive else -leaning)
        out.append(int(np.clip(round(rng.normal(centre, 0.7)), 1, 5)))
    return out


def make_study(server: ServerProcess, rng: np.random.Generator) -> int:
    with server.client(admin=True) as api:
        imported = api.post("/api/study/import", params={"study": "Wrist vs remote"},
                            content=study_csv(rng), headers={"content-type": "text/csv"})
        imported.raise_for_status()
        study = next(s for s in api.get("/api/study/studies").json()["studies"]
                     if s["name"] == "Wrist vs remote")
        listed = api.get(f"/api/study/studies/{study['id']}/participants").json()
        for participant in listed["participants"]:
            for interface, leaning in (("smartwatch", 1.1), ("remote", 0.7)):
                api.post(f"/api/study/participants/{participant['id']}/questionnaires",
                         json={"interface": interface, "instrument": "sus",
                               "answers": {"items": sus_items(rng, leaning)}}
                         ).raise_for_status()
        return study["id"]


def training_pictures(browser, server: ServerProcess) -> None:
    console = open_console(browser, server)
    console.set_viewport_size({"width": 1280, "height": 900})
    code = console.text_content("#pairing-code").strip()
    context, watch = open_paired_watch(browser, server, code)
    rng = np.random.default_rng(3)
    gestures = {name: rows(synth_gesture(name, 50.0, "right", rng, margin=0.0))
                for name in ("circle", "up", "down")}
    watch.evaluate(WATCH_DRIVER, [rows(rest_stream(10.0)), gestures, REACTION_ROWS])
    server.wait_for(lambda s: s["watch"]["connected"] and not s["stale"], 10.0)
    console.click("#nav a[data-page='training']")
    console.wait_for_selector("#tr-start", timeout=5000)
    console.fill("#tr-participant", "P01")
    for name in ("circle", "up", "down"):
        console.check(f"#tr-g-{name}")
    console.fill("#tr-reps", "4")
    console.fill("#tr-period", "2")
    console.click("#tr-start")
    console.wait_for_selector("#tr-stop:not([hidden])", timeout=5000)
    console.wait_for_selector("#tr-stop[hidden]", state="attached", timeout=60000)
    console.wait_for_selector("#tr-epochs .tr-accept", timeout=20000)
    console.locator(".tr-view").screenshot(path=str(IMAGES / "training-epochs.png"))
    console.click("#tr-accept-all")
    console.click("#tr-save")
    console.wait_for_function(
        "() => document.querySelector('[data-role=\"dirty\"]').textContent === 'saved'",
        timeout=5000)
    console.click("#tr-build")
    console.wait_for_selector("#tr-report #tr-accuracy", timeout=30000)
    console.locator("#tr-report").screenshot(path=str(IMAGES / "training-report.png"))
    watch.evaluate("clearInterval(window.__driver)")
    context.close()
    console.close()


def study_pictures(browser, server: ServerProcess, study_id: int) -> None:
    console = open_console(browser, server)
    console.set_viewport_size({"width": 1024, "height": 2400})  # all of the course painted
    console.goto(f"{server.base_url}/console/#/study/{study_id}/results")
    console.wait_for_selector(".rs-course[data-course='slalom'] svg.plot-paired", timeout=10000)
    console.locator(".rs-course[data-course='slalom']").screenshot(
        path=str(IMAGES / "study-results.png"))
    # A new participant's run sheet with the first trial running (a smartwatch trial:
    # the runner starts it only with a watch connected).
    with server.client(admin=True) as api:
        code = api.get("/api/rigs/sim/pairing").json()["code"]
    context, watch = open_paired_watch(browser, server, code)
    with server.client(admin=True) as api:
        participant = api.post(f"/api/study/studies/{study_id}/participants",
                               json={"consent": True}).json()
        trial = api.get(f"/api/study/participants/{participant['id']}/run-sheet"
                        ).json()["trials"][0]
        api.post(f"/api/study/trials/{trial['id']}/start", json={"rig": "sim"}
                 ).raise_for_status()
    console.set_viewport_size({"width": 1024, "height": 768})
    console.goto(f"{server.base_url}/console/#/study/{study_id}/p/{participant['id']}")
    console.wait_for_selector("#sr-timer", timeout=10000)
    console.wait_for_timeout(2500)  # the timer shows a few seconds
    console.screenshot(path=str(IMAGES / "study-trial.png"))
    with server.client(admin=True) as api:
        api.post(f"/api/study/trials/{trial['id']}/stop", json={"pins": 1}
                 ).raise_for_status()
        api.patch(f"/api/study/trials/{trial['id']}",
                  json={"travel_time_s": 36.4, "pins": 2,
                        "reason": "video review: a second pin was touched"}
                  ).raise_for_status()
    context.close()
    # The participant's TLX: the pairs in this participant's own order, sliders unset.
    console.goto(f"{server.base_url}/console/#/study/{study_id}/p/{participant['id']}"
                 f"/tlx/{trial['interface']}")
    console.wait_for_selector(".sq-pair", timeout=10000)
    console.locator("#tlx-mental").fill("35")
    console.locator(".sq-pair").nth(0).locator(".sq-pick").nth(1).click()
    console.set_viewport_size({"width": 1024, "height": 1400})
    console.screenshot(path=str(IMAGES / "study-tlx.png"))
    # The run sheet's history of that participant, newest first.
    console.set_viewport_size({"width": 1024, "height": 768})
    console.goto(f"{server.base_url}/console/#/study/{study_id}/p/{participant['id']}")
    console.wait_for_selector("#sr-history .sx-history-entry", timeout=10000)
    console.locator("#sr-history").screenshot(path=str(IMAGES / "study-history.png"))
    console.close()


def main() -> None:
    IMAGES.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        server = ServerProcess(Path(tmp) / "data").start()
        try:
            study_id = make_study(server, np.random.default_rng(11))
            with sync_playwright() as playwright:
                browser = playwright.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
                training_pictures(browser, server)
                study_pictures(browser, server, study_id)
                browser.close()
        finally:
            server.stop()
    for name in ("training-epochs", "training-report", "study-results", "study-trial",
                 "study-tlx", "study-history"):
        print(IMAGES / f"{name}.png")


if __name__ == "__main__":
    main()
