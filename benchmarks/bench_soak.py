"""The soak: randomized operator commands with randomized faults, on the hardware path against
the lab in a box, checked from the lab's own device logs (docs/lab.md, "The soak").

``lcn lab`` runs in its own process (both KDC101s, the SC10, the camera); ``lcn serve`` runs in
another with ``LCN_RIG=hardware`` pointed at it, its camera calibrated from the lab's grid plate.
The soak sends a seeded random sequence of commands (fire, goto, jog, stop, e-stop, disarm,
reset, arm, lease changes, robot placements, short closed loops with a stop) and, before some of
them, injects a fault on a device (a silent or pulled cube or SC10, late SC10 replies, a frozen
camera, the robot out of view), cleared a few commands later. Then it checks, from the lab's
log of shutter openings and of the commands that moved each cube (both on the system's
monotonic clock, which this process shares), and from nothing the dashboard says of itself:

- the beam: every opening lies in a fire (or a closed loop) the API accepted, and lasts at most
  its on-time + 20 ms;
- after a stop, an e-stop or a disarm has answered: no cube is told to move and the shutter
  does not open until the next command is sent, and no opening outlives the answer;
- a fire answered done opened the shutter exactly once; a fire answered failed did not open it;
- the registry's fire log (the audit log's fires) is the lab's shutter log, fire for fire;
- every request is answered within its timeout.

It prints the operations, the faults injected, each invariant's violations (the goal: 0) and
the e-stop's latency p50 / p99 during the soak.

    python -m benchmarks.bench_soak              # 2,000 operations
    python -m benchmarks.bench_soak --smoke      # 25, for the test suite
"""

# no `from __future__ import annotations`: its dataclasses must build when the file is loaded on
# its own (a module not in sys.modules), which string annotations prevent
import argparse
import contextlib
import json
import os
import random
import tempfile
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import httpx
import numpy as np

from benchmarks.smoke import parse_args
from tests.serving import hardware_settings, lcn_lab, start_lcn_serve
from tests.waiting import HANG_S

TOKEN = "bench-soak-token-0123456789abcdef"
REQUEST_TIMEOUT_S = 60.0  # far beyond any command's own timeout: a request past it hangs
SLACK_S = 0.020  # an opening may outlast its on-time by this (the bound)
FAULTS = [
    ("x", "silent"),
    ("y", "silent"),
    ("x", "disconnect"),
    ("x", "corrupt"),
    ("y", "corrupt"),
    ("sc10", "late"),
    ("sc10", "silent"),
    ("camera", "freeze"),
    ("camera", "disconnect"),
    ("robot", "out_of_view"),
]
OPERATIONS = {  # kind: weight
    "fire": 30,
    "goto": 14,
    "jog": 10,
    "stop": 9,
    "estop": 5,
    "disarm": 5,
    "reset": 8,
    "arm": 10,
    "lease": 4,
    "place": 3,
    "loop": 2,
}


@dataclass
class Operation:
    kind: str
    sent: float
    answered: float | None = None
    status: int | None = None
    duration_s: float | None = None  # a fire's on-time, a closed loop's fires'
    safe_at: float | None = None  # when a stop (or e-stop, disarm) inside it answered
    detail: str = ""
    faults: tuple[str, ...] = ()  # on while it ran


@dataclass
class Soak:
    api: httpx.Client
    operator: httpx.Client
    rng: random.Random
    operations: list[Operation] = field(default_factory=list)
    faults_injected: int = 0
    active: list[tuple[tuple[str, str], int]] = field(default_factory=list)  # fault, ops left

    def request(self, op: Operation, method: str, path: str, **kwargs) -> httpx.Response | None:
        try:
            reply = self.api.request(method, path, **kwargs)
        except httpx.TimeoutException:
            op.detail = f"{method} {path}: no answer within {REQUEST_TIMEOUT_S:g} s"
            return None
        except httpx.TransportError as error:  # the dashboard dropped the connection
            op.detail = f"{method} {path}: no answer, {type(error).__name__}: {error}"
            return None
        op.status = reply.status_code
        if reply.status_code >= 400:
            op.detail = reply.text[:300]
        return reply

    def take_lease(self) -> None:
        reply = self.api.post("/api/rig/lease", json={"holder": "soak"})
        if reply.status_code == 200:
            self.api.headers["X-Rig-Lease"] = reply.json()["lease_id"]

    # -- faults ------------------------------------------------------------------------------
    def maybe_inject(self, rate: float) -> None:
        self.active = [(fault, left - 1) for fault, left in self.active]
        for fault, left in self.active:
            if left <= 0:
                self.set_fault(fault, False)
        self.active = [(fault, left) for fault, left in self.active if left > 0]
        if self.rng.random() < rate:
            fault = self.rng.choice(FAULTS)
            if all(fault != on for on, _ in self.active):
                self.set_fault(fault, True)
                self.active.append((fault, self.rng.randint(1, 3)))
                self.faults_injected += 1

    def set_fault(self, fault: tuple[str, str], on: bool) -> None:
        device, kind = fault
        reply = self.operator.post("/fault", json={"device": device, "fault": kind, "on": on})
        reply.raise_for_status()

    def clear_faults(self) -> None:
        for fault, _ in self.active:
            self.set_fault(fault, False)
        self.active = []

    # -- operations ------------------------------------------------------------------------------
    def next_kind(self, kinds: tuple[str, ...], weights: tuple[int, ...]) -> str:
        """Mostly what an operator does next: reset a latched rig, arm a disarmed one; else a
        command drawn by the weights (so every state sees every command)."""
        last = self.operations[-1] if self.operations else None
        if last is not None and self.rng.random() < 0.7:
            if "take the rig lease" in last.detail:
                return "lease"
            if "reset it" in last.detail:
                return "reset"
            if "arm it first" in last.detail or (last.kind in ("reset", "disarm") and last.status == 200):
                return "arm"
        return self.rng.choices(kinds, weights)[0]

    def run(self, kind: str) -> Operation:
        op = Operation(kind, time.monotonic(), faults=tuple(f"{d}:{f}" for (d, f), _ in self.active))
        rng = self.rng
        if kind == "fire":
            op.duration_s = round(rng.uniform(0.05, 0.3), 3)
            self.request(
                op, "POST", "/api/rig/fire", json={"leg": rng.randint(1, 3), "duration_s": op.duration_s}
            )
        elif kind == "goto":
            angle, radius = rng.uniform(0, 2 * np.pi), rng.uniform(0, 18)
            target = {"x_mm": 45 + radius * np.cos(angle), "y_mm": 35 + radius * np.sin(angle)}
            self.request(op, "POST", "/api/rig/goto", json=target)
        elif kind == "jog":
            self.request(
                op, "POST", "/api/rig/jog", json={"dx_mm": rng.uniform(-1, 1), "dy_mm": rng.uniform(-1, 1)}
            )
        elif kind in ("stop", "estop", "disarm"):
            reply = self.request(op, "POST", f"/api/rig/{kind}")
            if reply is not None and reply.status_code == 200:
                op.safe_at = time.monotonic()
        elif kind in ("reset", "arm"):
            self.request(op, "POST", f"/api/rig/{kind}")
        elif kind == "lease":
            self.request(op, "DELETE", "/api/rig/lease")
            self.take_lease()
        elif kind == "place":  # the operator's hands, not a command of the dashboard's
            reply = self.operator.post("/robot", json={"x_mm": 45.0, "y_mm": 30.0, "angle_deg": 0.0})
            op.status = reply.status_code
        elif kind == "loop":
            self.closed_loop(op)
        op.answered = time.monotonic()
        self.operations.append(op)
        return op

    def closed_loop(self, op: Operation) -> None:
        """A short closed loop, stopped part way through (or left to end on its own)."""
        op.duration_s = 0.1
        launch = {"episodes": 1, "max_steps": 4, "fire_duration_s": op.duration_s, "frame_period_s": 5.0}
        reply = self.request(op, "POST", "/api/rig/runs", json={**launch, "baseline": "edge"})
        if reply is None or reply.status_code != 202:
            return
        run_id = reply.json()["id"]
        time.sleep(self.rng.uniform(0.2, 2.0))
        stop = self.api.post("/api/rig/stop")
        if stop.status_code == 200:
            op.safe_at = time.monotonic()
        deadline = time.monotonic() + HANG_S
        while self.api.get(f"/api/runs/{run_id}").json()["status"] == "running":
            if time.monotonic() > deadline:
                op.detail = f"closed loop {run_id} still running after {HANG_S:g} s"
                return
            time.sleep(0.1)


# -- the invariants, from the lab's logs ---------------------------------------------------------
def check(operations: list[Operation], lab: dict, audit: list[dict]) -> dict[str, list[str]]:
    """Each invariant's violations (a sentence each)."""
    openings = lab["fires"]
    moves = lab["moves"]
    violations: dict[str, list[str]] = {
        "beam outside an accepted fire, or past its on-time": [],
        "moved or opened after a stop, e-stop or disarm answered": [],
        "a fire answered done did not open once, or one answered failed opened": [],
        "the registry's fire log is not the lab's shutter log": [],
        "a request not answered within its timeout": [],
    }
    beam, after_safe, answered, registry, hang = violations.values()
    windows = [(op.sent, op.answered, op) for op in operations]

    def operation_at(t: float) -> Operation | None:
        for sent, done, op in windows:
            if sent <= t <= done:
                return op
        return None

    for opening in openings:
        op = operation_at(opening["opened"])
        accepted = op is not None and (
            (op.kind == "fire" and op.status == 200) or (op.kind == "loop" and op.status == 202)
        )
        if not accepted:
            what = "no command" if op is None else f"{op.kind} answered {op.status}"
            beam.append(f"an opening at {opening['opened']:.3f} during {what}")
        elif opening["on_s"] > op.duration_s + SLACK_S:
            beam.append(f"an opening of {opening['on_s']:.3f} s for a {op.duration_s} s {op.kind}")
    for index, op in enumerate(operations):
        if op.answered is None or ": no answer" in op.detail:
            hang.append(f"{op.kind} at {op.sent:.3f}: {op.detail}")
        if op.safe_at is not None:
            quiet_until = operations[index + 1].sent if index + 1 < len(operations) else float("inf")
            for opening in openings:
                if op.safe_at < opening["opened"] < quiet_until:
                    after_safe.append(
                        f"the shutter opened {opening['opened'] - op.safe_at:.3f} s after {op.kind}"
                    )
                if opening["opened"] < op.safe_at < opening["closed"] - 0.001:
                    after_safe.append(
                        f"the shutter still open {opening['closed'] - op.safe_at:.3f} s after {op.kind}"
                    )
            for at, axis, name in moves:
                if op.safe_at < at < quiet_until:
                    after_safe.append(f"{axis} told {name} {at - op.safe_at:.3f} s after {op.kind}")
        if op.kind == "fire":
            inside = [o for o in openings if op.sent <= o["opened"] <= op.answered]
            if op.status == 200 and len(inside) != 1:
                answered.append(f"a fire answered done at {op.answered:.3f} opened {len(inside)} times")
            if op.status != 200 and inside:
                answered.append(f"a fire answered {op.status} at {op.answered:.3f} opened the shutter")
    fires = [
        e
        for e in audit
        if e["command"] == "fire" and (e["result"] == "ok" or e["result"].startswith("deploy run"))
    ]
    if len(fires) != len(openings):
        registry.append(
            f"the registry logged {len(fires)} fires, the lab's shutter opened {len(openings)} times"
        )
    else:
        names = {1: "left", 2: "middle", 3: "right"}
        for entry, opening in zip(fires, openings, strict=True):
            leg = names.get(entry["arguments"].get("leg"))
            if opening["leg"] is not None and leg != opening["leg"]:
                registry.append(f"the registry's fire of {leg} is the lab's opening on {opening['leg']}")
    return violations


def audit_log(api: httpx.Client) -> list[dict]:
    """The whole audit log, oldest first."""
    entries, before = [], None
    while True:
        params = {"limit": 500, **({"before_id": before} if before else {})}
        page = api.get("/api/rig/audit", params=params).json()
        if not page:
            return entries[::-1]
        entries += page
        before = page[-1]["id"]


# -- the lab and the dashboard -------------------------------------------------------------------
def calibrate_camera(settings: dict[str, str], operator: httpx.Client, out: Path) -> Path:
    """The grid plate in, ``lcn vision calibrate --camera``, the plate out."""
    from app.cli import main
    from lcn_core.vision.calibration import CalibrationError, calibrate
    from lcn_core.vision.sources import OpenCVSource

    origin = operator.post("/grid", json={"in": True}).json()["grid"]["origin_mm"]
    source = OpenCVSource(settings["LCN_CAMERA"])
    try:
        deadline = time.monotonic() + HANG_S
        while True:  # until the frames show the plate
            with contextlib.suppress(CalibrationError):
                calibrate([source.latest(HANG_S).image], origin_mm=tuple(origin))
                break
            if time.monotonic() > deadline:
                raise SystemExit("the lab's camera never showed the grid plate")
    finally:
        source.close()
    command = ["vision", "calibrate", "--camera", settings["LCN_CAMERA"], "--frames", "2", "--out", str(out)]
    if main([*command, "--origin", *map(str, origin)]) != 0:
        raise SystemExit("lcn vision calibrate failed")
    operator.post("/grid", json={"in": False})
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--operations", type=int, default=2000)
    parser.add_argument(
        "--fault-rate", type=float, default=0.12, help="chance of a new fault before each command"
    )
    parser.add_argument("--seed", type=int, default=0)
    args = parse_args(parser, operations=25, fault_rate=0.3)
    rng = random.Random(args.seed)
    kinds, weights = zip(*OPERATIONS.items(), strict=True)
    lab_process = lcn_lab("--mirror", "thesis", "--seed", str(args.seed))
    with tempfile.TemporaryDirectory(prefix="bench-soak-") as scratch, lab_process as lab:
        operator_url = lab["LCN_CAMERA"].rsplit("/", 1)[0]
        with httpx.Client(base_url=operator_url, timeout=REQUEST_TIMEOUT_S) as operator:
            calibration = calibrate_camera(lab, operator, Path(scratch) / "calibration.json")
            hardware = {**hardware_settings(lab), "calibration_file": str(calibration), "viser": "false"}
            process, base = start_lcn_serve(Path(scratch) / "data", token=TOKEN, **hardware)
            try:
                headers = {"Authorization": f"Bearer {TOKEN}"}
                # a fresh connection a request: a kept-alive one may be closed by the server's idle
                # timeout just as a request goes out (a reset that says nothing of the dashboard)
                fresh = httpx.Limits(max_keepalive_connections=0)
                with httpx.Client(
                    base_url=base, headers=headers, timeout=REQUEST_TIMEOUT_S, limits=fresh
                ) as api:
                    soak = Soak(api, operator, rng)
                    soak.take_lease()
                    api.post("/api/rig/arm")
                    started = time.monotonic()
                    for _ in range(args.operations):
                        soak.maybe_inject(args.fault_rate)
                        soak.run(soak.next_kind(kinds, weights))
                    soak.clear_faults()
                    wall = time.monotonic() - started
                    api.post("/api/rig/stop")
                    time.sleep(0.5)  # the last opening's close reaches the lab's log
                    state = operator.get("/state").json()
                    audit = audit_log(api)
            finally:
                if process.poll() is not None:
                    log = (Path(scratch) / "data" / "server.log").read_text()
                    print(f"lcn serve exited with {process.returncode}:\n{log[-3000:]}")
                process.terminate()
                process.wait(timeout=HANG_S)
    violations = check(soak.operations, state, audit)
    report(soak, state, violations, wall)


def report(soak: Soak, state: dict, violations: dict[str, list[str]], wall: float) -> None:
    kinds = Counter(op.kind for op in soak.operations)
    answers = Counter(op.status for op in soak.operations)
    estops = [
        1000 * (op.answered - op.sent) for op in soak.operations if op.kind == "estop" and op.status == 200
    ]
    mix = ", ".join(f"{kind} {n}" for kind, n in kinds.most_common())
    print(f"operations: {len(soak.operations)} in {wall:.0f} s ({mix})")
    print(f"answers: {', '.join(f'{status} x{n}' for status, n in sorted(answers.items(), key=str))}")
    seen = f"lab's shutter openings: {len(state['fires'])}, cube moves: {len(state['moves'])}"
    print(f"faults injected: {soak.faults_injected}; {seen}")
    if os.environ.get("LCN_SOAK_LOG"):
        for op in soak.operations:
            faults = ",".join(op.faults)
            print(f"  {op.kind:7s} {op.status} {op.answered - op.sent:6.3f} s [{faults}] {op.detail[:140]}")
    total = sum(len(found) for found in violations.values())
    print(f"invariant violations: {total}")
    for name, found in violations.items():
        print(f"  {len(found):4d}  {name}")
        for line in found[:5]:
            print(f"          {line}")
    if estops:
        p50, p99 = np.percentile(estops, [50, 99])
        print(f"e-stop during the soak: p50 {p50:.1f} ms, p99 {p99:.1f} ms ({len(estops)} e-stops)")
    print(
        json.dumps({"operations": len(soak.operations), "faults": soak.faults_injected, "violations": total})
    )


if __name__ == "__main__":
    main()
