"""Save a 1280 x 800 screenshot of every page of a running dashboard (for the README).

    .venv/bin/python scripts/screenshots.py --url http://127.0.0.1:8000 [--prepare]

(the token from LCN_TOKEN or the data folder's token file, as ``lcn console`` reads it)

``--prepare`` first gives the pages something to show: a short training run, a second one with
another seed (for the comparison), a greedy-baseline evaluation with recorded episodes, a small
sweep, and an armed rig with one leg fired. Uses Debian's Chromium (``apt-get install chromium``) through
Playwright; nothing is downloaded.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

from app.console import RigClient
from app.viz.chromium import launch

SHORT_RUN = {"preset": "fast", "stage": 1, "episodes": 60, "eval_every": 1000, "eval_episodes": 200}


def prepare(api: RigClient) -> dict[str, int]:
    """Runs, an evaluation and a fired leg, so that no page is empty."""
    first = api.call("POST", "/api/runs", {**SHORT_RUN, "name": "screenshot run A", "seed": 1})["id"]
    second = api.call("POST", "/api/runs", {**SHORT_RUN, "name": "screenshot run B", "seed": 2})["id"]
    evaluation = api.call(
        "POST",
        "/api/evaluations",
        {"baseline": "greedy", "stage": 4, "episodes": 300, "max_steps": [20, 50], "trajectories": 4},
    )["id"]
    analysis = prepare_analysis(api)
    sweep = api.call(
        "POST",
        "/api/sweeps",
        {
            "name": "learning rate x seeds (stage 4)",
            "base": {"preset": "fast", "stage": 4, "steps": 40_000, "final_eval_episodes": 20_000},
            "grid": {"dqn.lr": [0.0005, 0.002], "seed": [0, 1, 2]},
        },
    )["run"]["id"]
    identification = prepare_identification(api)
    for run_id in (first, second, evaluation, analysis, sweep, identification):
        api.wait_run(run_id)
    api.take_lease("dashboard", join=True)
    api.call("POST", "/api/rig/reset", {})
    api.call("POST", "/api/rig/arm", {})
    for leg in (2, 1, 2):
        api.call("POST", "/api/rig/fire", {"leg": leg, "duration_s": 0.3})
    return {
        "first": first,
        "second": second,
        "evaluation": evaluation,
        "analysis": analysis,
        "sweep": sweep,
        "identification": identification,
    }


def prepare_identification(api: RigClient) -> int:
    """An identification of 300 fires of a robot that drifts on every forward move."""
    import numpy as np

    from benchmarks.bench_identify import TRUTHS, simulated_fires

    fires = [vars(f) for f in simulated_fires(TRUTHS["drift -25 on forward"], 300, np.random.default_rng(1))]
    return api.call("POST", "/api/identifications", {"fires": fires, "name": "a drifting robot"})["id"]


def prepare_analysis(api: RigClient) -> int:
    """A synthetic bending-strip video (the thesis's curve, shortened), uploaded and analysed."""
    import numpy as np

    from lcn_core.vision.synthetic_strips import StripGeometry, render_strip, thesis_curve, write_video

    geometry = StripGeometry(base=(240.0, 240.0))
    times = np.arange(0.0, 36.0, 1 / 10)
    with tempfile.TemporaryDirectory() as folder:
        frames = (render_strip(a, geometry, noise_sigma=6.0) for a in thesis_curve(times))
        video = write_video(frames, Path(folder) / "strip.avi", fps=10.0)
        request = urllib.request.Request(
            f"{api.url}/api/analyses/uploads?filename=strip.avi", data=video.read_bytes(), method="POST"
        )
        request.add_header("Authorization", f"Bearer {api.token}")
        request.add_header("Content-Type", "application/octet-stream")
        with urllib.request.urlopen(request, timeout=60) as reply:
            upload_id = json.loads(reply.read())["upload_id"]
    body = {"upload_id": upload_id, "base": [240, 240], "name": "thesis strip (synthetic)"}
    return api.call("POST", "/api/analyses", body)["id"]


def pages(ids: dict[str, int] | None, api: RigClient) -> list[tuple[str, str, str]]:
    """(file name, address, a selector that shows the page has its data)."""
    if ids is None:
        runs = api.call("GET", "/api/runs?kind=train&limit=2")["items"]
        evaluations = api.call("GET", "/api/runs?kind=evaluate&limit=1")["items"]
        ids = {
            "first": runs[-1]["id"] if runs else 1,
            "second": runs[0]["id"] if runs else 2,
            "evaluation": evaluations[0]["id"] if evaluations else 1,
        }
        analyses = api.call("GET", "/api/runs?kind=analysis&limit=1")["items"]
        ids["analysis"] = analyses[0]["id"] if analyses else 1
        sweeps = api.call("GET", "/api/sweeps?limit=1")["items"]
        ids["sweep"] = sweeps[0]["id"] if sweeps else 1
        identifications = api.call("GET", "/api/identifications?limit=1")["items"]
        ids["identification"] = identifications[0]["id"] if identifications else 1
    return [
        ("01-runs.png", "#/runs", "#runs-table tbody tr"),
        ("02-run-detail.png", f"#/run/{ids['first']}", "#curves canvas"),
        ("03-compare.png", f"#/compare?ids={ids['first']},{ids['second']}", "#compare-chart canvas"),
        ("04-launch.png", "#/launch", "#launch-form select"),
        ("05-evaluate.png", f"#/evaluate?show={ids['evaluation']}", "#eval-results"),
        ("06-rig.png", "#/rig", "#rig-state[data-state]"),
        ("07-replay.png", f"#/replay?run={ids['evaluation']}&index=0", "#replay-step-info:not(:empty)"),
        ("08-viser.png", "/viser/", "text=Fire middle"),
        ("09-bending.png", f"#/analyse/{ids['analysis']}", "#analysis-chart canvas"),
        ("10-sweep.png", f"#/sweep/{ids['sweep']}", "#sweep-children .ci-dot"),
        ("11-identify.png", f"#/identify/{ids['identification']}", "#ident-table"),
        ("12-report.png", f"/api/runs/{ids['first']}/report", "svg.figure"),
    ]


def dismiss_notifications(page) -> None:
    """Close viser's "software WebGL" notices (in the page and in the rig page's frame)."""
    for frame in page.frames:
        for close in frame.locator(".mantine-Notification-closeButton").all():
            with contextlib.suppress(Exception):  # it closed itself meanwhile
                close.click(timeout=2_000)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--url", default="http://127.0.0.1:8000")
    parser.add_argument("--out", type=Path, default=Path("docs/screenshots"))
    parser.add_argument(
        "--prepare", action="store_true", help="first create runs, an evaluation, rig activity"
    )
    parser.add_argument(
        "--only", nargs="+", metavar="NAME", help="only these pictures (e.g. 11-identify.png)"
    )
    args = parser.parse_args(argv)
    from playwright.sync_api import sync_playwright

    from app.cli.client import dashboard_address

    url, token = dashboard_address(args.url)
    api = RigClient(url, token)
    ids = prepare(api) if args.prepare else None
    args.out.mkdir(parents=True, exist_ok=True)
    with sync_playwright() as playwright:
        browser = launch(playwright)
        page = browser.new_page(viewport={"width": 1280, "height": 800})
        page.goto(f"{url}/?token={token}")
        for name, address, ready in pages(ids, api):
            if args.only and name not in args.only:
                continue
            page.goto(f"{args.url}/{address}" if address.startswith("#") else args.url + address)
            page.locator(ready).first.wait_for(timeout=30_000)
            if "viser" in address or "rig" in address:
                time.sleep(4)  # the scene fades in on software WebGL
                dismiss_notifications(page)
            time.sleep(0.8)
            page.screenshot(path=str(args.out / name))
            print(f"saved {args.out / name}")
        browser.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
