"""``lcn console``: fire legs by hand from a terminal, the thesis's ``set_k`` prompt made safe.

A full-screen terminal view over the REST API (so it obeys the same interlock, lease and audit
log as every other client): it takes the rig lease at start, redraws once a second, and reads
single keys::

    1 2 3   fire the left, middle, right leg       arrows  jog the spot by the jog step
    i j k l hold to move the spot up, left, down, right (until the key is let go)
    a       arm            d  disarm               h       home both axes
    space   E-STOP         r  reset after e-stop   q       quit (disarms, frees the lease)
"""

from __future__ import annotations

import contextlib
import json
import os
import select
import sys
import termios
import time
import tty
import urllib.error
import urllib.request
from typing import Any

from app.db.statuses import ACTIVE_STATUSES
from lcn_core.sim.params import LEGS_BY_K

KEYS_HELP = (
    "1/2/3 fire left/middle/right  arrows jog  i/j/k/l hold to move  a arm  d disarm  h home  "
    "space E-STOP  r reset  q quit"
)
HOLD_KEYS = {"i": (0, 1), "k": (0, -1), "j": (-1, 0), "l": (1, 0)}
# A terminal sends no key-up: a held key is its auto-repeat. The first repeat comes after a delay
# (about half a second), then some 30 a second; the hold lasts past the first and ends this long
# after the last repeat (the server's own dead man stops it half a second after the last renewal).
FIRST_REPEAT_S, REPEAT_GAP_S, RENEW_EVERY_S = 0.7, 0.15, 0.15


class KeyHold:
    """One held move, renewed while its key repeats and released when the repeats stop."""

    def __init__(self, client: Any, direction: tuple[int, int], speed_mm_s: float) -> None:
        self.client, self.direction = client, direction
        reply = client.call(
            "POST", "/api/rig/jog/hold", {"dx": direction[0], "dy": direction[1], "speed_mm_s": speed_mm_s}
        )
        self.hold_id = reply["hold_id"]
        self.until = time.monotonic() + FIRST_REPEAT_S
        self.renewed = time.monotonic()

    def repeat(self) -> None:
        self.until = max(self.until, time.monotonic() + REPEAT_GAP_S)

    def tick(self) -> bool:
        """Renew or release; False once released (or ended by the rig)."""
        now = time.monotonic()
        if now > self.until:
            self.release()
            return False
        if now - self.renewed >= RENEW_EVERY_S:
            self.renewed = now
            try:
                self.client.call("POST", f"/api/rig/jog/hold/{self.hold_id}")
            except ServerRefused:  # it ended: the area's edge, a stop
                return False
        return True

    def release(self) -> None:
        with contextlib.suppress(ServerRefused):
            self.client.call("DELETE", f"/api/rig/jog/hold/{self.hold_id}")


ARROWS = {"\x1b[A": (0.0, 1.0), "\x1b[B": (0.0, -1.0), "\x1b[C": (1.0, 0.0), "\x1b[D": (-1.0, 0.0)}


class ServerRefused(RuntimeError):
    """The dashboard answered with an error, or could not be reached (the console shows why)."""


class RigClient:
    """The few REST calls the console makes (standard library only)."""

    def __init__(self, url: str, token: str) -> None:
        self.url, self.token = url.rstrip("/"), token
        self.lease: str | None = None

    def call(self, method: str, path: str, body: dict | None = None, timeout: float = 60.0) -> Any:
        headers = {"Authorization": f"Bearer {self.token}", "Content-Type": "application/json"}
        if self.lease:
            headers["X-Rig-Lease"] = self.lease
        data = None if body is None else json.dumps(body).encode()
        request = urllib.request.Request(self.url + path, data=data, method=method, headers=headers)
        try:
            with urllib.request.urlopen(request, timeout=timeout) as reply:
                raw = reply.read()
                return json.loads(raw) if raw else None
        except urllib.error.HTTPError as error:
            try:
                message = json.loads(error.read()).get("message", str(error))
            except ValueError:
                message = str(error)
            raise ServerRefused(f"{error.code}: {message}") from None
        except OSError as error:
            raise ServerRefused(f"cannot reach {self.url}: {error}") from None

    def take_lease(self, holder: str, join: bool = False) -> None:
        self.lease = self.call("POST", "/api/rig/lease", {"holder": holder, "join": join})["lease_id"]

    def wait_run(self, run_id: int, timeout: float = 300.0) -> dict:
        """The run once it is no longer queued or running (scripts that launch and wait)."""
        deadline = time.monotonic() + timeout
        while True:
            run = self.call("GET", f"/api/runs/{run_id}")
            if run["status"] not in ACTIVE_STATUSES:
                return run
            if time.monotonic() > deadline:
                raise ServerRefused(f"run {run_id} is still {run['status']} after {timeout:.0f} s")
            time.sleep(0.5)


def render(state: dict | None, log: list[str], jog_mm: float) -> str:
    lines = ["lcn console: manual leg firing", KEYS_HELP, ""]
    if state is None:
        lines.append("rig: not available")
    else:
        spot = state.get("spot_mm")
        lines.append(
            f"rig: {state['kind']}   interlock: {state['interlock'].upper()}   homed: {state['homed']}"
        )
        if state.get("reason"):
            lines.append(f"     reason: {state['reason']}")
        lines.append(f"laser spot: {_xy(spot)} mm   jog step {jog_mm:g} mm   fires: {state['fires']}")
        lines.append(f"lease: {state.get('lease_holder') or 'free'}")
        pose = state.get("pose")
        if pose:
            lines.append(
                f"robot: body {_xy(pose['middle'])}  angle {pose['angle_deg']:.1f} deg  "
                f"left {_xy(pose['left'])}  right {_xy(pose['right'])}  target {_xy(pose.get('target'))}"
            )
        else:
            lines.append("robot: no pose")
        lines += ["", "rig events:", *[f"  {e}" for e in state.get("events", [])[-5:]]]
    lines += ["", "console:", *[f"  {entry}" for entry in log[-8:]]]
    return "\x1b[H\x1b[2J" + "\r\n".join(lines) + "\r\n"


def _xy(point: Any) -> str:
    return "-" if not point else f"({point[0]:.2f}, {point[1]:.2f})"


def run_console(
    url: str, token: str, holder: str, duration_s: float, jog_mm: float, hold_speed_mm_s: float = 1.0
) -> int:
    client = RigClient(url, token)
    log: list[str] = []
    try:
        client.take_lease(holder)
        log.append(f"lease taken as {holder!r}")
    except ServerRefused as error:
        log.append(f"no lease ({error}): view only; e-stop still works")
    stdin = sys.stdin.fileno()
    saved = termios.tcgetattr(stdin) if os.isatty(stdin) else None
    if saved is not None:
        tty.setcbreak(stdin)
    out = sys.stdout
    state = None
    last_draw = 0.0
    holding: KeyHold | None = None
    try:
        while True:
            if holding is not None and not holding.tick():
                holding = None
                log.append("hold released")
                last_draw = 0.0
            if time.monotonic() - last_draw >= 1.0:
                try:
                    state = client.call("GET", "/api/rig")
                except ServerRefused as error:
                    state = None
                    log.append(str(error))
                out.write(render(state, log, jog_mm))
                out.flush()
                last_draw = time.monotonic()
            ready, _, _ = select.select([stdin], [], [], 0.05 if holding else 0.2)
            if not ready:
                continue
            key = os.read(stdin, 16).decode(errors="replace")
            if key == "q":
                break
            if key[:1] in HOLD_KEYS:
                direction = HOLD_KEYS[key[:1]]
                if holding is not None and holding.direction == direction:
                    holding.repeat()
                    continue
                if holding is not None:
                    holding.release()
                try:
                    holding = KeyHold(client, direction, hold_speed_mm_s)
                    log.append(f"holding {key[:1]}: the spot moves until the key is let go")
                except ServerRefused as error:
                    holding = None
                    log.append(f"hold: {error}")
                last_draw = 0.0
                continue
            action = _action(key, duration_s, jog_mm)
            if action is None:
                continue
            label, method, path, body = action
            log.append(f"{label} ...")
            out.write(render(state, log, jog_mm))
            out.flush()
            try:
                reply = client.call(method, path, body)
                state = reply["state"]
                fire = reply.get("fire")
                done = f"hit {fire['hit']}" if fire and fire["hit"] else ("missed" if fire else "ok")
                log[-1] = f"{label}: {done}"
            except ServerRefused as error:
                log[-1] = f"{label}: {error}"
            last_draw = 0.0
    finally:
        if holding is not None:
            holding.release()
        if saved is not None:
            termios.tcsetattr(stdin, termios.TCSADRAIN, saved)
        for method, path in (("POST", "/api/rig/disarm"), ("DELETE", "/api/rig/lease")):
            with contextlib.suppress(ServerRefused):
                client.call(method, path)
        out.write("\r\nconsole closed (rig disarmed)\r\n")
        out.flush()
    return 0


def _action(key: str, duration_s: float, jog_mm: float) -> tuple[str, str, str, dict | None] | None:
    if key in ("1", "2", "3"):
        leg = int(key)
        name = LEGS_BY_K[leg]
        return f"fire {name} leg", "POST", "/api/rig/fire", {"leg": leg, "duration_s": duration_s}
    if key in ARROWS:
        dx, dy = ARROWS[key]
        return (
            f"jog ({dx * jog_mm:+g}, {dy * jog_mm:+g}) mm",
            "POST",
            "/api/rig/jog",
            {
                "dx_mm": dx * jog_mm,
                "dy_mm": dy * jog_mm,
            },
        )
    simple = {
        "a": ("arm", "/api/rig/arm"),
        "d": ("disarm", "/api/rig/disarm"),
        "h": ("home", "/api/rig/home"),
        " ": ("E-STOP", "/api/rig/estop"),
        "r": ("reset", "/api/rig/reset"),
    }
    if key in simple:
        label, path = simple[key]
        return label, "POST", path, None
    return None
