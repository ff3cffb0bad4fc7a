"""The control panel and the viser scene in a real browser: Debian's Chromium driven by
Playwright against a real ``lcn serve`` (simulated rig, SQLite registry, job workers)."""

from __future__ import annotations

import contextlib
import io
import math
import os
import re
import time

import numpy as np
import pytest
from PIL import Image

from app.console import RigClient, ServerRefused
from app.rig_service import DASHBOARD_HOLDER
from app.viz.chromium import launch, missing_reason
from tests.serving import lcn_serve, served_module
from tests.waiting import HANG_S, eventually

pytestmark = pytest.mark.slow
TOKEN = "browser-token-0123456789abcdef"
SHORT = {
    "preset": "fast",
    "stage": 1,
    "eval_every": 100_000,
    "eval_episodes": 100,
    "final_eval_episodes": 1_000,
}

_missing = missing_reason()
if _missing:
    if os.environ.get("LCN_REQUIRE_BROWSER") == "1":
        raise RuntimeError(_missing + " (LCN_REQUIRE_BROWSER=1)")
    pytest.skip(_missing, allow_module_level=True)

from playwright.sync_api import expect, sync_playwright  # noqa: E402

# Every wait is for an event, with a limit that only catches a hang: a busy machine (CI beside
# other work) can take seconds for what takes milliseconds here, and Playwright's default is 5 s.
HANG_MS = int(HANG_S * 1000)
expect.set_options(timeout=HANG_MS)


server = served_module("browser", TOKEN, rig_time_scale="4")


@pytest.fixture(scope="module")
def rest(server):
    return RigClient(server, TOKEN)


@pytest.fixture(scope="module")
def browser():
    with sync_playwright() as playwright:
        chromium = launch(playwright)
        yield chromium
        chromium.close()


SCENE_LEFT_OUT = "<!doctype html><title>the viser scene, left out of this test</title>"


def new_context(browser, scene: bool = False):
    """A browser context whose every action waits as long as an expectation does (Playwright's
    default is 30 s, a race against a busy machine). Without ``scene`` the viser scene's frame
    is an empty page: three.js on Chromium's software WebGL redraws it continuously, a core's
    worth of CPU the tests that do not look at the scene would take from the rest of the suite
    (the scene's own test asks for it: ``@pytest.mark.viser_scene``)."""
    context = browser.new_context(viewport={"width": 1280, "height": 800})
    context.set_default_timeout(HANG_MS)
    if not scene:
        context.route(
            "**/viser/**", lambda route: route.fulfill(content_type="text/html", body=SCENE_LEFT_OUT)
        )
    return context


@pytest.fixture
def page(browser, server, request):
    """A logged-in tab (the token URL that ``lcn serve`` prints); its console errors fail the test."""
    context = new_context(browser, scene=request.node.get_closest_marker("viser_scene") is not None)
    tab = context.new_page()
    errors: list[str] = []
    tab.on("pageerror", lambda error: errors.append(str(error)))
    tab.goto(f"{server}/?token={TOKEN}")
    expect(tab.get_by_role("heading", name="Runs")).to_be_visible()
    yield tab
    context.close()
    # the panel's lease outlives its tab by up to 30 s (it lapses when unused): free the rig, so
    # the next test on this worker's dashboard starts with it free, whichever test that is
    panel = RigClient(server, TOKEN)
    with contextlib.suppress(ServerRefused):  # another holder's (a test's own REST lease): not the panel's
        panel.take_lease(DASHBOARD_HOLDER, join=True)
        panel.call("DELETE", "/api/rig/lease")
    assert not errors, f"the page raised: {errors}"


def test_without_the_token_the_panel_shows_the_login_page(browser, server):
    context = new_context(browser, scene=True)  # the scene's own answer: refused without the token
    tab = context.new_page()
    tab.goto(f"{server}/#/rig")
    expect(tab.get_by_label("Access token")).to_be_visible()
    assert "/login" in tab.url
    refused = tab.evaluate("fetch('/api/runs').then(r => r.status)")
    assert refused == 401
    assert tab.evaluate("fetch('/viser/').then(r => r.status)") == 401
    tab.get_by_label("Access token").fill("not-the-token-at-all")
    tab.get_by_role("button", name="Log in").click()
    expect(tab.get_by_role("alert")).to_contain_text("wrong token")
    tab.get_by_label("Access token").fill(TOKEN)
    tab.get_by_role("button", name="Log in").click()
    expect(tab.get_by_role("heading", name="Runs")).to_be_visible()
    assert tab.evaluate("fetch('/api/runs').then(r => r.status)") == 200
    context.close()


def launch_form(page):
    """The Launch page's form, set to train stage 1."""
    page.goto(page.url.split("#")[0] + "#/launch")
    form = page.locator("#launch-form")
    form.locator("select[name=stage]").select_option("1")
    return form


def test_launch_a_short_curriculum_and_watch_it_live(page, rest):
    form = launch_form(page)
    form.locator("input[name=seed]").fill("-3")
    form.get_by_role("button", name="Launch").click()
    expect(page.locator(".notice[data-kind=error]")).to_contain_text("Seed: must be ≥ 0")
    assert rest.call("GET", "/api/runs?kind=train")["total"] == 0  # refused in the browser: nothing sent

    form.locator("input[name=seed]").fill("11")
    form.locator("input[name=episodes]").fill("20000")
    page.locator("summary", has_text="Advanced").click()
    form.locator("input[name=eval_episodes]").fill("100")
    # the DQN's own settings, each with the limits the core declares once (lcn_core/settings.py)
    learning_rate = form.locator("[data-field=dqn] input[name=lr]")
    hint = form.locator("[data-field=dqn] [data-field=lr] .hint")
    expect(hint).to_contain_text("Learning rate. (> 0, ≤ 1)")
    learning_rate.fill("2")
    form.get_by_role("button", name="Check").click()
    expect(page.locator(".notice[data-kind=error]")).to_contain_text("dqn.Lr: must be > 0, ≤ 1")
    learning_rate.fill("0.002")
    form.get_by_role("button", name="Check").click()
    expect(page.locator("#resolved")).to_contain_text('"episodes": 20000')
    expect(page.locator("#resolved")).to_contain_text('"lr": 0.002')
    form.get_by_role("button", name="Launch").click()
    page.wait_for_url(re.compile(r"#/run/\d+$"))
    run_id = int(page.url.rsplit("/", 1)[1])
    # episodes arrive over server-sent events while the run trains: the counter says "(live)" while it runs
    expect(page.locator("#live-count")).to_contain_text("(live)", timeout=HANG_MS)
    expect(page.locator("#episodes tbody tr").first).to_be_visible(timeout=HANG_MS)
    assert page.locator("#curves canvas").count() >= 1
    # read in Python, not by a string of JavaScript: the panel's Content-Security-Policy has no eval
    count = lambda selector: int(page.locator(selector).inner_text().split()[0].replace(",", ""))  # noqa: E731
    first = count("#live-count")
    eventually(lambda: count("#live-count") > first, what="the live count growing")
    assert rest.call("GET", f"/api/runs/{run_id}")["status"] == "running"
    # the run card counts live, as the chart does
    shown = count("#fact-episodes")
    assert shown >= first and count("#fact-env-steps") > 0
    eventually(lambda: count("#fact-episodes") > shown, what="the run card's count growing")
    # smoothing: a rolling mean of 50 episodes by default, none at the slider's left end
    drawn = "(i) => document.querySelector('#curves').trainingChart.plot.data[i]"
    raw, smooth = page.evaluate(f"[({drawn})(1), ({drawn})(2)]")
    assert len(raw) == len(smooth) > 50 and raw != smooth
    assert max(smooth[50:]) - min(smooth[50:]) < max(raw[50:]) - min(raw[50:])  # smoother than raw
    page.locator("#curves-smoothing").fill("0")
    expect(page.locator("#curves-smoothing-value")).to_have_text("none")
    raw, smooth = page.evaluate(f"[({drawn})(1), ({drawn})(2)]")
    assert smooth[: len(raw) - 5] == raw[: len(raw) - 5]  # (the live tail may have grown between reads)
    success = page.evaluate(f"({drawn})(3)")
    assert all(v is None or 0.0 <= v <= 1.0 for v in success)  # the rolling success rate
    page.locator("#curves-x").select_option("env_steps")
    steps = page.evaluate(f"({drawn})(0)")
    assert steps == sorted(steps) and steps[-1] > len(steps)  # env steps, not episode numbers
    page.get_by_role("button", name="Cancel").click()
    expect(page.locator("h1 .badge")).to_have_text(re.compile("cancel"), timeout=HANG_MS)
    final = rest.wait_run(run_id)
    assert final["status"] in ("cancelled", "interrupted") and final["episode_count"] > first
    expect(page.locator("#live-count")).not_to_contain_text("(live)")  # the label is true once it ended
    assert count("#fact-episodes") == final["episode_count"]
    expect(page.get_by_role("button", name="Resume from checkpoint")).to_be_visible()


def scene_pixels(page) -> np.ndarray:
    """The viser scene's canvas (the iframe's left part, without its side panel), as RGB."""
    page.evaluate("window.scrollTo(0, 0)")  # the scene is at the page's top: all of it in view
    box = page.locator("#viser-frame").bounding_box()
    clip = {
        "x": box["x"] + 10,
        "y": box["y"] + 10,
        "width": box["width"] * 0.55,
        "height": box["height"] - 20,
    }
    return np.asarray(Image.open(io.BytesIO(page.screenshot(clip=clip))).convert("RGB"))


def wait_scene_drawn(page, before: np.ndarray, timeout: float = HANG_MS / 1000) -> int:
    """How many pixels of the scene's canvas changed from ``before``, once more than 200 have
    (software WebGL draws when it gets the core; a busy machine takes a while)."""
    deadline = time.monotonic() + timeout
    while True:
        changed = int((np.abs(scene_pixels(page).astype(int) - before.astype(int)).max(axis=2) > 40).sum())
        if changed > 200 or time.monotonic() > deadline:
            return changed
        time.sleep(0.2)


def scene_state(rest: RigClient) -> dict:
    return rest.call("GET", "/api/viz/scene")


def wait_scene(rest: RigClient, condition, timeout: float = HANG_MS / 1000) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        state = scene_state(rest)
        if condition(state):
            return state
        time.sleep(0.1)
    raise AssertionError(f"the scene never got there: {state}")


@pytest.mark.viser_scene
def test_rig_page_fires_legs_by_button_and_key_and_space_latches_the_estop(page, rest):
    page.goto(page.url.split("#")[0] + "#/rig")
    viser = page.frame_locator("#viser-frame")
    expect(viser.get_by_role("button", name="Fire middle")).to_be_visible(timeout=HANG_MS)
    page.locator("#on-time").fill("0.1")
    page.locator("#arm").click()
    expect(page.locator("#rig-state")).to_contain_text("ARMED")

    scene_before = scene_pixels(page)
    for how in ("button", "key"):
        for leg, name in ((2, "middle"), (1, "left"), (3, "right")):
            before = scene_state(rest)
            if how == "button":
                page.locator(f"#fire-{leg}").click()
            else:
                page.locator("h2", has_text="Fire a leg").click()  # the focus on the page, not in a field
                page.keyboard.press(str(leg))
            said = f"Fired leg {leg} ({name}): the spot hit the {name} leg"
            expect(page.locator("#rig-message")).to_contain_text(said)
            after = wait_scene(rest, lambda s, before=before: s["pose_updates"] > before["pose_updates"])
            if leg == 2:  # forward 2 mm, same heading
                assert math.dist(after["robot_mm"], before["robot_mm"]) == pytest.approx(2.0, abs=1e-6)
                assert after["robot_angle_deg"] == before["robot_angle_deg"]
            else:  # a 25 degree turn on the spot
                assert abs(after["robot_angle_deg"] - before["robot_angle_deg"]) == pytest.approx(25.0)
            x, y = after["robot_mm"]  # the viser scene's own status line shows the same pose
            expect(viser.get_by_text(f"robot at ({x:.2f}, {y:.2f}) mm")).to_be_visible()
    assert rest.call("GET", "/api/rig")["fires"] == 6
    assert wait_scene_drawn(page, scene_before) > 200, "the robot did not move on the scene's canvas"

    page.locator("#jog-step").click()  # typing in a field: the keys are the field's
    page.keyboard.press("2")
    page.keyboard.press("ArrowUp")
    time.sleep(1.0)
    assert rest.call("GET", "/api/rig")["fires"] == 6
    assert page.locator("#jog-step").input_value() == "12"  # the field took the key
    before = rest.call("GET", "/api/rig")["spot_mm"]
    page.locator("#jog-right").hover()
    page.mouse.down()  # press and hold: the spot keeps moving right
    eventually(lambda: rest.call("GET", "/api/rig")["spot_mm"][0] > before[0] + 0.3, what="a held move")
    page.mouse.up()
    expect(page.locator("#rig-message")).to_contain_text("Laser at")
    eventually(lambda: rest.call("GET", "/api/rig")["commands"] == 0, what="the hold released")
    assert rest.call("GET", "/api/rig")["spot_mm"][1] == pytest.approx(before[1], abs=0.05)
    page.locator("h2", has_text="Laser").click()
    page.keyboard.press("ArrowRight")  # a 12 mm jog: refused, in words, and nothing moves
    expect(page.locator("#rig-message")).to_contain_text("Not accepted: dx_mm")
    expect(page.locator("#rig-message")).to_contain_text("allowed: <= 10")
    page.locator("#jog-step").fill("1")

    spot = rest.call("GET", "/api/rig")["spot_mm"]
    page.locator("h2", has_text="Laser").click()
    page.keyboard.press("ArrowRight")
    expect(page.locator("#rig-message")).to_contain_text("Laser at")
    jogged = rest.call("GET", "/api/rig")["spot_mm"]
    assert jogged[0] - spot[0] == pytest.approx(1.0, abs=0.01) and jogged[1] == pytest.approx(
        spot[1], abs=0.01
    )
    wait_scene(rest, lambda s: s["spot_mm"] == pytest.approx(jogged, abs=1e-6))

    viser.get_by_role("button", name="Fire right").click()  # the viser scene's own button
    wait_scene(rest, lambda s: "fire ok: hit right" in s["last_message"])
    assert rest.call("GET", "/api/rig")["fires"] == 7

    page.keyboard.press("Space")
    expect(page.locator("#rig-state")).to_contain_text("ESTOPPED")
    expect(page.locator("#rig-badge")).to_contain_text("ESTOPPED")
    page.locator("#fire-2").click()
    expect(page.locator("#rig-message")).to_contain_text("estopped")  # refused, in words
    assert rest.call("GET", "/api/rig")["interlock"] == "estopped"
    assert rest.call("GET", "/api/rig")["fires"] == 7
    page.locator("#reset").click()
    expect(page.locator("#rig-state")).to_contain_text("DISARMED")
    expect(page.locator("#audit-rows")).to_contain_text("estop")


def test_replay_an_evaluation_trajectory_step_by_step(page, rest):
    body = {"baseline": "greedy", "stage": 4, "episodes": 200, "max_steps": [20], "trajectories": 2}
    run_id = rest.call("POST", "/api/evaluations", body)["id"]
    assert rest.wait_run(run_id)["status"] == "succeeded"
    recorded = rest.call("GET", f"/api/runs/{run_id}/trajectories/1")
    page.goto(page.url.split("#")[0] + f"#/replay?run={run_id}&index=1")
    last = len(recorded["poses"]) - 1
    expect(page.locator("#replay-step-label")).to_have_text(f"step 0 of {last}")
    page.locator("#replay-next").click()
    page.locator("#replay-next").click()
    expect(page.locator("#replay-step-label")).to_have_text(f"step 2 of {last}")
    pose = recorded["poses"][2]
    expect(page.locator("#replay-step-info")).to_contain_text(f"x {pose['x']:.1f}, y {pose['y']:.1f}")
    page.locator("#replay-prev").click()
    expect(page.locator("#replay-step-label")).to_have_text(f"step 1 of {last}")
    page.locator("#replay-play").click()
    expect(page.locator("#replay-step-label")).to_have_text(f"step {last} of {last}", timeout=HANG_MS)
    expect(page.locator("#replay-play")).to_have_text("Play")


def test_replay_a_mission_flight_draws_its_course(page, rest):
    from lcn_core.missions.courses import COURSES

    rest.take_lease("mission replay")
    try:
        rest.call("POST", "/api/rig/arm")
        launch = {"episodes": 1, "fire_duration_s": 0.01, "frame_period_s": 5.0, "baseline": "oracle"}
        run_id = rest.call("POST", "/api/rig/runs", {**launch, "mission": COURSES["gate"]})["id"]
        assert rest.wait_run(run_id)["status"] == "succeeded"
        rest.call("POST", "/api/rig/disarm")
    finally:
        rest.call("DELETE", "/api/rig/lease")
        rest.lease = None
    page.goto(page.url.split("#")[0] + f"#/replay?run={run_id}&index=0")
    expect(page.get_by_text('mission "gate", 1 waypoints')).to_be_visible()
    # the gate's left wall, (100, 250) in simulator units, is filled red on the canvas
    red, green, _ = page.locator("#replay-canvas").evaluate(
        "c => Array.from(c.getContext('2d').getImageData(110, 260, 1, 1).data.slice(0, 3))"
    )
    assert red > green + 20, (red, green)


def test_compare_two_runs(page, rest):
    ids = [
        rest.call("POST", "/api/runs", {**SHORT, "episodes": 30, "seed": seed, "name": f"compare {seed}"})[
            "id"
        ]
        for seed in (3, 4)
    ]
    for run_id in ids:
        assert rest.wait_run(run_id)["status"] == "succeeded"
    page.goto(page.url.split("#")[0] + "#/runs?kind=train")
    for run_id in ids:
        page.get_by_label(f"select run {run_id}").check()
    page.get_by_role("button", name="Compare selected").click()
    page.wait_for_url(re.compile(r"#/compare\?ids="))
    diff = page.locator("#compare-diff")
    expect(diff).to_contain_text("seed")
    rows = diff.locator("tbody tr").all_inner_texts()
    assert any(row.startswith("seed") and "3" in row and "4" in row for row in rows)
    assert not any("gamma" in row for row in rows)  # the same in both: not shown
    assert page.locator("#compare-chart canvas").count() >= 1
    # the same smoothing and x axis as a run's curves
    drawn = "(i) => document.querySelector('#compare-chart').compareChart.data[i]"
    smooth = page.evaluate(f"({drawn})(1)")
    page.locator("#compare-reward-smoothing").fill("0")
    assert page.evaluate(f"({drawn})(1)") != smooth
    page.locator("#compare-reward-x").select_option("env_steps")
    x = page.evaluate(f"({drawn})(0)")
    assert x == sorted(x) and x[-1] > 30  # env steps of 30-episode runs
    expect(page.locator("#compare-summary")).to_contain_text("compare 3")
    # a run's report for the lab notebook: its figures drawn, nothing fetched from elsewhere
    page.goto(page.url.split("#")[0] + f"#/run/{ids[0]}")
    fetched: list[str] = []
    page.context.on("request", lambda request: fetched.append(request.url))
    with page.expect_popup() as opened:
        page.locator("#run-report").click()
    report = opened.value
    report.wait_for_load_state()
    expect(report.get_by_role("heading", name=f"Run #{ids[0]}: compare 3")).to_be_visible()
    figures = report.locator("svg.figure")
    assert figures.count() >= 3  # two training curves and a recorded episode
    assert all(figures.nth(i).bounding_box()["width"] > 200 for i in range(figures.count()))
    assert not [url for url in fetched if not url.startswith(page.url.split("#")[0].rstrip("/"))]
    report.close()


def test_launch_a_sweep_and_rank_its_children(page, rest):
    form = launch_form(page)
    form.locator("input[name=episodes]").fill("12")
    page.locator("summary", has_text="Advanced").click()
    form.locator("input[name=eval_episodes]").fill("100")
    form.locator("input[name=final_eval_episodes]").fill("2000")
    page.locator("#sweep-grid").fill('{"seed": [0, 1')
    page.get_by_role("button", name="Launch sweep").click()
    expect(page.locator(".notice[data-kind=error]")).to_contain_text("grid: not JSON")
    page.locator("#sweep-grid").fill('{"seed": [0, -1]}')
    page.get_by_role("button", name="Launch sweep").click()
    expect(page.locator(".notice[data-kind=error]")).to_contain_text("grid.seed")
    assert rest.call("GET", "/api/sweeps")["total"] == 0

    page.locator("#sweep-grid").fill('{"seed": [0, 1]}')
    page.get_by_role("button", name="Launch sweep").click()
    page.wait_for_url(re.compile(r"#/sweep/\d+$"))
    expect(page.locator("#sweep-children tbody tr")).to_have_count(2)
    expect(page.locator("h1 .badge")).to_have_text("succeeded", timeout=HANG_MS)
    ranks = page.locator("#sweep-children tbody tr td:first-child").all_inner_texts()
    assert ranks == ["1", "2"]
    expect(page.locator("#sweep-children")).to_contain_text("seed=0")
    assert page.locator("#sweep-children .ci-dot").count() == 2
    page.get_by_role("link", name="Compare the children's curves").click()
    page.wait_for_url(re.compile(r"#/compare\?ids="))
    expect(page.locator("#compare-diff")).to_contain_text("seed")


def test_analyse_a_bending_strip_video_with_two_clicks(page, tmp_path):
    from lcn_core.vision.synthetic_strips import StripGeometry, render_strip, write_video

    geometry = StripGeometry(base=(240.0, 260.0), axis_deg=90.0)
    t = np.arange(0.0, 10.0, 1 / 10)
    angles = np.where(
        t < 3.0, np.clip(150.0 * (t - 1.0), 0.0, 200.0), np.clip(200.0 - 40.0 * (t - 3.0), 0, 200)
    )
    video = write_video([render_strip(a, geometry) for a in angles], tmp_path / "strip.avi", fps=10.0)
    page.goto(page.url.split("#")[0] + "#/analyse")
    page.locator("#bend-file").set_input_files(str(video))
    canvas = page.locator("#bend-frame")
    expect(canvas).to_be_visible()
    expect(page.locator("#bend-frame-hint")).to_contain_text("Click the strip's fixed base")
    canvas.click(position={"x": 240, "y": 260})  # the base ...
    canvas.click(position={"x": 240, "y": 100})  # ... and straight up along the fixed axis
    # the canvas's 1 px border: a click lands within a pixel of where it was aimed
    assert abs(float(page.locator("#bend-base-x").input_value()) - 240) <= 1
    assert abs(float(page.locator("#bend-base-y").input_value()) - 260) <= 1
    assert float(page.locator("#bend-axis").input_value()) == pytest.approx(90.0, abs=0.5)
    page.get_by_role("button", name="Analyse").click()
    figures = page.locator("#analysis-figures")
    expect(figures).to_be_visible(timeout=HANG_MS)
    lit = float(figures.locator("[data-key=lit_rate_deg_s]").inner_text().split()[0])
    assert lit == pytest.approx(150.0, rel=0.1)
    expect(page.locator("#analysis-rms")).to_be_visible()
    rise = page.locator("#analysis-model tr[data-key=rise_rate_deg_s] td")
    assert float(rise.nth(1).inner_text()) == pytest.approx(150.0, rel=0.15)  # the model's, with its interval
    low, high = (float(v) for v in rise.nth(2).inner_text().split(" – "))
    assert low < float(rise.nth(1).inner_text()) < high
    assert page.locator("#analysis-chart canvas").count() >= 1


def test_identify_a_robot_from_a_csv_and_train_on_it(page, tmp_path):
    from benchmarks.bench_identify import TRUTHS, simulated_fires

    fires = simulated_fires(TRUTHS["drift -25 on forward"], 240, np.random.default_rng(3))
    rows = ["leg,x0,y0,a0,x1,y1,a1"] + [
        ",".join(f"{v:.4f}" for v in (f.x0, f.y0, f.a0, f.x1, f.y1, f.a1)).join([f"{f.leg},", ""])
        for f in fires
    ]
    bad = tmp_path / "bad.csv"
    bad.write_text("leg,x0,y0,a0,x1,y1,a1\n2,0,0,0,0,zero,5\n")
    page.goto(page.url.split("#")[0] + "#/identify")
    page.locator("#ident-csv").set_input_files(str(bad))
    page.get_by_role("button", name="Identify").click()
    expect(page.locator("#ident-form .notice")).to_contain_text("line 2: y1 must be a number")
    good = tmp_path / "fires.csv"
    good.write_text("\n".join(rows) + "\n")
    page.locator("#ident-csv").set_input_files(str(good))
    page.get_by_role("button", name="Identify").click()
    table = page.locator("#ident-table")
    expect(table).to_be_visible(timeout=HANG_MS)
    middle_post = table.locator("tr", has_text="middle").filter(has_text="turn after")
    mean = float(middle_post.locator("td").nth(3).inner_text())
    assert mean == pytest.approx(-25.0, abs=2.0)  # the drift, read off the page
    assert page.locator(".ident-hist").count() == 9
    expect(page.locator("#ident-result .notice[data-kind=warning]").first).to_contain_text("not determined")
    page.screenshot(path=str(tmp_path / "identify.png"))
    page.locator("#ident-robust").check()  # robust: 16 robots drawn from the intervals
    page.get_by_role("button", name="Train on this model").click()
    expect(page).to_have_url(re.compile(r"#/run/\d+"), timeout=HANG_MS)
    run_id = int(page.url.rsplit("/", 1)[1])
    run = page.evaluate(f"fetch('/api/runs/{run_id}').then(r => r.json())")
    assert run["config"]["model_samples"] == 16 and run["name"].endswith("robust")


def test_the_whole_rehearsal_from_the_panel_each_step_a_click_from_the_last(page, rest):
    """Issue #33: on the twin, from the panel alone: explore, identify the robot from the
    explore run's fires, train on the model, deploy the trained policy and the oracle on the
    model, compare the two closed loops, and the report; small budgets."""
    root = page.url.split("#")[0]

    def closed_loop(episodes: int, steps: int) -> int:
        """Start the Rig page's closed loop as it is set, with short fires; follow it to its
        end; its run id."""
        page.locator("#loop-episodes").fill(str(episodes))
        page.locator("#loop-steps").fill(str(steps))
        page.locator("#loop-on-time").fill("0.05")
        page.locator("#loop-start").click()
        page.locator("#loop-runs a").click()
        page.wait_for_url(re.compile(r"#/run/\d+$"))
        run_id = int(page.url.rsplit("/", 1)[1])
        expect(page.locator("h1 .badge")).to_have_text("succeeded", timeout=HANG_MS)
        return run_id

    # 1. explore, from the Rig page
    page.goto(root + "#/rig")
    page.locator("#arm").click()
    expect(page.locator("#rig-state")).to_contain_text("ARMED")
    page.locator("#loop-source").select_option("baseline|explore")
    explore_id = closed_loop(2, 15)
    fires = rest.call("GET", f"/api/runs/{explore_id}")["last_episode"]["env_steps"]
    assert fires >= 10

    # 2. identify: the Identify page shows how wide each interval is with the fires so far ...
    page.goto(root + f"#/identify?runs={explore_id}")
    expect(page.locator("#ident-widths")).to_contain_text(f"The fires so far: {fires} fires")
    expect(page.locator("#ident-widths")).to_contain_text("a leg is enough to train on")
    # ... and the explore run's page identifies the robot from its fires
    page.goto(root + f"#/run/{explore_id}")
    page.locator("#run-identify").click()
    page.wait_for_url(re.compile(r"#/identify/\d+$"))
    identification = int(page.url.rsplit("/", 1)[1])
    expect(page.locator("#ident-table")).to_be_visible(timeout=HANG_MS)
    expect(page.locator("#ident-result")).to_contain_text(f"{fires} fires")

    # 3. train on the model, from the identification (a small budget)
    page.locator("#ident-train-episodes").fill("30")
    page.get_by_role("button", name="Train on this model").click()
    page.wait_for_url(re.compile(r"#/run/\d+$"))
    train_id = int(page.url.rsplit("/", 1)[1])
    trained = rest.call("GET", f"/api/runs/{train_id}")
    assert trained["config"]["model"] is not None and trained["name"].endswith(
        f"identification {identification}"
    )
    expect(page.locator("h1 .badge")).to_have_text("succeeded", timeout=HANG_MS)

    # 4. deploy the trained policy, from the training run's page ...
    page.locator("#run-deploy").click()
    page.wait_for_url(re.compile(r"#/rig\?policy=\d+$"))
    assert page.locator("#loop-source").input_value().startswith("policy|")
    policy_run = closed_loop(2, 5)
    assert rest.call("GET", f"/api/runs/{policy_run}")["config"]["policy_id"] is not None
    # ... and the oracle on the identified model, from the identification's page
    page.goto(root + f"#/identify/{identification}")
    page.locator("#ident-oracle").click()
    page.wait_for_url(re.compile(r"#/rig\?controller=oracle&model=\d+$"))
    assert page.locator("#loop-source").input_value() == "baseline|oracle"
    assert page.locator("#loop-model").input_value() == str(identification)
    oracle_run = closed_loop(2, 5)
    oracle = rest.call("GET", f"/api/runs/{oracle_run}")
    assert oracle["config"]["baseline"] == "oracle" and oracle["config"]["model"] is not None

    # 5. compare the two closed loops, and 6. a report
    page.goto(root + "#/runs?kind=deploy")
    for run_id in (policy_run, oracle_run):
        page.get_by_label(f"select run {run_id}").check()
    page.get_by_role("button", name="Compare selected").click()
    page.wait_for_url(re.compile(r"#/compare\?ids="))
    expect(page.locator("#compare-diff")).to_contain_text("baseline")
    page.goto(root + f"#/run/{oracle_run}")
    with page.expect_popup() as opened:
        page.locator("#run-report").click()
    report = opened.value
    report.wait_for_load_state()
    expect(report.locator("body")).to_contain_text("oracle")
    report.close()


def test_an_adaptive_closed_loop_shows_the_robots_estimate_on_the_rig_page_and_its_run(page, rest):
    """Issue #28, seen by the operator: a closed loop that re-plans when the robot changes draws
    each leg's estimate over the fires against the model in use, live on the Rig page and on
    the run's page, from the registry's snapshots."""
    root = page.url.split("#")[0]
    page.goto(root + "#/rig")
    page.locator("#arm").click()
    expect(page.locator("#rig-state")).to_contain_text("ARMED")
    page.locator("#loop-source").select_option("baseline|oracle")
    page.locator("#loop-adaptive").check()
    page.locator("#loop-episodes").fill("2")
    page.locator("#loop-steps").fill("15")
    expect(page.locator("#loop-on-time")).to_have_value("0.5")  # the server's default
    page.locator("#loop-on-time").fill("0.05")
    page.locator("#loop-start").click()
    card = page.locator("#loop-runs #estimates")
    expect(card).to_be_visible()
    expect(card.locator(".estimate-part canvas").first).to_be_visible()  # drawn as the loop fires
    expect(card.locator("[data-part='left pre_turn_deg']")).to_have_count(1)
    run_id = int(page.locator("#loop-runs a").get_attribute("href").rsplit("/", 1)[1])
    page.locator("#loop-runs a").click()
    expect(page.locator("h1 .badge")).to_have_text("succeeded", timeout=HANG_MS)
    assert rest.call("GET", f"/api/runs/{run_id}")["config"]["fire_duration_s"] == 0.05  # the page's on-time
    kept = rest.call("GET", f"/api/runs/{run_id}/estimates")["estimates"]
    fires = max(e["fire"] for e in kept)
    expect(page.locator("#estimates")).to_have_attribute("data-fires", str(fires))
    expect(page.locator("#estimates-note")).to_contain_text(f"{fires} fires seen")
    assert page.locator("#estimates .estimate-part").count() >= 3  # each leg's turn at least
    # the Identify page starts from the latest estimate: train on it at once
    page.goto(root + "#/identify")
    expect(page.locator("#ident-latest")).to_contain_text(f"Deploy run #{run_id} kept it at fire {fires}")
    page.locator("#ident-latest-episodes").fill("10")
    page.locator("#ident-latest-train").click()
    expect(page).to_have_url(re.compile(r"#/run/\d+"))
    trained = rest.call("GET", f"/api/runs/{int(page.url.rsplit('/', 1)[1])}")
    assert trained["config"]["model"]["name"] == f"estimate of deploy run {run_id} at fire {fires}"


def test_calibrate_the_camera_of_a_hardware_rig_from_the_rig_page(browser, tmp_path):
    """On the hardware path against the lab in a box: the rig opens with an uncalibrated camera;
    the operator lays the grid plate in and calibrates from the Rig page."""
    import json
    import urllib.request

    from tests.serving import hardware_settings, lcn_lab

    with (
        lcn_lab("--mirror", "thesis") as lab,
        lcn_serve(tmp_path / "data", token=TOKEN, **hardware_settings(lab)) as base,
    ):
        operator = lab["LCN_CAMERA"].rsplit("/", 1)[0]
        plate = urllib.request.Request(f"{operator}/grid", json.dumps({"in": True}).encode(), method="POST")
        origin = json.load(urllib.request.urlopen(plate, timeout=HANG_MS / 1000))["grid"]["origin_mm"]
        context = new_context(browser)
        page = context.new_page()
        page.goto(f"{base}/?token={TOKEN}#/rig")
        card = page.locator("#camera-card")
        card.locator("input[name=origin_x_mm]").fill(str(origin[0]))
        card.locator("input[name=origin_y_mm]").fill(str(origin[1]))
        card.locator("input[name=frames]").fill("2")
        card.get_by_role("button", name="Calibrate the camera").click()
        expect(page.locator("#rig-message")).to_contain_text("Camera calibrated", timeout=HANG_MS)
        expect(card.locator("#camera-status")).to_contain_text("worst dot")
        assert (tmp_path / "data" / "calibration.json").is_file()
        context.close()


def test_calibrate_the_mirror_from_the_rig_page(browser, tmp_path):
    """On a twin whose camera shows the spot and whose mirror is not the thesis's."""
    from tests.test_steering_calibration import another_mirror

    mirror = tmp_path / "true-mirror.json"
    another_mirror().save(mirror)
    settings = {"rig_camera": "true", "rig_true_steering": str(mirror), "rig_time_scale": "20"}
    with lcn_serve(tmp_path / "data", token=TOKEN, **settings) as base:
        context = new_context(browser)
        page = context.new_page()
        page.goto(f"{base}/?token={TOKEN}#/rig")
        card = page.locator("#steering-card")
        expect(card.locator("#steering-status")).to_contain_text("thesis's constants")
        card.locator("input[name=columns]").fill("1")
        card.get_by_role("button", name="Calibrate the mirror").click()
        expect(page.locator("#rig-message")).to_contain_text("Columns: must be ≥ 2")  # refused in the browser
        card.locator("input[name=columns]").fill("3")
        card.locator("input[name=rows]").fill("3")
        card.locator("input[name=flash_s]").fill("0.05")
        card.get_by_role("button", name="Calibrate the mirror").click()
        expect(page.locator("#rig-message")).to_contain_text("disarmed")  # the laser flashes: arm first
        page.locator("#arm").click()
        expect(page.locator("#rig-state")).to_contain_text("ARMED")
        card.get_by_role("button", name="Calibrate the mirror").click()
        expect(page.locator("#rig-message")).to_contain_text(
            "Mirror calibrated from 9 of 9 aims", timeout=HANG_MS
        )
        expect(card.locator("#steering-status")).to_contain_text("homography fit")
        assert card.locator("#steering-points tbody tr").count() == 9
        residuals = [
            float(t.split()[0])
            for t in card.locator("#steering-points tbody tr td:last-child").all_inner_texts()
        ]
        assert max(residuals) < 0.08
        context.close()
