"""Fidelity levels: the paper's model versions (V1-V14, Table 5's V15-V22) as sets of kernel flags.

A level is data: the flags of ``core.layout.F_*`` it turns on, the states it integrates and, for the
fault levels, the fault inputs it holds on.  Nothing here compiles or runs a kernel.
"""

from __future__ import annotations

from dataclasses import dataclass

from ironbird.core import catalog as C
from ironbird.core import layout as L


@dataclass(frozen=True)
class Level:
    """A fidelity level: the paper's model version it reproduces and the features it enables."""

    name: str
    version: str
    flags: tuple[int, ...]
    states: tuple[str, ...]
    description: str
    fault_inputs: tuple[tuple[str, float], ...] = ()  # inputs held at these values (V15-V22)


_BASE_STATES = ("i_q", "omega_m", "theta_m", "beta_s", "omega_s", "int_spd", "int_iq")
_V7 = _BASE_STATES + ("m_load", "m_load2")
_V8 = _V7 + ("backlash",)
_V9 = _V8 + ("aa_z1", "aa_z2", "sm_z1", "pos_sp", "spd_cmd", "spd_ref", "iq_cmd")
_V11 = _V9 + ("i_d", "int_id")
_V14 = _V11 + ("ia_f", "ib_f", "ic_f", "t_winding", "t_housing", "t_pdu", "rdc_z1", "rdc_z2")
_V14 += ("t_magnet", "t_screw", "visc_ratio")  # the thermal feedback nodes (core.physics.thermal)


def _flags(*on: int) -> tuple[int, ...]:
    return tuple(1 if i in on else 0 for i in range(L.N_FLAGS))


LEVELS = {
    "reference": Level(
        "reference",
        "V1",
        _flags(),
        _BASE_STATES + ("x_s",),
        "Figure 5: DC-equivalent motor, exact 3-bar kinematics (x_s integrated), "
        "constant Karnopp friction, continuous P-I loops",
    ),
    "V2": Level(
        "V2",
        "V2",
        _flags(L.F_POLY),
        _BASE_STATES,
        "V1 with the cubic polynomial lever arm and its integral (eqs. 5-6)",
    ),
    "V7": Level(
        "V7",
        "V7",
        _flags(L.F_POLY, L.F_LOADDEP, L.F_LOADER),
        _V7,
        "V2 + load-dependent Karnopp friction with nested-if stick test (Table 3, Fig. 10)"
        " + iron-bird loading actuator dynamics",
    ),
    "V8": Level(
        "V8",
        "V8",
        _flags(L.F_POLY, L.F_LOADDEP, L.F_LOADER, L.F_STOPS),
        _V8,
        "V7 + rod and surface endstops (Table 4), rod-end backlash, pivot friction, brake",
    ),
    "V9": Level(
        "V9",
        "V9",
        _flags(L.F_POLY, L.F_LOADDEP, L.F_LOADER, L.F_STOPS, L.F_SAMPLED),
        _V9,
        "V8 + sampled position/speed loops, setpoint sampling, quantisation, "
        "anti-aliasing and smoothing filters",
    ),
    "lean": Level(
        "lean",
        "V11",
        _flags(L.F_POLY, L.F_LOADDEP, L.F_LOADER, L.F_STOPS, L.F_SAMPLED, L.F_DQ),
        _V11,
        "V9 + dq PMSM with cogging, inverter voltage-vector limit, dq control (V10-V11)",
    ),
    "full": Level(
        "full",
        "V14",
        _flags(L.F_POLY, L.F_LOADDEP, L.F_LOADER, L.F_STOPS, L.F_SAMPLED, L.F_DQ, L.F_ABC, L.F_ELASTIC),
        _V14,
        "V11 + abc PDU (dead time, device drops), abc current sensing through Clarke/Park,"
        " resolver-to-digital speed dynamics, abc phase outputs with output filter,"
        " thermal network (V12-V14);"
        " elastic endstops and the screw's axial compliance in series with the rod's",
    ),
}
_FULL = LEVELS["full"]
# Table 5, V15-V22: the final model with one fault of core.catalog.FAULTS held at its level's
# value, then all at once (of the faults sharing an input, the first)
for _f in C.FAULTS:
    LEVELS[_f.level] = Level(
        _f.level,
        _f.level,
        _FULL.flags,
        _V14 + _f.states,
        f"full + {_f.code}: {_f.text}",
        ((_f.input, _f.on_value),),
    )
_FIRST = {}  # input -> the first fault it injects (V22 holds that one)
for _f in C.FAULTS:
    _FIRST.setdefault(_f.input, _f)
_SHARED = ", ".join(
    f"{f.input} as {f.code}" for f in _FIRST.values() if sum(g.input == f.input for g in C.FAULTS) > 1
)
LEVELS["V22"] = Level(
    "V22",
    "V22",
    _FULL.flags,
    _V14 + tuple(s for f in _FIRST.values() for s in f.states),
    "full + all faults at once" + (f" ({_SHARED})" if _SHARED else ""),
    tuple((f.input, f.on_value) for f in _FIRST.values()),
)
_ALIASES = {"V1": "reference", "V11": "lean", "V14": "full"}


def get_level(name: str) -> Level:
    """A level by name (reference, V2, V7, V8, V9, lean, full) or paper version (V1, V11, V14)."""
    key = _ALIASES.get(name, name)
    if key not in LEVELS:
        from ironbird.errors import InputError, close_match

        choices = sorted(set(LEVELS) | set(_ALIASES))
        raise InputError(
            "--level",
            "level",
            "unknown fidelity level",
            value=name,
            allowed=", ".join(choices),
            suggestion=close_match(name, choices),
        )
    return LEVELS[key]
