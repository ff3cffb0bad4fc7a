"""Figures as inline SVG text: a report stays one self-contained HTML file (no scripts, no
network, nothing to install), and a figure is sharp at any zoom and in print."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from html import escape

PALETTE = ("#1f6fd1", "#d04020", "#1c8a45", "#8e44ad", "#c77700", "#00838f")
WIDTH, HEIGHT, MARGIN = 640, 300, (48, 16, 40, 60)  # margins: top, right, bottom, left


@dataclass(frozen=True)
class Series:
    label: str
    x: Sequence[float]
    y: Sequence[float | None]
    dashed: bool = False
    faint: bool = False


def _ticks(low: float, high: float, count: int = 5) -> list[float]:
    """Round tick values covering [low, high] (1, 2 or 5 times a power of ten apart)."""
    if not math.isfinite(low) or not math.isfinite(high) or high <= low:
        return [low]
    raw = (high - low) / count
    power = 10 ** math.floor(math.log10(raw))
    step = min((m * power for m in (1, 2, 5, 10) if m * power >= raw), default=raw)
    first = math.ceil(low / step) * step
    return [first + i * step for i in range(int((high - first) / step + 1e-9) + 1)]


def _fmt(value: float) -> str:
    """A tick's label, short and distinct from its neighbours' (150k and 250k, never 2e+05
    twice: the ticks are 1, 2 or 5 times a power of ten apart, four significant digits hold them)."""
    magnitude = abs(value)
    if magnitude >= 1e6:
        return f"{value / 1e6:.4g}M"
    if magnitude >= 1e4:
        return f"{value / 1e3:.4g}k"
    if value != 0 and magnitude < 1e-3:
        return f"{value:.2g}"
    return f"{value:,.3f}".rstrip("0").rstrip(".")


def line_chart(
    series: Sequence[Series],
    x_label: str,
    y_label: str,
    title: str,
    y_range: tuple[float, float] | None = None,
) -> str:
    """Lines on shared axes, with a legend; ``None`` values break a line."""
    top, right, bottom, left = MARGIN
    xs = [x for s in series for x in s.x]
    ys = [y for s in series for y in s.y if y is not None and math.isfinite(y)]
    if not xs or not ys:
        return f'<p class="muted">{escape(title)}: no data.</p>'
    x0, x1 = min(xs), max(xs)
    y0, y1 = y_range or (min(ys), max(ys))
    if x1 == x0:
        x1 = x0 + 1
    if y1 == y0:
        y0, y1 = y0 - 1, y1 + 1
    pad = 0.0 if y_range else 0.05 * (y1 - y0)
    y0, y1 = y0 - pad, y1 + pad
    plot_w, plot_h = WIDTH - left - right, HEIGHT - top - bottom

    def px(x: float, y: float) -> tuple[float, float]:
        return left + (x - x0) / (x1 - x0) * plot_w, top + (1 - (y - y0) / (y1 - y0)) * plot_h

    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {WIDTH} {HEIGHT}" role="img" '
        f'aria-label="{escape(title)}" class="figure">',
        f'<text x="{WIDTH / 2}" y="18" text-anchor="middle" class="title">{escape(title)}</text>',
        f'<rect x="{left}" y="{top}" width="{plot_w}" height="{plot_h}" class="frame"/>',
    ]
    for tick in _ticks(x0, x1):
        x, _ = px(tick, y0)
        parts.append(f'<line x1="{x:.1f}" y1="{top}" x2="{x:.1f}" y2="{top + plot_h}" class="grid"/>')
        parts.append(f'<text x="{x:.1f}" y="{top + plot_h + 14}" text-anchor="middle">{_fmt(tick)}</text>')
    for tick in _ticks(y0, y1):
        _, y = px(x0, tick)
        parts.append(f'<line x1="{left}" y1="{y:.1f}" x2="{left + plot_w}" y2="{y:.1f}" class="grid"/>')
        parts.append(f'<text x="{left - 4}" y="{y + 4:.1f}" text-anchor="end">{_fmt(tick)}</text>')
    parts.append(
        f'<text x="{left + plot_w / 2}" y="{HEIGHT - 6}" text-anchor="middle">{escape(x_label)}</text>'
    )
    parts.append(
        f'<text transform="translate(14 {top + plot_h / 2}) rotate(-90)" text-anchor="middle">'
        f"{escape(y_label)}</text>"
    )
    for index, s in enumerate(series):
        colour = PALETTE[index % len(PALETTE)]
        runs: list[list[str]] = [[]]  # a missing value starts a new line
        for x, y in zip(s.x, s.y, strict=True):
            if y is None or not math.isfinite(y):
                runs.append([])
                continue
            runs[-1].append("{:.1f},{:.1f}".format(*px(x, min(max(y, y0), y1))))
        runs = [points for points in runs if points]
        style = f'stroke="{colour}" stroke-width="{1 if s.faint else 2}"'
        style += ' stroke-opacity="0.35"' if s.faint else ""
        style += ' stroke-dasharray="6 4"' if s.dashed else ""
        for points in runs:
            parts.append(f'<polyline fill="none" {style} points="{" ".join(points)}"/>')
        lx = left + 8 + 150 * index
        parts.append(f'<line x1="{lx}" y1="34" x2="{lx + 18}" y2="34" {style}/>')
        parts.append(f'<text x="{lx + 22}" y="38">{escape(s.label)}</text>')
    parts.append("</svg>")
    return "".join(parts)


def trajectory_figure(
    poses: Sequence[tuple[float, float, float]],
    target: tuple[float, float],
    circle: tuple[float, float, float],
    title: str,
    proximity: float | None = None,
    mission: dict | None = None,
) -> str:
    """An episode as the thesis's Figures 28-34 draw it: the workspace circle, the target, the
    robot's path with its heading at every step, the start and the end marked; a mission's
    flight also its keep-out zones and its waypoints in order, each with its tolerance."""
    cx, cy, radius = circle
    size = 320
    scale = (size - 20) / (2 * radius)

    def px(x: float, y: float) -> tuple[float, float]:
        return 10 + (x - (cx - radius)) * scale, 10 + ((cy + radius) - y) * scale

    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {size} {size + 20}" role="img" '
        f'aria-label="{escape(title)}" class="figure trajectory">',
        f'<circle cx="{size / 2}" cy="{size / 2}" r="{radius * scale:.1f}" class="frame"/>',
    ]
    if mission is not None:
        parts.extend(_mission_marks(mission, px, scale))
    tx, ty = px(*target)
    if proximity and mission is None:
        parts.append(f'<circle cx="{tx:.1f}" cy="{ty:.1f}" r="{proximity * scale:.1f}" class="reach"/>')
    parts.append(f'<rect x="{tx - 4:.1f}" y="{ty - 4:.1f}" width="8" height="8" class="target"/>')
    points = [px(x, y) for x, y, _ in poses]
    if points:
        path = " ".join(f"{x:.1f},{y:.1f}" for x, y in points)
        parts.append(f'<polyline fill="none" stroke="{PALETTE[0]}" stroke-width="1.5" points="{path}"/>')
        for (x, y), (_, _, a) in zip(points, poses, strict=True):
            # the heading: a forward move from heading a goes along (-sin a, cos a)
            hx, hy = -math.sin(math.radians(a)) * 9, -math.cos(math.radians(a)) * 9
            parts.append(
                f'<line x1="{x:.1f}" y1="{y:.1f}" x2="{x + hx:.1f}" y2="{y + hy:.1f}" class="heading"/>'
            )
        sx, sy = points[0]
        ex, ey = points[-1]
        parts.append(f'<circle cx="{sx:.1f}" cy="{sy:.1f}" r="4" class="start"/>')
        parts.append(f'<circle cx="{ex:.1f}" cy="{ey:.1f}" r="3" class="end"/>')
    parts.append(f'<text x="{size / 2}" y="{size + 14}" text-anchor="middle">{escape(title)}</text>')
    parts.append("</svg>")
    return "".join(parts)


def _mission_marks(mission: dict, px, scale: float) -> list[str]:
    """A mission's zones and numbered waypoints (its JSON as a run's config keeps it)."""
    marks = []
    for zone in mission.get("zones", []):
        if "circle" in zone:
            x, y, r = zone["circle"]
            cx, cy = px(x, y)
            marks.append(f'<circle cx="{cx:.1f}" cy="{cy:.1f}" r="{r * scale:.1f}" class="zone"/>')
        else:
            corners = " ".join(f"{a:.1f},{b:.1f}" for a, b in (px(x, y) for x, y in zone["polygon"]))
            marks.append(f'<polygon points="{corners}" class="zone"/>')
    for i, w in enumerate(mission.get("waypoints", [])):
        wx, wy = px(w["x"], w["y"])
        marks.append(f'<circle cx="{wx:.1f}" cy="{wy:.1f}" r="{w["tolerance"] * scale:.1f}" class="reach"/>')
        marks.append(
            f'<text x="{wx:.1f}" y="{wy + 4:.1f}" text-anchor="middle" class="waypoint">{i + 1}</text>'
        )
    return marks


STYLE = """
svg.figure { max-width: 100%; height: auto; font: 11px sans-serif; }
svg.figure .title { font-size: 13px; font-weight: 600; }
svg.figure .frame { fill: none; stroke: #888; }
svg.figure .grid { stroke: #eceff2; }
svg.figure .target { fill: #d04020; }
svg.figure .reach { fill: #d0402018; stroke: #d04020; stroke-dasharray: 3 3; }
svg.figure .heading { stroke: #1c8a45; stroke-width: 1.5; }
svg.figure .start { fill: #fff; stroke: #1f6fd1; stroke-width: 2; }
svg.figure .end { fill: #1f6fd1; }
svg.figure .zone { fill: #c0303030; stroke: #c03030; }
svg.figure .waypoint { font-weight: 700; fill: #d04020; }
svg.trajectory { width: 320px; }
"""
