"""The photothermal model of a bending strip and its fit with honest intervals
(docs/bending.md, "The model").

While lit, the strip's free bend ``b`` grows at ``rise_rate_deg_s`` and slows as it nears its
saturation angle: ``db/dt = rise_rate (1 - b / saturation_deg)`` (first-order heating: the bend
at full heat is the saturation angle, the heating time constant ``saturation / rise_rate``). In
the dark it relaxes, ``db/dt = -(relax_rate_deg_s + b / tau_cool_s)`` until it is straight
again: a steady part (the thesis reports its strip relaxing at a nearly constant 8 deg/s) and a
first-order cooling part, either of which the curve may show, and where the curve asks for it
(:func:`_parts`) a slow share of the bend at the light-off that relaxes on a time of its
own (a fast fall and a slow tail, docs/bending.md). Touching the substrate holds the strip at
``contact_deg``: the angle is ``baseline + direction * min(b, contact)``, so the strip stays on
the substrate while it heats and, after the light goes off, until it has cooled enough to leave
it; the time it leaves is what fixes the light-off.

Every parameter is in degrees or seconds, and each is determined by a curve of the kind the
thesis shows, or reported as not determined: a rise that reaches the substrate while still
straight says nothing of where it would have saturated, and a straight relaxation nothing of a
cooling time (the fit works with ``1 / saturation`` and ``1 / tau_cool``, which may be 0: the
straight limits, so the optimum never runs off to infinity). The baseline starts from the median
of the frames before the light; it is fitted with the rest (the strip's return to it informs it
too), and a fit that moves it away from those frames is named in the warnings.

Intervals are profile-likelihood intervals (Gaussian frame noise of unknown size): each
parameter's 95 % interval holds every value whose best fit, the other parameters free, has
``n ln(RSS / RSS_min) <= 3.84``. A parameter whose interval reaches the edge of what is physical
(a saturation beyond any bend, a light-off at the light-on) is not determined.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from lcn_core.confidence import LIKELIHOOD_RATIO_95
from lcn_core.errors import ConfigError

MIN_FRAMES = 12
# the solver's first pass steps its finite differences this far (relative to each parameter, at
# least 1 in its units): the contact kinks the residuals where a frame goes onto or off the
# substrate, and at scipy's default step (1.5e-8) the slope of one side of a kink stalls the
# solver with a descent still open (docs/bending.md, "Solving across the kinks")
SPANNING_STEP = 1e-5
PRE_LIGHT_FRAMES = 3  # the baseline's median needs at least these
SNAP_RATE_MAX = 1e4  # deg/s: the snap's added rate, at most (a bound for the solver, not physics)
SLOW_SHARE_MAX = 0.95  # the slow part's share of the bend, at most (the fast part stays a part)
# the relaxation's times, fitted as their inverses: what each is reported as, and why it may not be
RELAXATION_TIMES = {
    "inverse_tau_cool": (
        "tau_cool_s",
        "the relaxation is straight (a steady rate), so the curve shows no first-order cooling",
    ),
    "inverse_tau_slow": (
        "tau_slow_s",
        "the slow share of the relaxation has not visibly relaxed by the end of the recording "
        "(film the strip longer)",
    ),
}


@dataclass(frozen=True)
class StripModel:
    baseline_deg: float = 0.0
    rise_rate_deg_s: float = 140.0
    saturation_deg: float | None = None  # None: no slowing seen (the straight-rise limit)
    relax_rate_deg_s: float = 0.0  # the steady part of the relaxation
    tau_cool_s: float | None = 8.0  # None: no first-order part (a straight relaxation)
    contact_deg: float | None = None  # the bend where the strip meets the substrate (None: free)
    direction: float = 1.0  # +1: the angle grows as the strip bends; -1: it falls
    slow_share: float = 0.0  # the share of the bend at the light-off that relaxes on the slow time
    tau_slow_s: float | None = None  # the slow time (None with a share: a set that never relaxes)
    # the snap onto the substrate: while lit, once the free bend is within snap_gap_deg of the
    # contact angle, the substrate pulls the strip in at snap_rate_deg_s more (0: no snap)
    snap_gap_deg: float = 0.0
    snap_rate_deg_s: float = 0.0

    @property
    def tau_heat_s(self) -> float | None:
        """The heating time constant, saturation / rise rate (None where saturation is not seen)."""
        return None if self.saturation_deg is None else self.saturation_deg / self.rise_rate_deg_s

    def free_bend(self, time_s: np.ndarray, schedule: Sequence[tuple[float, float]]) -> np.ndarray:
        """The bend without the substrate, exactly (each light period solved in closed form)."""
        time_s = np.asarray(time_s, float)
        out = np.zeros_like(time_s)
        inverse = 0.0 if self.saturation_deg is None else 1.0 / self.saturation_deg
        cooling = 0.0 if self.tau_cool_s is None else 1.0 / self.tau_cool_s
        slow_cooling = 0.0 if self.tau_slow_s is None else 1.0 / self.tau_slow_s
        relax = (self.relax_rate_deg_s, cooling)

        def dark(fast: float, slow: float, dt: np.ndarray) -> np.ndarray:
            bend = _dark(fast, dt, *relax)
            return bend if slow == 0.0 else bend + slow * np.exp(-slow_cooling * dt)

        def lit(start: float, dt: np.ndarray) -> np.ndarray:
            if self.contact_deg is None or self.snap_gap_deg <= 0.0 or self.snap_rate_deg_s <= 0.0:
                return _lit(start, dt, self.rise_rate_deg_s, inverse)
            snap = (self.contact_deg, self.snap_gap_deg, self.snap_rate_deg_s)
            return _lit_snapping(start, dt, self.rise_rate_deg_s, inverse, *snap)

        fast, slow, since = 0.0, 0.0, -math.inf  # the bend's two shares in the dark
        for on, off in sorted(schedule):
            span = (time_s >= since) & (time_s < on)
            out[span] = dark(fast, slow, time_s[span] - since)
            bend = float(dark(fast, slow, np.array([on - since]))[0])
            period = (time_s >= on) & (time_s < off)
            out[period] = lit(bend, time_s[period] - on)
            bend = float(lit(bend, np.array([off - on]))[0])
            fast, slow, since = (1.0 - self.slow_share) * bend, self.slow_share * bend, off
        after = time_s >= since
        out[after] = dark(fast, slow, time_s[after] - since)
        return out

    def angle(self, time_s: np.ndarray, schedule: Sequence[tuple[float, float]]) -> np.ndarray:
        bend = self.free_bend(time_s, schedule)
        if self.contact_deg is not None:
            bend = np.minimum(bend, self.contact_deg)
        return self.baseline_deg + self.direction * bend


def _dark(start: float, dt: np.ndarray, rate: float, cooling: float) -> np.ndarray:
    """The free bend ``dt`` into the dark from ``start``: ``db/dt = -(rate + cooling b)`` until 0."""
    if start == 0.0:
        return np.zeros_like(dt)
    if cooling == 0.0:
        return np.maximum(start - rate * dt, 0.0)
    steady = rate / cooling
    return np.maximum((start + steady) * np.exp(-cooling * dt) - steady, 0.0)


def _lit(start: float, dt: np.ndarray, rate: float, inverse: float) -> np.ndarray:
    """The free bend ``dt`` after the light came on at bend ``start``."""
    if inverse == 0.0:
        return start + rate * dt
    return start * np.exp(-rate * inverse * dt) - np.expm1(-rate * inverse * dt) / inverse


def _lit_reaches(start: float, target: float, rate: float, inverse: float) -> float:
    """How long the lit bend takes from ``start`` to ``target`` (inf: it saturates first)."""
    if start >= target:
        return 0.0
    if inverse == 0.0:
        return (target - start) / rate
    if target * inverse >= 1.0:
        return math.inf
    return math.log((1.0 - start * inverse) / (1.0 - target * inverse)) / (rate * inverse)


def _lit_snapping(
    start: float, dt: np.ndarray, rate: float, inverse: float, contact: float, gap: float, snap: float
) -> np.ndarray:
    """The lit bend with the snap: from ``contact - gap`` to ``contact`` the substrate adds
    ``snap`` to the rate, ``db/dt = rate (1 - b inverse) + snap``, itself first-order with the
    rate ``rate + snap`` and the inverse saturation ``rate inverse / (rate + snap)``; past the
    contact the heating goes on as before (the strip pressed on the substrate)."""
    out = _lit(start, dt, rate, inverse)
    reached = _lit_reaches(start, contact - gap, rate, inverse)
    if start >= contact or not math.isfinite(reached):
        return out
    entered = max(start, contact - gap)
    pulled_rate, pulled_inverse = rate + snap, rate * inverse / (rate + snap)
    touched = reached + _lit_reaches(entered, contact, pulled_rate, pulled_inverse)
    pulled = (dt >= reached) & (dt < touched)
    out[pulled] = _lit(entered, dt[pulled] - reached, pulled_rate, pulled_inverse)
    pressed = dt >= touched
    out[pressed] = _lit(contact, dt[pressed] - touched, rate, inverse)
    return out


@dataclass(frozen=True)
class ParameterInterval:
    value: float | None
    ci95: tuple[float | None, float | None]  # None: open on that side (the data set no bound)
    determined: bool

    def to_dict(self) -> dict:
        return {"value": self.value, "ci95": list(self.ci95), "determined": self.determined}


@dataclass(frozen=True)
class ModelFit:
    model: StripModel
    parameters: dict[str, ParameterInterval]
    rms_deg: float
    noise_deg: float  # the frames' scatter before the light (what the residuals should come down to)
    schedule: tuple[tuple[float, float], ...]
    warnings: list[str] = field(default_factory=list)
    relaxation: dict = field(default_factory=dict)  # the time scales chosen, and the evidence
    snap: dict = field(default_factory=dict)  # whether the snap onto the substrate was taken, and why

    @property
    def light_off_s(self) -> float:
        return self.schedule[-1][1]

    def to_dict(self) -> dict:
        return {
            "parameters": asdict(self.model),
            "intervals": {name: p.to_dict() for name, p in self.parameters.items()},
            "rms_deg": self.rms_deg,
            "noise_deg": self.noise_deg,
            "schedule": [list(p) for p in self.schedule],
            "light_off_s": self.light_off_s,
            "warnings": self.warnings,
            "relaxation": self.relaxation,
            "snap": self.snap,
        }


# -- the fit ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Problem:
    """What is fitted: the vector's names, its bounds, and how it becomes a model."""

    t: np.ndarray
    angle: np.ndarray
    direction: float
    light_on_s: float
    light_off_s: float | None  # None: fitted
    names: tuple[str, ...]  # with contact_deg where the strip touches the substrate
    lower: np.ndarray
    upper: np.ndarray

    def model(self, v: np.ndarray) -> tuple[StripModel, tuple[tuple[float, float], ...]]:
        values = dict(zip(self.names, (float(x) for x in v), strict=True))
        model = StripModel(
            baseline_deg=values["baseline_deg"],
            rise_rate_deg_s=values["rise_rate_deg_s"],
            saturation_deg=_inverted(values["inverse_saturation"]),
            relax_rate_deg_s=values["relax_rate_deg_s"],
            tau_cool_s=_inverted(values["inverse_tau_cool"]),
            contact_deg=values.get("contact_deg"),
            direction=self.direction,
            slow_share=values.get("slow_share", 0.0),
            tau_slow_s=_inverted(values.get("inverse_tau_slow", 0.0)),
            snap_gap_deg=values.get("snap_gap_deg", 0.0),
            snap_rate_deg_s=values.get("snap_rate_deg_s", 0.0),
        )
        off = values.get("light_off_s", self.light_off_s)
        return model, ((self.light_on_s, off),)

    def residuals(self, v: np.ndarray) -> np.ndarray:
        model, schedule = self.model(v)
        return model.angle(self.t, schedule) - self.angle

    def with_slow_part(self) -> _Problem:
        """The same curve with a second, slower relaxation: a share of the bend at the light-off
        and its own time."""
        return replace(
            self,
            names=(*self.names, "slow_share", "inverse_tau_slow"),
            lower=np.append(self.lower, [0.0, 0.0]),
            upper=np.append(self.upper, [SLOW_SHARE_MAX, self.upper[self.names.index("inverse_tau_cool")]]),
        )

    def with_snap(self) -> _Problem:
        """The same curve with the snap onto the substrate: the gap it starts at, the rate it adds."""
        contact_upper = self.upper[self.names.index("contact_deg")]
        return replace(
            self,
            names=(*self.names, "snap_gap_deg", "snap_rate_deg_s"),
            lower=np.append(self.lower, [0.0, 0.0]),
            upper=np.append(self.upper, [contact_upper, SNAP_RATE_MAX]),
        )

    def best_of(self, starts: Sequence[np.ndarray]) -> tuple[np.ndarray, float]:
        best, rss = None, math.inf
        for start in starts:
            v, r = _solve(self, start)
            if r < rss:
                best, rss = v, r
        assert best is not None
        return best, rss


def _solve(problem: _Problem, start: np.ndarray, fixed: dict[int, float] | None = None):
    """Least squares over the free entries (``fixed``: index -> value held); (vector, RSS)."""
    from scipy import optimize  # imported by the fit, not by the dashboard that draws a curve

    fixed = fixed or {}
    free = [i for i in range(len(start)) if i not in fixed]

    def full(x: np.ndarray) -> np.ndarray:
        v = np.array(start, float)
        v[free] = x
        for i, value in fixed.items():
            v[i] = value
        return v

    x0 = np.clip(start[free], problem.lower[free], problem.upper[free])
    bounds = (problem.lower[free], problem.upper[free])

    def residuals(x: np.ndarray) -> np.ndarray:
        return problem.residuals(full(x))

    def rss_of(x: np.ndarray) -> float:
        return float(np.sum(residuals(x) ** 2))

    def solved(x: np.ndarray, step: float | None) -> np.ndarray:
        return optimize.least_squares(
            residuals, x, bounds=bounds, x_scale="jac", method="trf", diff_step=step
        ).x

    # across the kinks with the spanning step, then polished at the default one (where the
    # curve is smooth near the optimum it gets closer); the better of the two is kept
    spanned = solved(x0, SPANNING_STEP)
    polished = solved(spanned, None)
    x = polished if rss_of(polished) < rss_of(spanned) else spanned
    return full(x), rss_of(x)


def _profile_interval(
    problem: _Problem, best: np.ndarray, rss: float, index: int
) -> tuple[float | None, float | None]:
    """The 95 % profile-likelihood interval of parameter ``index`` (None where it reaches a bound)."""
    from scipy import optimize

    n = len(problem.t)
    excess_at: dict[float, float] = {}

    def excess(value: float) -> float:
        if value not in excess_at:
            _, profiled = _solve(problem, best, {index: value})
            excess_at[value] = n * math.log(max(profiled, 1e-300) / max(rss, 1e-300)) - LIKELIHOOD_RATIO_95
        return excess_at[value]

    centre, low_bound, high_bound = best[index], problem.lower[index], problem.upper[index]
    ends: list[float | None] = []
    for bound in (low_bound, high_bound):
        step = max(abs(centre) * 0.02, (high_bound - low_bound) * 1e-4, 1e-9)
        inner, outer = centre, centre
        found = None
        for _ in range(40):
            outer = centre + math.copysign(step, bound - centre)
            if (bound - outer) * (bound - centre) <= 0:  # past the bound
                outer = bound
            if excess(outer) > 0:
                found = optimize.brentq(
                    excess, min(inner, outer), max(inner, outer), xtol=1e-6 * (abs(centre) + 1)
                )
                break
            if outer == bound:
                break
            inner, step = outer, step * 2.0
        ends.append(found)
    return ends[0], ends[1]


def _inverted(value: float) -> float | None:
    return None if value <= 0.0 else 1.0 / value


def _from_inverse(low: float | None, high: float | None) -> tuple[tuple[float | None, float | None], bool]:
    """An interval of ``1 / x`` as x's (an open end: None), and whether x is determined: only
    when ``1 / x`` is bounded away from 0, the straight limit."""
    determined = low is not None and high is not None and low > 0.0
    at_least = None if high is None else 1.0 / high
    at_most = 1.0 / low if determined else None
    return (at_least, at_most), determined


def _guesses(
    problem: _Problem, baseline: float, plateau: float, off_guess: float, rate_guess: float
) -> list[np.ndarray]:
    """Starting points: the plateau's end, and earlier light-offs (the substrate hides it)."""
    base = {
        "baseline_deg": baseline,
        "rise_rate_deg_s": rate_guess,
        "inverse_saturation": 0.3 / max(plateau, 1.0),
        "relax_rate_deg_s": 0.0,
        "contact_deg": plateau,
    }
    starts = []
    offs = (
        [off_guess]
        if problem.light_off_s is not None
        else [problem.light_on_s + f * (off_guess - problem.light_on_s) for f in (1.0, 0.85, 0.7, 0.5)]
    )
    for off in offs:
        for tau, steady in ((3.0, 0.0), (10.0, 0.0), (30.0, 0.0), (math.inf, 0.3 * plateau / 10.0)):
            values = {**base, "light_off_s": off, "inverse_tau_cool": 1.0 / tau, "relax_rate_deg_s": steady}
            starts.append(np.array([values[name] for name in problem.names]))
    return starts


def fit_model(
    time_s: np.ndarray,
    angle_deg: np.ndarray,
    light_on_s: float,
    light_off_s: float | None = None,
    contact: bool = False,
    plateau_end_s: float | None = None,
    time_scales: int | None = None,
    snap: bool | None = None,
) -> ModelFit:
    """The model fitted to one actuation: the light came on at ``light_on_s``; ``light_off_s``
    given, or fitted (``plateau_end_s``, where the curve leaves its peak, bounds it). ``contact``:
    the strip touches the substrate (a plateau). ``time_scales``: the relaxation's, 1 or 2, or
    None to let the curve choose (:func:`_parts`). ``snap``: whether the substrate pulls the
    strip in over its last degrees (with contact), or None to let the curve choose."""
    t, a = np.asarray(time_s, float), np.asarray(angle_deg, float)
    if len(t) < MIN_FRAMES:
        raise ConfigError("series", f"needs at least {MIN_FRAMES} frames with the strip found; has {len(t)}")
    before = t < light_on_s
    few_before = before.sum() < PRE_LIGHT_FRAMES
    if few_before:  # the first frames stand in for them; the fit's baseline rests on the rest
        before = np.arange(len(t)) < PRE_LIGHT_FRAMES
    baseline = float(np.median(a[before]))
    noise = float(1.4826 * np.median(np.abs(a[before] - baseline))) or float(np.std(a[before]))
    departure = a - baseline
    direction = 1.0 if departure[np.argmax(np.abs(departure))] >= 0 else -1.0
    bend = direction * departure
    plateau = float(np.percentile(bend, 98))
    end = float(t[-1])
    off_guess = plateau_end_s if plateau_end_s is not None else (light_off_s or float(t[np.argmax(bend)]))
    rising = (t > light_on_s) & (bend > 0.1 * plateau) & (bend < 0.6 * plateau) & (t < off_guess)
    rate_guess = float(np.median(bend[rising] / (t[rising] - light_on_s))) if rising.sum() >= 2 else plateau
    names = ["baseline_deg", "rise_rate_deg_s", "inverse_saturation", "relax_rate_deg_s", "inverse_tau_cool"]
    span = float(np.ptp(a)) + 1.0
    lower = [baseline - span, 1e-6, 0.0, 0.0, 0.0]
    upper = [baseline + span, 1e6, 10.0 / max(plateau, 1e-6), 1e6, 1e3]
    if contact:
        names.append("contact_deg")
        lower.append(0.0)
        upper.append(10.0 * plateau + 1.0)
    if light_off_s is None:
        names.append("light_off_s")
        lower.append(light_on_s)
        upper.append(max(plateau_end_s or end, light_on_s + 1e-6))
    problem = _Problem(
        t,
        a,
        direction,
        float(light_on_s),
        light_off_s,
        tuple(names),
        np.array(lower),
        np.array(upper),
    )
    best, rss = problem.best_of(_guesses(problem, baseline, plateau, off_guess, max(rate_guess, 1e-3)))
    problem, best, rss, relaxation, snapped = _parts(problem, best, rss, time_scales, snap)
    names = list(problem.names)
    model, schedule = problem.model(best)
    intervals: dict[str, ParameterInterval] = {}
    warnings = []
    for index, name in enumerate(names):
        low, high = _profile_interval(problem, best, rss, index)
        if name == "inverse_saturation":  # reported as the saturation angle and the heating time
            (at_least, at_most), determined = _from_inverse(low, high)
            intervals["saturation_deg"] = ParameterInterval(
                model.saturation_deg if determined else None, (at_least, at_most), determined
            )
            # saturation / rise rate, from the two intervals' ends: wider than a profile, never narrower
            rate_low, rate_high = intervals["rise_rate_deg_s"].ci95
            fast = None if at_least is None or rate_high is None else at_least / rate_high
            slow = None if at_most is None or not rate_low else at_most / rate_low
            intervals["tau_heat_s"] = ParameterInterval(
                model.tau_heat_s if determined else None, (fast, slow), determined and slow is not None
            )
            if not determined:
                warnings.append(
                    "saturation_deg: not determined: the bend reached "
                    + ("the substrate" if contact else "its peak")
                    + " before it slowed down, so the curve does not say where it would saturate"
                    + ("" if at_least is None else f" (at least {at_least:.0f} degrees)")
                    + "; nor, then, tau_heat_s"
                )
        elif name in RELAXATION_TIMES:  # fitted as 1 / time, reported as the time
            reported, why = RELAXATION_TIMES[name]
            ends, determined = _from_inverse(low, high)
            intervals[reported] = ParameterInterval(
                getattr(model, reported) if determined else None, ends, determined
            )
            if not determined:
                at_least = "" if ends[0] is None else f" (at least {ends[0]:.0f} s)"
                warnings.append(f"{reported}: not determined: {why}{at_least}")
        elif name == "relax_rate_deg_s":  # 0 is a value it may take, not an edge
            intervals[name] = ParameterInterval(model.relax_rate_deg_s, (low or 0.0, high), high is not None)
        else:
            determined = low is not None and high is not None
            intervals[name] = ParameterInterval(
                float(best[index]) if determined else None, (low, high), determined
            )
            if not determined:
                warnings.append(
                    f"{name}: not determined by this curve (its interval reaches what is possible)"
                )
    pre_light = abs(model.baseline_deg - baseline)
    if few_before:
        warnings.append(
            f"baseline_deg: fewer than {PRE_LIGHT_FRAMES} frames before the light; the baseline is the "
            "fit's alone (film a second of the strip at rest first)"
        )
    elif pre_light > 3.0 * 1.2533 * noise / math.sqrt(before.sum()) + 0.5:
        warnings.append(
            f"baseline_deg: the fit puts the baseline {pre_light:.1f} degrees from the frames before the "
            "light: the model does not explain the whole curve"
        )
    # a time or a saturation its interval leaves open is reported as the limit it reaches (the
    # straight rise, the straight relaxation, a set that does not relax), refitted there: the
    # model then holds no raw optimum of a parameter the curve does not give
    limits = {
        names.index(inverse): 0.0
        for inverse, reported in (
            ("inverse_saturation", "saturation_deg"),
            *((inverse, reported) for inverse, (reported, _) in RELAXATION_TIMES.items()),
        )
        if inverse in names and not intervals[reported].determined
    }
    if limits:
        best, rss = _solve(problem, best, limits)
        model, schedule = problem.model(best)
        # each value reported is the refitted model's own, not the free optimum's
        intervals = {
            name: p if p.value is None else replace(p, value=_reported(model, schedule, name))
            for name, p in intervals.items()
        }
    rms = math.sqrt(rss / len(t))
    return ModelFit(model, intervals, rms, noise, schedule, warnings, relaxation, snapped)


def _reported(model: StripModel, schedule: tuple[tuple[float, float], ...], name: str) -> float:
    """The value of the reported parameter ``name`` in a fitted model and its light schedule."""
    value = schedule[-1][1] if name == "light_off_s" else getattr(model, name)
    return float(value)


def _parts(problem: _Problem, best: np.ndarray, rss: float, time_scales: int | None, snap: bool | None):
    """Which optional parts the curve asks for: a second, slower relaxation (docs/bending.md, "A
    second relaxation time") and, with contact, the snap onto the substrate ("The snap onto the
    substrate"). The four fits are made and the one with the least Bayesian information criterion
    kept: each part's two parameters must buy ``n ln(RSS / RSS_with) > 2 ln n`` (a curve without
    the part passes that about once in n fits, as chi-square(2) exceeds 2 ln n), so a strip that
    lacks a part keeps the model, and the intervals, it had. The parts are chosen together: the
    one-time fit of a strip with a slow tail misses at its peak, where a snap seemed to help.
    ``time_scales`` (1 or 2) and ``snap`` impose a choice; the evidence for each part, beside the
    other's choice, is in the fit."""
    if time_scales not in (None, 1, 2):
        raise ConfigError("time_scales", f"must be 1, 2 or None (chosen by the curve); got {time_scales}")
    if snap not in (None, True, False):
        raise ConfigError("snap", f"must be true, false or None (chosen by the curve); got {snap}")
    contact = "contact_deg" in problem.names
    if snap and not contact:
        raise ConfigError("snap", "needs contact: the snap is onto the substrate")
    cooling = best[problem.names.index("inverse_tau_cool")]
    slow_starts = [
        (share, ratio * cooling if cooling > 0 else 1.0 / slow_s)
        for share in (0.2, 0.5)
        for ratio, slow_s in ((0.3, 30.0), (0.1, 100.0))
    ]
    fits: dict[tuple[int, bool], tuple[_Problem, np.ndarray, float]] = {(1, False): (problem, best, rss)}
    slower = problem.with_slow_part()
    fits[2, False] = (slower, *slower.best_of([np.append(best, part) for part in slow_starts]))
    if contact:
        contact_deg = best[problem.names.index("contact_deg")]
        rate = best[problem.names.index("rise_rate_deg_s")]
        snap_starts = [(gap * contact_deg, added * rate) for gap in (0.15, 0.35) for added in (0.7, 2.0)]
        snapping = problem.with_snap()
        fits[1, True] = (snapping, *snapping.best_of([np.append(best, part) for part in snap_starts]))
        both = slower.with_snap()
        slow_best, snap_best = fits[2, False][1], fits[1, True][1]
        fits[2, True] = (
            both,
            *both.best_of(
                [
                    np.append(slow_best, snap_best[-2:]),
                    np.concatenate([snap_best[:-2], slow_best[-2:], snap_best[-2:]]),
                ]
            ),
        )
    n = len(problem.t)
    threshold = 2.0 * math.log(n)

    def criterion(key: tuple[int, bool]) -> float:
        return n * math.log(max(fits[key][2], 1e-300)) + threshold * ((key[0] - 1) + key[1])

    allowed = [k for k in fits if time_scales in (None, k[0]) and snap in (None, k[1])]
    chosen = min(allowed, key=criterion)

    def evidence(without: tuple[int, bool], with_: tuple[int, bool]) -> float:
        return round(n * math.log(max(fits[without][2], 1e-300) / max(fits[with_][2], 1e-300)), 2)

    scales, snapped = chosen
    relaxation = {
        "time_scales": scales,
        "evidence": evidence((1, snapped), (2, snapped)),
        "threshold": round(threshold, 2),
    }
    snap_choice = (
        {
            "taken": snapped,
            "evidence": evidence((scales, False), (scales, True)),
            "threshold": round(threshold, 2),
        }
        if contact
        else {}
    )
    return *fits[chosen], relaxation, snap_choice
