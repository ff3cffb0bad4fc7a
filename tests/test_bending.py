"""The bending-strip tool against ground truth: synthetic strips (clean, noisy, past 180 degrees,
through a real video file), the thesis's described curve, the model fit, and ``lcn bend``."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time

import cv2
import numpy as np
import pytest

from app.config import Settings
from lcn_core.errors import ConfigError
from lcn_core.vision.bending import (
    AngleSeries,
    analyse,
    measure_angles,
    read_frames,
    strip_angle,
)
from lcn_core.vision.strip_model import fit_model
from lcn_core.vision.synthetic_strips import (
    StripGeometry,
    render_strip,
    strip_curve,
    synthetic_strips,
    thesis_curve,
    true_values,
    write_video,
)
from tests.test_api import TOKEN, client_for, wait_status
from tests.waiting import HANG_S

GEOMETRY = StripGeometry(base=(240.0, 260.0), axis_deg=90.0)
# a bend out past 180 degrees and back, through a frame with no strip in it
TRUTH = np.concatenate([np.linspace(0.0, 300.0, 50), np.linspace(300.0, 20.0, 30)])


def frames_of(angles, noise_sigma=0.0, geometry=GEOMETRY):
    rng = np.random.default_rng(5)
    return [render_strip(a, geometry, noise_sigma=noise_sigma, rng=rng) for a in angles]


@pytest.mark.slow
@pytest.mark.parametrize(("noise_sigma", "limit_deg"), [(0.0, 1.0), (18.0, 2.0)])
def test_angles_of_synthetic_strips_past_180_degrees(noise_sigma, limit_deg):
    series = measure_angles(frames_of(TRUTH, noise_sigma), GEOMETRY.base, GEOMETRY.axis_deg, fps=25.0)
    assert series.found.all()
    errors = np.abs(series.angle_deg - TRUTH)
    assert errors.max() <= limit_deg, f"worst frame {errors.argmax()}: {errors.max():.2f} degrees"
    assert series.angle_deg.max() > 290  # unwrapped: no jump back to 0 after 180 or 360
    assert series.time_s[25] == pytest.approx(1.0)


def test_another_axis_and_base():
    geometry = StripGeometry(base=(200.0, 250.0), axis_deg=0.0, length_px=150)
    for angle in (10.0, 95.0, 200.0, 340.0):
        measured = strip_angle(render_strip(angle, geometry), geometry.base, geometry.axis_deg)
        assert measured == pytest.approx(angle, abs=1.0)
    # a strip that runs out of the picture has no tip to see: not found rather than a wrong angle
    cut = StripGeometry(base=(100.0, 200.0), axis_deg=0.0, length_px=150)
    assert strip_angle(render_strip(200.0, cut), cut.base, cut.axis_deg) is None


def test_frames_without_a_strip_are_marked_not_guessed():
    frames = frames_of([0.0, 30.0, 60.0])
    frames.insert(2, np.full_like(frames[0], 215))  # an empty frame: the strip left the picture
    series = measure_angles(frames, GEOMETRY.base, GEOMETRY.axis_deg, fps=10.0)
    assert series.found.tolist() == [True, True, False, True]
    assert np.isnan(series.angle_deg[2]) and series.angle_deg[3] == pytest.approx(60.0, abs=1.0)


def test_bad_input_is_named():
    frame = frames_of([0.0])[0]
    with pytest.raises(ConfigError, match="base: must lie inside the 480 x 480 frame"):
        strip_angle(frame, (600.0, 10.0), 90.0)
    with pytest.raises(ConfigError, match="fps"):
        measure_angles([frame], GEOMETRY.base, 90.0, fps=0.0)
    with pytest.raises(ConfigError, match="needs at least"):
        analyse(AngleSeries(np.arange(5.0), np.zeros(5), np.ones(5, bool)))


def test_unreadable_video(tmp_path):
    broken = tmp_path / "broken.avi"
    broken.write_bytes(b"this is not a video")
    with pytest.raises(ConfigError, match="cannot read"):
        read_frames(broken)
    with pytest.raises(ConfigError, match="no file or folder"):
        read_frames(tmp_path / "missing.avi")


@pytest.mark.slow
def test_the_thesis_curve_analysed_and_fitted():
    """Light on at 1.5 s, 137 deg/s to 242 degrees, off at 5.0 s, 8 deg/s back (thesis 5.1)."""
    t = np.arange(0.0, 40.0, 1 / 25)
    noisy = thesis_curve(t) + np.random.default_rng(0).normal(0.0, 0.5, len(t))
    series = AngleSeries(t, noisy, np.ones(len(t), bool))
    figures = analyse(series)  # light on and off found from the curve
    assert figures.light_on_s == pytest.approx(1.5, abs=0.1)
    assert figures.light_off_s == pytest.approx(5.0, abs=0.2)
    assert figures.total_bend_deg == pytest.approx(242.0, rel=0.02)
    assert figures.lit_rate_deg_s == pytest.approx(137.0, rel=0.10)
    assert figures.relax_rate_deg_s == pytest.approx(8.0, rel=0.10)
    assert figures.time_to_relax_s == pytest.approx((242.0 - 5.0) / 8.0, rel=0.05)

    # the text gives the light-off (5.0 s). Its strip rises straight to the substrate and leaves it
    # the moment the light goes off, which no heating strip does (it keeps heating while held).
    # Without the snap the model comes within 3 % of the bend and says where it does not fit (it
    # moves the baseline); with it (a heating that would stop at the contact, the snap carrying
    # it on at pace) it follows the drawn straight rise to about twice the frame noise
    plain = fit_model(t, noisy, figures.light_on_s, 5.0, contact=True, snap=False)
    assert plain.rms_deg < 0.03 * figures.total_bend_deg
    assert any(w.startswith("baseline_deg: the fit puts the baseline") for w in plain.warnings)
    fit = fit_model(t, noisy, figures.light_on_s, 5.0, contact=True)
    assert fit.snap["taken"] and fit.rms_deg < 2 * 0.5
    p = fit.parameters
    assert p["baseline_deg"].value == pytest.approx(0.0, abs=1.0)
    assert p["contact_deg"].value == pytest.approx(242.0, abs=3.0)
    assert p["relax_rate_deg_s"].value == pytest.approx(8.0, rel=0.1)
    assert fit.light_off_s == 5.0 and "light_off_s" not in p  # given, not fitted
    # another light schedule: a shorter flash bends less, and the strip still relaxes
    short = fit.model.angle(t, [(1.5, 2.0)])
    assert short.max() - fit.model.baseline_deg < 0.8 * figures.total_bend_deg
    assert abs(short[-1] - fit.model.baseline_deg) < 10.0


SYNTHETIC_STRIPS = synthetic_strips()


@pytest.mark.slow
def test_the_old_fit_reported_an_undetermined_amplitude_to_eight_digits():
    """The finding, on the kind of curve it named: the light-off lagged the plateau's end, and
    no parameter is now reported with an interval it does not have."""
    truth = SYNTHETIC_STRIPS["contact, cooling"]
    t, angles = strip_curve(truth, seed=0)
    figures = analyse(AngleSeries(t, angles, np.ones(len(t), bool)))
    assert figures.light_off_s > 6.5  # the curve's plateau ends after the light went off
    fit = fit_model(t, angles, figures.light_on_s, contact=True, plateau_end_s=figures.light_off_s)
    assert fit.light_off_s == pytest.approx(6.0, abs=0.1)  # found from the model: when it leaves
    assert fit.parameters["baseline_deg"].value == pytest.approx(51.0, abs=0.5)  # the flat start
    for name, p in fit.parameters.items():
        low, high = p.ci95
        assert p.determined == (low is not None and high is not None), name
        if p.determined:  # an interval as wide as the data allows, never a 1e-8 one on a huge value
            assert high - low > 1e-4 * abs(p.value), name
    assert fit.rms_deg < 0.03 * figures.total_bend_deg


# one noise draw each (the same for every strip); a 95 % interval misses its truth one time in
# twenty, which bench_bending measures over many draws
NOISE_DRAW = 3


@pytest.mark.slow
@pytest.mark.parametrize("name", SYNTHETIC_STRIPS)
def test_the_fit_recovers_synthetic_strips_within_its_intervals(name):
    truth = SYNTHETIC_STRIPS[name]
    t, angles = strip_curve(truth, seed=NOISE_DRAW)
    fit = fit_model(t, angles, 2.0, contact=truth.contact_deg is not None, plateau_end_s=8.0)
    assert fit.rms_deg < 0.03 * np.ptp(truth.angle(t, [(2.0, 6.0)]))
    assert fit.rms_deg == pytest.approx(1.5, rel=0.1)  # down to the frame noise
    # a second relaxation time only where the strip has one
    assert fit.relaxation["time_scales"] == (2 if truth.slow_share else 1), fit.relaxation
    # the snap onto the substrate only where the substrate pulls
    assert fit.snap.get("taken", False) == (truth.snap_gap_deg > 0), fit.snap
    truths = true_values(truth)
    for key, p in fit.parameters.items():
        true = truths[key]
        if true is None:  # a straight part: its time constant cannot be determined
            assert not p.determined and p.value is None and p.ci95[1] is None, key
            assert any(key in w and "not determined" in w for w in fit.warnings), key
        else:
            low, high = p.ci95
            assert p.determined and low <= true <= high, (key, p)
            # the value reported is the fitted model's own, inside its interval
            own = fit.light_off_s if key == "light_off_s" else getattr(fit.model, key)
            assert p.value == pytest.approx(own, rel=1e-12) and low <= p.value <= high, (key, p, own)


@pytest.mark.parametrize("saturation_deg", [None, 600.0])
def test_the_snap_onto_the_substrate_solves_its_own_law(saturation_deg):
    """The closed form against the law itself, integrated in small steps: while lit, within the
    gap of the contact, the substrate adds its rate; elsewhere the strip heats and relaxes as
    without it, and a second flash starting on the substrate is not pulled again."""
    from lcn_core.vision.strip_model import StripModel

    model = StripModel(
        0.0, 120.0, saturation_deg, 20.0, 8.0, contact_deg=240.0, snap_gap_deg=70.0, snap_rate_deg_s=180.0
    )
    schedule = [(1.0, 4.0), (5.0, 5.5)]
    dt = 1e-4
    t = np.arange(0.0, 12.0, dt)
    inverse = 0.0 if saturation_deg is None else 1.0 / saturation_deg
    stepped = np.zeros_like(t)
    bend = 0.0
    for i, now in enumerate(t):
        stepped[i] = bend
        lit = any(on <= now < off for on, off in schedule)
        if lit:
            rate = 120.0 * (1.0 - bend * inverse) + (180.0 if 170.0 <= bend < 240.0 else 0.0)
        else:
            rate = -(20.0 + bend / 8.0) if bend > 0 else 0.0
        bend = max(bend + rate * dt, 0.0)
    exact = model.free_bend(t, schedule)
    assert np.max(np.abs(exact - stepped)) < 0.05  # the steps' own error, 1e-4 s at ~300 deg/s
    # the pull shortens the rise to the substrate by what it adds over the last 70 degrees
    without = StripModel(0.0, 120.0, saturation_deg, 20.0, 8.0, contact_deg=240.0)
    touch = t[np.argmax(model.angle(t, schedule) >= 240.0 - 1e-9)]
    touch_without = t[np.argmax(without.angle(t, schedule) >= 240.0 - 1e-9)]
    assert touch < touch_without - 0.2
    assert np.allclose(model.angle(t[t < 1.5], schedule), without.angle(t[t < 1.5], schedule))


@pytest.mark.slow
def test_a_straight_rise_to_the_substrate_leaves_the_saturation_not_determined():
    t, angles = strip_curve(SYNTHETIC_STRIPS["contact, straight rise"], seed=1)
    fit = fit_model(t, angles, 2.0, contact=True, plateau_end_s=8.0)
    saturation = fit.parameters["saturation_deg"]
    assert not saturation.determined and saturation.value is None
    assert saturation.ci95[0] > 240.0 and saturation.ci95[1] is None  # at least past the substrate
    assert "saturation_deg: not determined" in fit.warnings[0]
    assert fit.parameters["light_off_s"].determined  # the plateau's end still fixes the light-off
    assert abs(fit.light_off_s - 6.0) < 0.15
    # the model reported is the straight rise it cannot tell from, not a raw optimum of 1e20
    assert fit.model.saturation_deg is None and fit.to_dict()["parameters"]["saturation_deg"] is None


@pytest.mark.slow
def test_lcn_bend_on_a_video_file(tmp_path):
    t = np.arange(0.0, 16.0, 1 / 10)
    angles = np.clip(137.0 * (t - 1.5), 0.0, 200.0)
    angles = np.where(t > 4.0, np.clip(200.0 - 20.0 * (t - 4.0), 0.0, 200.0), angles)
    video = write_video(frames_of(angles, noise_sigma=6.0), tmp_path / "strip.avi", fps=10.0)
    out_csv, out_png = tmp_path / "angles.csv", tmp_path / "curve.png"
    command = [sys.executable, "-m", "app.cli", "bend", str(video), "--base", "240", "260", "--fit"]
    files = ["--csv", str(out_csv), "--plot", str(out_png), "--predict", "1.5", "2.0"]
    done = subprocess.run([*command, *files], capture_output=True, text=True, timeout=HANG_S)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout[done.stdout.index("{") : done.stdout.rindex("}") + 1])
    assert report["figures"]["lit_rate_deg_s"] == pytest.approx(137.0, rel=0.15)
    assert report["model"]["rms_deg"] < 10.0
    assert 0 < report["prediction"]["peak_deg"] < report["figures"]["total_bend_deg"]  # a shorter flash
    rows = list(csv.DictReader(out_csv.open()))
    assert len(rows) == len(t) and rows[0].keys() == {"frame", "time_s", "angle_deg", "found"}
    measured = np.array([float(r["angle_deg"]) for r in rows])
    assert np.abs(measured - angles).max() <= 2.0  # through MJPG compression and noise
    assert out_png.stat().st_size > 5_000

    again = subprocess.run(
        [sys.executable, "-m", "app.cli", "bend", str(out_csv), "--plot", str(tmp_path / "again.png")],
        capture_output=True,
        text=True,
        timeout=HANG_S,
    )
    assert again.returncode == 0, again.stderr  # a CSV from an earlier run is analysed again

    outside = subprocess.run(
        [*command[:-1], "--base", "900", "10"], capture_output=True, text=True, timeout=120
    )
    assert outside.returncode == 2 and "base: must lie inside" in outside.stderr


# -- the analysis job through the API -------------------------------------------------------------
@pytest.fixture
def api(tmp_path):
    with client_for(Settings(data_dir=tmp_path / "data", token=TOKEN)) as client:
        yield client


def upload(api, name: str, content: bytes):
    return api.post(
        f"/api/analyses/uploads?filename={name}",
        content=content,
        headers={"Content-Type": "application/octet-stream"},
    )


def test_the_upload_inspector_is_warm_before_the_server_answers(api):
    """The first upload must not pay the inspector's spawn and imports (a busy machine made a
    person, and a browser test, wait seconds for the first frame)."""
    warmed = api.app.state.inspector.warmed
    assert warmed is not None and warmed.done()
    assert warmed.result() != os.getpid()  # a process of its own


@pytest.mark.slow
def test_analyse_an_uploaded_video_through_the_api(api, tmp_path):
    t = np.arange(0.0, 12.0, 1 / 10)
    angles = np.where(
        t < 4.0, np.clip(120.0 * (t - 1.0), 0.0, 220.0), np.clip(220.0 - 25.0 * (t - 4.0), 0, 220)
    )
    video = write_video(frames_of(angles), tmp_path / "strip.avi", fps=10.0)
    stored = upload(api, "strip.avi", video.read_bytes())
    assert stored.status_code == 201, stored.text
    meta = stored.json()
    assert meta["kind"] == "video" and (meta["width"], meta["height"]) == (480, 480) and meta["fps"] == 10.0
    first = api.get(f"/api/analyses/uploads/{meta['upload_id']}/first-frame.png")
    assert first.status_code == 200 and first.headers["content-type"] == "image/png"
    assert cv2.imdecode(np.frombuffer(first.content, np.uint8), cv2.IMREAD_GRAYSCALE).shape == (480, 480)
    folder = tmp_path / "data" / "uploads" / meta["upload_id"]
    assert (folder / "first-frame.png").is_file()  # written by the inspector: served, not decoded
    (folder / "first-frame.png").unlink()  # an upload from before: the inspector makes it now
    assert api.get(f"/api/analyses/uploads/{meta['upload_id']}/first-frame.png").content == first.content

    outside = api.post("/api/analyses", json={"upload_id": meta["upload_id"], "base": [900, 10]})
    assert (
        outside.status_code == 422
        and "base: must lie inside the 480 x 480 frame" in outside.json()["message"]
    )
    assert api.post("/api/analyses", json={"upload_id": meta["upload_id"]}).status_code == 422  # no base
    assert api.post("/api/analyses", json={"upload_id": "nosuchupload", "base": [1, 1]}).status_code == 404
    assert api.get("/api/runs?kind=analysis").json()["total"] == 0  # nothing was queued

    launched = api.post(
        "/api/analyses", json={"upload_id": meta["upload_id"], "base": [240, 260], "name": "strip"}
    )
    assert launched.status_code == 202, launched.text
    run = wait_status(api, launched.json()["id"], ("succeeded", "failed"))
    assert run["status"] == "succeeded", run["error"]
    result = api.get(f"/api/analyses/{run['id']}").json()
    assert result["frames"] == len(t) and result["found"] == len(t)
    assert result["figures"]["lit_rate_deg_s"] == pytest.approx(120.0, rel=0.1)
    assert result["figures"]["relax_rate_deg_s"] == pytest.approx(25.0, rel=0.1)
    assert result["model"]["rms_deg"] < 0.05 * result["figures"]["total_bend_deg"]
    assert len(result["series"]["angle_deg"]) == len(result["model_curve"]) == len(t)
    assert np.abs(np.array(result["series"]["angle_deg"]) - angles).max() <= 1.5
    detail = api.get(f"/api/runs/{run['id']}").json()
    downloads = {a["role"]: a["download"] for a in detail["artifacts"]}
    kept = next(a for a in detail["artifacts"] if a["role"] == "angles")["metrics"]
    assert kept["figures"] == result["figures"] and kept["model"]["rms_deg"] == result["model"]["rms_deg"]
    plot = api.get(downloads["plot"])
    assert plot.status_code == 200 and plot.content[:4] == b"\x89PNG"
    assert api.get(downloads["angles"]).text.startswith("frame,time_s,angle_deg,found")
    report = api.get(f"/api/runs/{run['id']}/report")  # the lab notebook's page: the curve and the fit
    assert report.status_code == 200 and report.headers["content-type"].startswith("text/html")
    assert 'aria-label="Strip angle"' in report.text and "fitted model" in report.text
    assert "lit_rate_deg_s" in report.text and "<script" not in report.text


@pytest.mark.slow
def test_bad_uploads_are_refused_and_a_short_series_fails_in_words(api):
    garbage = upload(api, "broken.avi", b"not a video at all")
    assert garbage.status_code == 422 and "OpenCV cannot read" in garbage.json()["message"]
    assert upload(api, "strip.exe", b"x").status_code == 422  # not a video or CSV name
    assert upload(api, "empty.avi", b"").status_code == 422
    rows = "frame,time_s,angle_deg,found\n" + "".join(f"{i},{i / 10},{i * 10},1\n" for i in range(5))
    short = upload(api, "short.csv", rows.encode()).json()
    assert short["kind"] == "csv" and short["frames"] == 5
    run_id = api.post("/api/analyses", json={"upload_id": short["upload_id"]}).json()["id"]
    run = wait_status(api, run_id, ("succeeded", "failed"))
    assert run["status"] == "failed" and "series: needs at least 10 frames" in run["error"]


@pytest.mark.slow
def test_a_malformed_csv_upload_is_a_422_naming_its_line_and_leaves_no_upload(tmp_path):
    from fastapi.testclient import TestClient

    from app.config import Settings
    from app.main import create_app

    token = "bending-token-0123456789abcdef"
    settings = Settings(data_dir=tmp_path, token=token, run_jobs=False)
    with TestClient(create_app(settings), base_url="http://127.0.0.1:8000") as api:
        api.headers["Authorization"] = f"Bearer {token}"
        body = b"time_s,angle_deg\n0.0,51.0\n0.1\n"  # the third line has no angle
        answer = api.post("/api/analyses/uploads", params={"filename": "bad.csv"}, content=body)
        assert answer.status_code == 422 and "line 3" in answer.json()["message"]
        assert not any((tmp_path / "uploads").iterdir())


def test_an_analysis_never_reads_a_file_outside_the_data_directory(tmp_path):
    from types import SimpleNamespace

    from app.config import Settings
    from app.db import repository
    from app.db.session import open_registry
    from app.jobs.specs import from_registry
    from app.jobs.worker import WorkerJob, run_analysis

    data = tmp_path / "data"
    outside = tmp_path / "secret.csv"
    outside.write_text("time_s,angle_deg\n0,1\n")
    settings = Settings(data_dir=data)
    _, factory = open_registry(settings)
    job = {
        "job": "analysis",
        "source": "../secret.csv",
        "fit": False,
        "light_on_s": None,
        "light_off_s": None,
    }
    with factory.begin() as session:
        run_id = repository.create_run(session, "analysis", "planted", job, status="running").id
    assert (
        run_analysis(WorkerJob(factory, run_id, settings, None, SimpleNamespace()), from_registry(job)) == 1
    )
    with factory.begin() as session:
        run = repository.get_run(session, run_id)
        assert run.status == "failed" and "inside the data directory" in run.error
    assert not (data / "runs" / "x" / "angles.csv").exists()


@pytest.mark.slow
def test_a_curve_that_starts_with_the_light_is_still_fitted_and_says_so():
    t, angles = strip_curve(SYNTHETIC_STRIPS["free strip"], seed=2)
    late = t >= 1.96  # the recording began just before the light came on
    fit = fit_model(t[late], angles[late], 2.0)
    low, high = fit.parameters["baseline_deg"].ci95  # the strip's return to it gives it
    assert low <= 10.0 <= high and high - low < 3.0
    assert any(w.startswith("baseline_deg: fewer than 3 frames before the light") for w in fit.warnings)
    with pytest.raises(ConfigError, match=r"^series: needs at least 12 frames"):
        fit_model(t[:5], angles[:5], 0.1)


def test_the_upload_inspector_exits_when_the_dashboard_is_killed(tmp_path):
    """A dashboard killed outright never shuts its inspector pool down; the inspector must not
    outlive it (it held 300 MB, and before this it waited for ever)."""
    script = (
        "import os, sys\n"
        "from app.upload_inspector import UploadInspector\n"
        "print(UploadInspector().start().warmed.result(timeout=300), flush=True)\n"
        "os.kill(os.getpid(), 9)\n"
    )
    parent = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=HANG_S)
    assert parent.returncode == -signal.SIGKILL, parent.stderr
    child = int(parent.stdout.split()[0])
    deadline = time.monotonic() + HANG_S
    while time.monotonic() < deadline and _alive(child):
        time.sleep(0.1)
    assert not _alive(child), f"the inspector {child} outlived the dashboard"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as stat:  # a zombie is gone, waiting only to be reaped
        return stat.read().split(")")[-1].split()[0] != "Z"
