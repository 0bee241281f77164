"""Scripted flights of the virtual flight peer (``ironbird peer --manoeuvre NAME``).

A manoeuvre gives, as functions of time, the flight condition (airspeed, air density, angle of
attack with gusts) and a normalised command u in [-1, 1] per *group* of surfaces; the peer turns u
into each unit's rod (or servo) position command ``x0 + A u`` with the rig's neutral position x0 and
manoeuvre amplitude A (``rod_position_m``, ``command_amplitude_m``: the rig already checks that
x0 +- A stays inside the endstops), and the flight condition into hinge moments (``aero``).
Fault injections are events (time, actuator, fault input, severity) sent through the link.

Groups are recognised from the unit names (``group_of``); units of no known group ("other") get
a phase-shifted sine so that any rig moves.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from ironbird.errors import InputError, close_match

GROUPS = (
    "aileron",
    "spoiler",
    "flap",
    "winglet",
    "wingtip",
    "elevator",
    "rudder",
    "trim",
    "gear",
    "steering",
    "other",
)


def group_of(name: str) -> str:
    n = name.lower()
    for g, prefixes in (
        ("aileron", ("aileron",)),
        ("spoiler", ("spoiler",)),
        ("flap", ("flap",)),
        ("winglet", ("winglet",)),
        ("wingtip", ("wingtip",)),
        ("elevator", ("elevator",)),
        ("rudder", ("rudder",)),
        ("trim", ("pitch_trim", "trim", "stabiliser", "stabilizer")),
    ):
        if n.startswith(prefixes):
            return g
    if "gear" in n:
        return "gear"
    if "steering" in n:
        return "steering"
    return "other"


def smooth(t: float, t0: float, t1: float) -> float:
    """0 before t0, 1 after t1, raised cosine in between."""
    if t <= t0:
        return 0.0
    if t >= t1:
        return 1.0
    return 0.5 * (1.0 - math.cos(math.pi * (t - t0) / (t1 - t0)))


def bump(t: float, t0: float, t1: float) -> float:
    """1 - cos pulse from t0 to t1 (peak 1 at the middle)."""
    if t <= t0 or t >= t1:
        return 0.0
    return 0.5 * (1.0 - math.cos(2.0 * math.pi * (t - t0) / (t1 - t0)))


@dataclass(frozen=True)
class FaultEvent:
    time_s: float
    actuator: str  # a unit name; "" = the first EMA of the rig
    signal: str  # an ICD input signal (magnet_degradation, efficiency_loss, ...)
    value: float


@dataclass(frozen=True)
class Flight:
    airspeed_m_s: float
    rho_kg_m3: float
    alpha_rad: float  # total angle of attack, gusts included
    gust_alpha_rad: float  # the gust part alone (load alleviation commands)


@dataclass
class Manoeuvre:
    name: str
    description: str
    duration_s: float
    flight: Callable[[float], Flight]
    commands: Callable[[float, Flight], dict]  # group -> u
    faults: tuple[FaultEvent, ...] = ()
    other_amplitude: float = 0.6
    other_frequency_hz: float = 0.5

    def group_commands(self, t: float, fl: Flight) -> list[float]:
        d = self.commands(t, fl)
        return [max(-1.0, min(1.0, float(d.get(g, 0.0)))) for g in GROUPS]

    def other(self, t: float, phase: float) -> float:
        env = smooth(t, 0.0, 1.0)
        return self.other_amplitude * env * math.sin(2 * math.pi * self.other_frequency_hz * t + phase)


def _turbulence(t: float) -> float:
    return 0.003 * math.sin(2 * math.pi * 2.3 * t) + 0.002 * math.sin(2 * math.pi * 3.7 * t + 1.0)


# ---- demo: the 20 s flight of `ironbird demo` -----------------------------------------------------------
def _demo_flight(t: float) -> Flight:
    v = 115.0 - 35.0 * smooth(t, 9.0, 15.0)
    gust = 0.03 * bump(t, 11.5, 12.3) + 0.025 * bump(t, 13.4, 14.0)
    alpha = 0.04 + 0.04 * smooth(t, 9.0, 15.0) + gust + _turbulence(t)
    return Flight(v, 1.0, alpha, gust)


def _demo_commands(t: float, fl: Flight) -> dict:
    ail = (
        0.7 * (smooth(t, 1.5, 2.0) - smooth(t, 2.5, 3.0))
        - 0.7 * (smooth(t, 3.0, 3.5) - smooth(t, 4.0, 4.5))
        + 0.35 * (smooth(t, 6.0, 6.8) - smooth(t, 9.0, 9.8))
        + 0.4 * smooth(t, 15.5, 16.5) * math.sin(2 * math.pi * 0.8 * (t - 15.5))
    )
    spoiler = 0.8 * max(0.0, -ail) + 0.5 * (smooth(t, 9.0, 10.0) - smooth(t, 12.0, 13.0))
    return {
        "aileron": ail,
        "spoiler": spoiler,
        "flap": smooth(t, 10.0, 14.0),
        "winglet": 0.1 * smooth(t, 0.5, 2.0) - 8.0 * fl.gust_alpha_rad,
        "wingtip": 0.5 * (smooth(t, 3.0, 6.0) - smooth(t, 12.0, 15.0)) - 5.0 * fl.gust_alpha_rad,
        "elevator": 0.5 * (smooth(t, 5.0, 5.5) - 2 * smooth(t, 5.5, 6.5) + smooth(t, 6.5, 7.0))
        + 0.4 * (smooth(t, 16.0, 17.0) - smooth(t, 18.0, 19.0)),
        "rudder": 0.3 * (smooth(t, 6.0, 6.8) - smooth(t, 9.0, 9.8)),
        "trim": 0.6 * smooth(t, 9.0, 16.0),
        "gear": smooth(t, 14.0, 18.0),
        "steering": 0.0,
    }


def _cruise(t: float) -> Flight:
    return Flight(115.0, 1.0, 0.04 + _turbulence(t), 0.0)


def _roll_commands(t: float, fl: Flight) -> dict:
    ail = 0.0
    for t0, sign in ((1.0, 1.0), (4.0, -1.0), (7.0, 1.0)):
        ail += (
            sign
            * 0.8
            * (smooth(t, t0, t0 + 0.4) - 2 * smooth(t, t0 + 0.8, t0 + 1.2) + smooth(t, t0 + 1.6, t0 + 2.0))
        )
    return {
        "aileron": ail,
        "spoiler": 0.9 * max(0.0, -ail),
        "rudder": 0.25 * ail,
        "winglet": 0.1,
        "wingtip": 0.0,
    }


def _approach_flight(t: float) -> Flight:
    v = 110.0 - 40.0 * smooth(t, 1.0, 12.0)
    return Flight(v, 1.1, 0.04 + 0.06 * smooth(t, 1.0, 12.0) + _turbulence(t), 0.0)


def _approach_commands(t: float, fl: Flight) -> dict:
    return {
        "flap": 0.5 * smooth(t, 2.0, 5.0) + 0.5 * smooth(t, 8.0, 11.0),
        "spoiler": 0.6 * (smooth(t, 1.0, 2.0) - smooth(t, 6.0, 7.0)),
        "gear": smooth(t, 6.0, 10.0),
        "trim": 0.8 * smooth(t, 1.0, 14.0),
        "elevator": 0.3 * smooth(t, 12.0, 15.0),
        "aileron": 0.25 * math.sin(2 * math.pi * 0.4 * t) * smooth(t, 0.0, 1.0),
    }


def _gust_flight(t: float) -> Flight:
    gust = sum(
        a * bump(t, t0, t0 + d)
        for t0, d, a in (
            (1.5, 0.6, 0.03),
            (3.5, 1.0, -0.025),
            (5.5, 0.5, 0.035),
            (7.5, 1.5, 0.03),
            (9.8, 0.8, -0.03),
        )
    )
    return Flight(120.0, 0.95, 0.04 + gust + _turbulence(t), gust)


def _gust_commands(t: float, fl: Flight) -> dict:
    g = fl.gust_alpha_rad
    return {
        "winglet": -10.0 * g,
        "wingtip": -8.0 * g,
        "aileron": -6.0 * g,
        "spoiler": max(0.0, 12.0 * g),
        "elevator": -4.0 * g,
    }


def _sweep_flight(t: float) -> Flight:
    return Flight(100.0, 1.0, 0.04 + _turbulence(t), 0.0)


def _sweep_commands(t: float, fl: Flight) -> dict:
    # linear chirp 0.2 -> 3 Hz over the run, every group, amplitude 0.6
    f0, f1, dur = 0.2, 3.0, 20.0
    ph = 2 * math.pi * (f0 * t + 0.5 * (f1 - f0) / dur * t * t)
    u = 0.6 * smooth(t, 0.0, 1.0) * math.sin(ph)
    return {g: (abs(u) if g in ("spoiler", "gear", "flap") else u) for g in GROUPS if g != "other"}


def _hold_commands(t: float, fl: Flight) -> dict:
    return {}


MANOEUVRES: dict[str, Manoeuvre] = {
    m.name: m
    for m in (
        Manoeuvre(
            "demo",
            "20 s: roll doublet, coordinated turn, pitch doublet, wingtip morphing, "
            "deceleration with speed brakes, flap and gear extension, two gusts with load "
            "alleviation; magnet degradation (EMDMD, 50 %) on aileron_inboard at 10 s",
            20.0,
            _demo_flight,
            _demo_commands,
            (FaultEvent(10.0, "aileron_inboard", "magnet_degradation", 0.5),),
        ),
        Manoeuvre(
            "roll",
            "10 s cruise with three aileron doublets, spoiler roll assist and rudder coordination",
            10.0,
            _cruise,
            _roll_commands,
        ),
        Manoeuvre(
            "approach",
            "16 s deceleration 110 -> 70 m/s: speed brakes, flaps in two steps, gear down, trim",
            16.0,
            _approach_flight,
            _approach_commands,
        ),
        Manoeuvre(
            "gust",
            "12 s through five 1-cos gusts with load alleviation (winglet tabs, wingtip, ailerons, spoilers)",
            12.0,
            _gust_flight,
            _gust_commands,
        ),
        Manoeuvre(
            "sweep",
            "20 s chirp 0.2 -> 3 Hz on every surface",
            20.0,
            _sweep_flight,
            _sweep_commands,
            other_amplitude=0.6,
            other_frequency_hz=0.8,
        ),
        Manoeuvre(
            "hold",
            "every surface at its neutral position, cruise loads",
            10.0,
            _cruise,
            _hold_commands,
            other_amplitude=0.0,
        ),
    )
}


def get_manoeuvre(name: str) -> Manoeuvre:
    if name not in MANOEUVRES:
        raise InputError(
            "--manoeuvre",
            "manoeuvre",
            "unknown manoeuvre",
            value=name,
            allowed=", ".join(MANOEUVRES),
            suggestion=close_match(name, MANOEUVRES),
        )
    return MANOEUVRES[name]


def parse_fault(text: str) -> FaultEvent:
    """``T:ACTUATOR.SIGNAL=VALUE`` (e.g. ``8.5:flap_inboard_fwd.efficiency_loss=0.3``)."""
    allowed = "TIME:ACTUATOR.SIGNAL=VALUE, e.g. 8.5:flap_inboard_fwd.efficiency_loss=0.3"
    try:
        t, rest = text.split(":", 1)
        target, value = rest.split("=", 1)
        act, sig = target.rsplit(".", 1)
        ev = FaultEvent(float(t), act.strip(), sig.strip(), float(value))
    except ValueError:
        raise InputError("--fault", "fault", "cannot parse", value=text, allowed=allowed) from None
    if not (math.isfinite(ev.time_s) and ev.time_s >= 0 and math.isfinite(ev.value)):
        raise InputError(
            "--fault", "fault", "time must be >= 0 s and the value finite", value=text, allowed=allowed
        )
    return ev


def describe() -> str:
    return "\n".join(f"{m.name:9s} {m.duration_s:5.1f} s  {m.description}" for m in MANOEUVRES.values())


__all__ = [
    "GROUPS",
    "MANOEUVRES",
    "FaultEvent",
    "Flight",
    "Manoeuvre",
    "bump",
    "describe",
    "get_manoeuvre",
    "group_of",
    "parse_fault",
    "smooth",
]
