"""Press and hold: the continuous jog through the API, as the panel and the console use it."""

from __future__ import annotations

import math
import time

import pytest
from fastapi.testclient import TestClient

from app.config import Settings
from app.main import create_app
from app.rig_service import HOLD_LAPSE_S
from lcn_core.rig.steering import THESIS_AREA
from tests.waiting import HANG_S, eventually

TOKEN = "hold-token-0123456789abcdef"


@pytest.fixture
def api(tmp_path):
    settings = Settings(data_dir=tmp_path, token=TOKEN, run_jobs=False, viser=False)
    with TestClient(create_app(settings), base_url="http://127.0.0.1:8000") as client:
        client.headers["Authorization"] = f"Bearer {TOKEN}"
        client.headers["X-Rig-Lease"] = client.post("/api/rig/lease", json={"holder": "hand"}).json()[
            "lease_id"
        ]
        yield client


def spot(api) -> tuple[float, float]:
    return tuple(api.get("/api/rig").json()["spot_mm"])


def idle(api) -> bool:
    return api.get("/api/rig").json()["commands"] == 0


def test_a_held_jog_moves_while_renewed_and_stops_on_release(api):
    assert api.post("/api/rig/goto", json={"x_mm": 40.0, "y_mm": 35.0}).status_code == 200
    hold = api.post("/api/rig/jog/hold", json={"dx": 1, "dy": 0, "speed_mm_s": 2.0})
    assert hold.status_code == 200, hold.text
    hold_id = hold.json()["hold_id"]
    assert hold.json()["renew_within_s"] == HOLD_LAPSE_S
    eventually(lambda: api.post(f"/api/rig/jog/hold/{hold_id}").status_code == 200 and spot(api)[0] > 40.5)
    assert api.delete(f"/api/rig/jog/hold/{hold_id}").status_code == 204
    eventually(lambda: idle(api), what="the held jog ending")
    stopped = spot(api)
    assert 40.5 < stopped[0] < THESIS_AREA.x_max and stopped[1] == pytest.approx(35.0, abs=0.05)
    time.sleep(0.5)
    assert spot(api) == pytest.approx(stopped, abs=1e-6)  # nothing moves after the release
    renewed = api.post(f"/api/rig/jog/hold/{hold_id}")
    assert renewed.status_code == 409 and renewed.json()["message"].endswith("has ended: released")


def test_a_held_jog_whose_renewals_stop_stops_by_itself(api):
    """The page closed mid-hold, the release never comes: the dead man's handle stops it."""
    api.post("/api/rig/goto", json={"x_mm": 40.0, "y_mm": 35.0})
    hold_id = api.post("/api/rig/jog/hold", json={"dx": 0, "dy": 1, "speed_mm_s": 2.0}).json()["hold_id"]
    eventually(lambda: idle(api), what="the lapsed hold ending")
    renewed = api.post(f"/api/rig/jog/hold/{hold_id}")
    assert (
        renewed.status_code == 409
        and f"lapsed: not renewed within {HOLD_LAPSE_S:g} s" in renewed.json()["message"]
    )
    assert spot(api)[1] < 35.0 + 2.0 * HOLD_LAPSE_S + 1.0  # about half a second's travel, no more


def test_a_held_jog_never_leaves_the_allowed_area(api):
    """Held towards the corner, the spot stops at the area's edge, and the hold says so. Before:
    the test took any end of the hold for the edge, and on a busy machine a renewal that came
    late ended it short of the edge (the dead man's handle at work; CI saw it 0.09 mm short).
    A hold now says why it ended; one that lapsed is pressed again from where it stopped."""
    api.post("/api/rig/goto", json={"x_mm": THESIS_AREA.x_max - 1.0, "y_mm": THESIS_AREA.y_max - 1.0})
    # what CI hit, made certain: no renewal in time; the spot stops short, and the hold says why
    lapsed = api.post("/api/rig/jog/hold", json={"dx": 1, "dy": 1, "speed_mm_s": 2.0}).json()["hold_id"]
    eventually(lambda: idle(api), what="the unrenewed hold ending")
    short = spot(api)
    assert short[0] < THESIS_AREA.x_max - 0.05 and short[1] < THESIS_AREA.y_max - 0.05
    assert "lapsed" in api.post(f"/api/rig/jog/hold/{lapsed}").json()["message"]
    ended, deadline = "", time.monotonic() + HANG_S
    while not ended.endswith("at the edge of the mirror's allowed area"):
        assert time.monotonic() < deadline, f"no hold reached the edge; the last {ended}"
        hold_id = api.post("/api/rig/jog/hold", json={"dx": 1, "dy": 1, "speed_mm_s": 2.0}).json()["hold_id"]

        def has_ended(hold_id: str = hold_id) -> bool:
            nonlocal ended
            here = spot(api)
            assert THESIS_AREA.x_min - 1e-3 <= here[0] <= THESIS_AREA.x_max + 1e-3
            assert THESIS_AREA.y_min - 1e-3 <= here[1] <= THESIS_AREA.y_max + 1e-3
            renewed = api.post(f"/api/rig/jog/hold/{hold_id}")
            ended = renewed.json()["message"] if renewed.status_code == 409 else ""
            return renewed.status_code == 409

        eventually(has_ended, what="the hold ending")
        assert "lapsed" in ended or ended.endswith("allowed area"), ended
        eventually(lambda: idle(api), what="the hold's move ending")
    x, y = spot(api)
    assert math.isclose(x, THESIS_AREA.x_max, abs_tol=0.05) or math.isclose(
        y, THESIS_AREA.y_max, abs_tol=0.05
    )


def test_an_estop_ends_a_held_jog_and_nothing_moves_after(api):
    api.post("/api/rig/goto", json={"x_mm": 30.0, "y_mm": 30.0})
    hold_id = api.post("/api/rig/jog/hold", json={"dx": -1, "dy": 0, "speed_mm_s": 1.0}).json()["hold_id"]
    eventually(lambda: api.post(f"/api/rig/jog/hold/{hold_id}").status_code == 200 and spot(api)[0] < 29.8)
    assert api.post("/api/rig/estop").status_code == 200
    after = spot(api)
    eventually(lambda: idle(api))
    time.sleep(0.5)
    assert spot(api) == pytest.approx(after, abs=1e-3)
    assert api.post(f"/api/rig/jog/hold/{hold_id}").status_code == 409
    assert api.get("/api/rig").json()["interlock"] == "estopped"


@pytest.mark.parametrize(
    "body, field",
    [
        ({"dx": 2}, "dx"),
        ({"dx": True}, "dx"),
        ({"dx": 1, "speed_mm_s": 3.0}, "speed_mm_s"),
        ({"dy": 0.5}, "dy"),
    ],
)
def test_a_bad_hold_is_refused_and_moves_nothing(api, body, field):
    before = spot(api)
    refused = api.post("/api/rig/jog/hold", json=body)
    assert refused.status_code == 422 and refused.json()["fields"][0]["field"] == field, refused.text
    assert api.post("/api/rig/jog/hold", json={"dx": 0, "dy": 0}).status_code == 422  # no direction
    assert spot(api) == before
