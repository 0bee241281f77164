"""The rig's DC network (core.physics.dc_network, [dc_network] of a rig file): hand calculations of
the network alone (steady states, the RC time constant, the current limit, the chopper), the
coupling to every EMA's inverter, the rig-level energy balance, bit-identity of the two kernels,
the rig-file schema and the link outputs."""

import math
import socket

import numpy as np
import pytest

from ironbird.core import layout as L
from ironbird.core.physics import dc_network as DC
from ironbird.errors import InputError, InputErrors
from ironbird.link import formats as FM
from ironbird.link import icd as I
from ironbird.link.server import LinkServer
from ironbird.rt import parse_rig
from ironbird.rt.dcbus import energy_balance, reversal
from ironbird.rt.rig import DCNetworkSpec, json_schema, load_rig
from ironbird.rt.runtime import supply_row
from ironbird.rt.timebase import VirtualClock
from ironbird.sim.model import Model

DT = 1.0 / 12000.0


def _net(n=1, rf=0.0, **kw):
    spec = DCNetworkSpec(**kw)
    p = spec.parameter_row(DT)
    s, y = np.zeros(DC.N_NS), np.zeros(DC.N_NY)
    rfa = np.full(n, rf)
    vt, ia = np.zeros(n), np.zeros(n)
    DC.network_reset(p, s, y, rfa, vt, ia)
    return p, s, y, rfa, vt, ia


def _run(net, loads, as_current):
    p, s, y, rf, vt, ia = net
    loads = np.ascontiguousarray(np.atleast_2d(loads), dtype=np.float64)
    ov, ot = np.zeros(loads.shape[0]), np.zeros(loads.shape[0])
    DC.network_run(p, s, y, rf, vt, ia, loads, as_current, np.zeros(loads.shape[1]), ov, ot)
    return ov, ot


# ---- the network alone ---------------------------------------------------------------------------
def test_constant_current_steady_state_is_v_s_minus_i_r():
    vs, rs, rf, i = 270.0, 0.05, 0.12, 40.0
    net = _net(rf=rf, source_voltage_v=vs, source_resistance_ohm=rs, bus_capacitance_f=0.002, chopper=False)
    v, vt = _run(net, np.full((3000, 1), i), True)
    assert v[-1] == pytest.approx(vs - i * rs, abs=1e-9)  # 268 V
    assert vt[-1] == pytest.approx(vs - i * (rs + rf), abs=1e-9)  # 263.2 V at the terminals
    s = net[1]
    assert s[DC.NS_E_FEED] == pytest.approx(rf * i * i * 3000 * DT, rel=1e-9)


def test_constant_power_steady_state_solves_the_quadratic():
    vs, rs, rf, p = 270.0, 0.05, 0.1, 8000.0
    net = _net(rf=rf, source_voltage_v=vs, source_resistance_ohm=rs, chopper=False)
    _v, vt = _run(net, np.full((4000, 1), p), False)
    r = rs + rf  # V_t = V_s - R P / V_t
    expected = 0.5 * (vs + math.sqrt(vs * vs - 4.0 * r * p))
    assert vt[-1] == pytest.approx(expected, abs=1e-9)


@pytest.mark.parametrize("c_f", [0.0025, 0.05])  # tau = 1.5 dt and 30 dt
def test_rc_time_constant_after_a_load_step(c_f):
    vs, rs, i = 270.0, 0.05, 50.0
    tau = rs * c_f
    net = _net(source_voltage_v=vs, source_resistance_ohm=rs, bus_capacitance_f=c_f, chopper=False)
    k = np.arange(1, 2001)
    v, _ = _run(net, np.full((k.size, 1), i), True)
    v_inf = vs - i * rs
    # backward Euler, exactly: the deviation shrinks by 1 / (1 + dt / tau) per step
    expected = v_inf + (vs - v_inf) * (1.0 / (1.0 + DT / tau)) ** k
    np.testing.assert_allclose(v, expected, rtol=0, atol=1e-9)
    # and the continuous RC response: 63.2 % of the sag within one step of t = tau
    k63 = int(np.argmax(vs - v >= (1.0 - math.exp(-1.0)) * (vs - v_inf))) + 1
    assert abs(k63 * DT - tau) <= DT
    assert np.all(np.diff(v) <= 0.0)  # monotonic: no overshoot, no sign flip, even for tau < dt


def test_current_limit_turns_the_source_into_a_current_source():
    vs, imax, i, c = 270.0, 100.0, 160.0, 0.01
    net = _net(
        source_voltage_v=vs,
        source_current_limit_a=imax,
        bus_capacitance_f=c,
        chopper=False,
        min_terminal_voltage_v=1.0,
    )
    v, _ = _run(net, np.full((1200, 1), i), True)
    y = net[2]
    assert y[DC.NY_IS] == imax and y[DC.NY_LIMIT] == 1.0
    # once limited, dv/dt = (i_max - i) / C exactly: a straight line of 60 A / 10 mF = 6 V/ms
    d = np.diff(v[200:1000])
    np.testing.assert_allclose(d, (imax - i) / c * DT, rtol=1e-9)
    assert net[1][DC.NS_LIMIT_STEPS] > 1000


def test_regeneration_charges_the_bus_until_the_chopper_holds_it():
    vs, c, i_r = 270.0, 0.002, -30.0  # 30 A fed back into a rectifier that cannot sink
    von, voff, rch = 310.0, 300.0, 4.0
    net = _net(
        source_voltage_v=vs,
        bus_capacitance_f=c,
        chopper_on_v=von,
        chopper_off_v=voff,
        chopper_resistance_ohm=rch,
    )
    v, _ = _run(net, np.full((6000, 1), i_r), True)
    y, s = net[2], net[1]
    assert y[DC.NY_IS] == 0.0 and s[DC.NS_E_SRC] == 0.0  # the source takes nothing back
    # first the capacitor alone: the bus rises at -i_r / C = 15 V/ms
    first = v[: int(np.argmax(v >= vs + 20.0))]
    np.testing.assert_allclose(np.diff(first[5:]), -i_r / c * DT, rtol=2e-3)
    # then the chopper cycles in its band (each step moves the bus by < 2 V here)
    late = v[3000:]
    assert late.min() > voff - 2.0 and late.max() < von + 2.0 and s[DC.NS_CH_STEPS] > 0
    # the chopper takes what comes back, on average
    e_in = -i_r * np.sum(v) * DT  # the regenerated power is i_r * terminal voltage (rf = 0)
    e_cap = 0.5 * c * (v[-1] ** 2 - vs**2)
    assert s[DC.NS_E_CH] + e_cap == pytest.approx(e_in, rel=5e-3)


def test_supply_coefficients_at_the_nominal_voltage_are_the_models():
    m = Model(load_params_ref(), "full")
    kv = supply_row(m.params)
    c = m.coefficients.copy()
    got = np.array(DC.supply_coefficients(float(m.params["supply.voltage_v"]), kv))
    want = c[[L.C_VDC, L.C_INV_VDC, L.C_VMAX, L.C_VERR, L.C_DEVSHARE, L.C_VFW]]
    assert got.tobytes() == want.tobytes()


def load_params_ref():
    from ironbird.params import load_params

    return load_params()


# ---- coupled to the EMAs -----------------------------------------------------------------------------
def _doc(n=3, **net):
    return {
        "rig": {"name": "dc"},
        "dc_network": {"source_voltage_v": 270.0, **net},
        "actuator": [
            {
                "name": f"ema_{i}",
                "rod_position_m": 0.0,
                "command_amplitude_m": 0.006,
                "hinge_moment_amplitude_nm": 150.0,
                "feeder_resistance_ohm": 0.05 * (i + 1),
            }
            for i in range(n)
        ],
    }


@pytest.fixture(scope="module")
def short_reversal():
    rig = parse_rig(_doc(3), "<test>")
    return {k: reversal(rig, 0.15, 0.4, kernel=k) for k in ("lanes", "rows")}


def test_reversal_energy_balance_within_half_a_percent(short_reversal):
    r = short_reversal["lanes"]
    bal = r["energy_balance"]
    assert bal["source_j"] > 100.0 and bal["regenerated_j"] > 5.0 and bal["chopper_j"] >= 0.0
    assert abs(bal["residual_relative"]) < 5e-3
    # the network's own sum of the EMAs' power is their e_dc integral
    assert bal["network_load_j"] == pytest.approx(bal["actuators_dc_j"], rel=1e-9)
    # the rods crossed their 12 mm stroke and are settling on the new command (0.25 s after it)
    np.testing.assert_allclose(r["final_rod_position_m"], r["commanded_final_m"], atol=1e-4)


def test_both_kernels_give_the_same_bits_with_the_network(short_reversal):
    a, b = short_reversal["rows"], short_reversal["lanes"]
    for key in ("bus_voltage_v", "source_current_a", "chopper_power_w", "actuator_power_w"):
        assert a[key].tobytes() == b[key].tobytes(), key
    assert a["energy_balance"] == b["energy_balance"]


def test_holding_steady_state_matches_the_hand_calculation():
    """Every EMA holds against its hinge moment: constant DC currents I_a; the bus sits at
    V_s - R_s sum I_a and each terminal at the bus voltage minus R_f,a I_a."""
    rig = parse_rig(_doc(3, source_resistance_ohm=0.2), "<test>")
    rt = rig.build()
    rt.drive = False
    rt.batch.U[:, L.IN_POSITION_CMD] = 0.003
    rt.batch.U[:, L.IN_HINGE_MOMENT] = 400.0
    rt.load_lanes()
    vs, il = [], []
    for f in range(350):  # 0.6 s to move and settle, then 0.1 s of averaging
        rt.frame(f * rt.dt * 24)
        if f >= 300:
            vs.append(rt.net_rec[:, DC.NY_V].mean())
            il.append(rt.net_rec[:, DC.NY_ILOAD].mean())
    i_a = rt.batch.Y[:, L.Y_IDC]
    assert np.all(i_a > 0.05)  # holding a load costs current
    # means over 0.1 s (the holding currents ripple from step to step and drift slowly): the sag
    # is R_s times the total current, to 0.1 mV of a 0.3 V sag
    v_mean, i_mean = np.mean(vs), np.mean(il)
    assert 270.0 - v_mean > 0.2
    assert v_mean == pytest.approx(270.0 - 0.2 * i_mean, abs=1e-4)
    # each terminal: the bus minus its feeder's drop, with the current the EMA itself reports
    v = rt.net_y[DC.NY_V]
    np.testing.assert_allclose(rt.batch.C[:, L.C_VDC], v - rt.net_rf * i_a, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rt.net_ia, i_a, rtol=1e-12)


def test_a_weak_bus_limits_the_speed():
    """The same step command on a stiff 270 V network and on a 120 V one: the lower voltage limit
    (m V_dc / sqrt 3) caps the rotor speed."""
    peaks = []
    for vs in (270.0, 120.0):
        doc = _doc(1, source_voltage_v=vs, chopper_on_v=vs + 40.0, chopper_off_v=vs + 30.0)
        rt = parse_rig(doc, "<test>").build()
        rt.drive = False
        rt.batch.U[:, L.IN_POSITION_CMD] = 0.006
        rt.load_lanes()
        w = 0.0
        for f in range(100):
            rt.frame(f * rt.dt * 24)
            w = max(w, abs(rt.batch.Y[0, L.Y_OMEGA_M]))
        c = rt.batch.C[0]
        assert c[L.C_VDC] != vs and c[L.C_VMAX] == pytest.approx(
            rt.net_kv[0, DC.KV_MOD] * c[L.C_VDC] / math.sqrt(3.0), rel=1e-15
        )
        peaks.append(w)
    assert peaks[1] < 0.75 * peaks[0]


def test_runtime_without_network_keeps_the_ideal_supply():
    rig = parse_rig({"rig": {"name": "p"}, "actuator": [{"name": "a"}]}, "<test>")
    rt = rig.build()
    c0 = rt.batch.C.copy()
    rt.frame(0.0)
    assert rt.net == 0 and rt.network_summary() == {} and rt.batch.C.tobytes() == c0.tobytes()


# ---- rig files ---------------------------------------------------------------------------------------
def _errors(doc):
    with pytest.raises((InputError, InputErrors)) as e:
        parse_rig(doc, "rig.toml")
    return str(e.value)


def test_unknown_network_key_gets_a_suggestion():
    text = _errors(_doc(1, bus_capacitance_uf=5.0))
    assert "dc_network.bus_capacitance_uf" in text and "bus_capacitance_f" in text


@pytest.mark.parametrize(
    "key,value,what",
    [
        ("bus_capacitance_f", 0.0, "out of range"),
        ("source_resistance_ohm", 0.0, "out of range"),
        ("source_current_limit_a", -5.0, "out of range"),
        ("source_voltage_v", "270", "number"),
        ("source_can_sink", 1, "boolean"),
        ("chopper_off_v", 320.0, "below chopper_on_v"),
        ("chopper_off_v", 260.0, "above source_voltage_v"),
        ("min_terminal_voltage_v", 280.0, "below source_voltage_v"),
    ],
)
def test_bad_network_values_name_key_value_and_range(key, value, what):
    text = _errors(_doc(1, **{key: value}))
    assert f"dc_network.{key}" in text and what in text


def test_feeder_without_a_network_is_rejected():
    doc = _doc(1)
    del doc["dc_network"]
    assert "actuator[0] (ema_0).feeder_resistance_ohm" in _errors(doc)


def test_schema_and_shipped_rig():
    sch = json_schema()["properties"]["dc_network"]
    assert sch["additionalProperties"] is False and "chopper_resistance_ohm" in sch["properties"]
    rig = load_rig("half_wing_dc")
    assert rig.dc_network is not None and len(rig.actuators) == 14
    assert len({a.feeder_resistance_ohm for a in rig.actuators}) > 3


# ---- link outputs ------------------------------------------------------------------------------------
def test_link_carries_bus_voltage_source_current_and_chopper_power():
    rig = parse_rig(_doc(2), "<test>")
    icd = I.generate_icd(rig, link=I.LinkSettings(format=FM.BINARY))
    names = {(s.actuator, s.signal) for s in icd.outputs}
    for sig in I.NETWORK_OUTPUTS:
        assert (I.BUS, sig) in names
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind(("127.0.0.1", 0))
    try:
        srv = LinkServer(icd, rig.build(), ("127.0.0.1", 0), peer.getsockname(), clock=VirtualClock())
        srv.runtime.batch.U[:, L.IN_POSITION_CMD] = 0.004
        srv.runtime.load_lanes()
        for k in range(20):
            srv.frame_once(k)
        ny = srv.runtime.net_y
        assert srv.G[I.G_BUS_VOLTAGE] == ny[DC.NY_V] != 270.0  # the EMAs moved: the bus moved
        assert srv.G[I.G_SOURCE_CURRENT] == ny[DC.NY_IS]
        assert srv.G[I.G_SOURCE_POWER] == ny[DC.NY_PS]
        assert srv.G[I.G_CHOPPER_POWER] == ny[DC.NY_PCH]
        assert srv.runtime.net_s[DC.NS_P_SRC_MAX] > 100.0
        srv.close()
    finally:
        peer.close()
    # a rig without a network cannot serve them
    plain = parse_rig({"rig": {"name": "p"}, "actuator": [{"name": "a"}]}, "<test>")
    with pytest.raises(InputError, match="no DC network"):
        icd.resolve(plain.build())


def test_energy_balance_helper_counts_from_a_reset():
    rt = parse_rig(_doc(1), "<test>").build()
    e0 = rt.batch.X[:, L.S_E_DC].copy()
    bal = energy_balance(rt, e0)
    assert bal["source_j"] == 0.0 and bal["residual_j"] == 0.0
