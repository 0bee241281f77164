"""Limits that hold and the real PDU (issue "Credible physics", 2 and 3): the drive's current limit
at endstop impacts and back-driven, max_modulation as the |v_dq| ceiling at every level, the
averaged dead time and device drops against hand-derived loops, their loss in the energy balance.

Hand-derived figures use the reference set: V_dc = 270 V, m = 0.95 (v_max = m V_dc / sqrt(3) =
148.1 V), R + R_c = 1.05 ohm, L = 2.19 mH, psi = 0.154 Wb, p = 3, I_lim = 20 A.
"""

import math

import numpy as np
import pytest

from ironbird.core import layout as L
from ironbird.core.physics.eacu import current_limit
from ironbird.core.physics.inverter import device_errors, smooth_sign, stator_hold
from ironbird.core.physics.motor import inverse_park, park
from ironbird.params import load_params
from ironbird.scenarios.scenario import parse_scenario
from ironbird.sim.model import Model
from ironbird.sim.simulate import simulate

PS = load_params()
DQ_LEVELS = ("lean", "full", "V17", "V22")
DT = 1.0 / PS["controller.step_rate_hz"]
R = PS["motor.resistance_ohm"] + PS["inverter.conduction_resistance_ohm"]
LQ = PS["motor.q_inductance_h"]
PSI = PS["motor.flux_linkage_wb"]
P = PS["motor.pole_pairs"]
I_LIM = PS["controller.current_limit_a"]
V_MAX = PS["inverter.max_modulation"] * PS["supply.voltage_v"] / math.sqrt(3.0)
LSB = 2 * PS["sensors.current_range_a"] / 2 ** PS["sensors.current_bits"]
V_ERR = PS["supply.voltage_v"] * PS["inverter.dead_time_s"] * PS["inverter.pwm_frequency_hz"]
NO_DEAD_TIME = ("inverter.dead_time_s=0",)


def _scenario(duration_s, **inputs):
    return parse_scenario(
        {"scenario": {"name": "limits", "duration_s": duration_s}, "inputs": inputs}, "test"
    )


def _run(level, sc, params=PS, rod_position_m=0.0):
    m = Model(params, level, rod_position_m=rod_position_m)
    u = sc.inputs(m.step_rate_hz)
    for name, value in m.level.fault_inputs:
        u[:, L.INPUT_NAMES.index(name)] = value
    return m, m.run(u)


def _i_mag(out):
    return np.hypot(out[:, L.Y_ID], out[:, L.Y_IQ])


# ---- kernels --------------------------------------------------------------------------------------------
def test_smooth_sign_is_tanh_to_1e_4_odd_and_bounded():
    x = np.linspace(-12.0, 12.0, 24001)
    s = np.array([smooth_sign(float(v)) for v in x])
    assert np.max(np.abs(s - np.tanh(x))) < 1e-4
    assert np.all(np.abs(s) <= 1.0)
    assert all(smooth_sign(-float(v)) == -smooth_sign(float(v)) for v in x[::97])
    assert smooth_sign(1e300) == 1.0 and smooth_sign(-1e300) == -1.0


def test_device_errors_oppose_the_current_with_the_smoothed_sign():
    band = 0.75
    for i in (-40.0, -3.0, -0.75, 0.0, 0.2, 0.75, 5.0):
        a, b, c = device_errors(i, -i, 2 * i, 1.08, 1.0 / band)
        assert a == pytest.approx(-1.08 * math.tanh(i / band), abs=1.08e-4)
        assert b == -a and c == pytest.approx(-1.08 * math.tanh(2 * i / band), abs=1.08e-4)
    assert device_errors(1e3, -1e3, 0.0, 1.08, 1 / band) == (-1.08, 1.08, -0.0)  # far outside the band


def test_dead_time_of_balanced_currents_is_the_square_wave_fundamental_against_the_current():
    # phase currents of 10 A >> i_band: each leg error is a square wave -v sign(i_k); over an
    # electrical period its dq vector averages to -(4/pi) v along the current (amplitude-invariant)
    v, i_d, i_q = 1.08, 3.0, 9.5
    acc_d = acc_q = 0.0
    angles = np.linspace(0.0, 2 * math.pi, 3600, endpoint=False)
    for th in angles:
        c, s = math.cos(th), math.sin(th)
        dd, dq, _ = park(*device_errors(*inverse_park(i_d, i_q, c, s), v, 1e6), c, s)
        acc_d += dd
        acc_q += dq
    mag = math.hypot(i_d, i_q)
    assert acc_d / angles.size == pytest.approx(-4 / math.pi * v * i_d / mag, rel=2e-3)
    assert acc_q / angles.size == pytest.approx(-4 / math.pi * v * i_q / mag, rel=2e-3)


def _predict(v_d, v_q, i_d, i_q, w):
    """One forward-Euler step of the nominal dq equations (what the limiter predicts)."""
    we = P * w
    return (
        i_d + DT / LQ * (v_d - R * i_d + we * LQ * i_q),
        i_q + DT / LQ * (v_q - R * i_q - we * (LQ * i_d + PSI)),
    )


def _limit(vd, vq, i_d, i_q, w, dq=True, hold=False):
    return current_limit(vd, vq, i_d, i_q, w, dq, I_LIM, V_MAX, R, LQ, LQ, 1 / LQ, 1 / LQ, PSI, P, DT, hold)


def test_current_limit_keeps_a_demand_inside_and_puts_an_excess_on_the_limit_in_its_direction():
    assert _limit(10.0, 40.0, 0.0, 15.0, 50.0) == (10.0, 40.0, False)
    # a stale feedforward (the rotor has just stopped): the demand would take i_q past the limit
    vd, vq, lim = _limit(-10.0, 140.0, 0.5, 19.9, 0.0)
    assert lim and math.hypot(vd, vq) <= V_MAX
    d0, q0 = _predict(-10.0, 140.0, 0.5, 19.9, 0.0)
    d1, q1 = _predict(vd, vq, 0.5, 19.9, 0.0)
    assert math.hypot(d1, q1) == pytest.approx(I_LIM, rel=1e-12)
    assert math.atan2(d1, q1) == pytest.approx(math.atan2(d0, q0), abs=1e-12)
    # the DC-equivalent motor: q axis alone
    vd, vq, lim = _limit(0.0, 140.0, 0.0, 19.9, 0.0, dq=False)
    assert lim and vd == 0.0 and _predict(0.0, vq, 0.0, 19.9, 0.0)[1] == pytest.approx(I_LIM, rel=1e-12)


def test_current_limit_past_the_voltage_limited_speed_applies_the_voltage_of_least_current():
    # back-driven at 1000 rad/s: the steady-state current (v - j w_e psi) / Z is least for v = j v_max
    vd, vq, lim = _limit(0.0, V_MAX * 2, -30.0, -40.0, 1000.0)
    assert lim and (vd, vq) == (0.0, V_MAX)
    vd, vq, lim = _limit(0.0, -V_MAX * 2, 30.0, 40.0, -1000.0)
    assert lim and (vd, vq) == (0.0, -V_MAX)
    # a PDU that holds the phase voltages over the step: the voltage leads by w_e dt / 2 so that its
    # mean over the step (stator_hold) points along +-j, against the back-EMF
    for w in (1000.0, -1000.0):
        vd, vq, lim = _limit(0.0, math.copysign(2 * V_MAX, w), -30.0, -40.0, w, hold=True)
        a, b = stator_hold(P * w * DT)
        assert lim and math.hypot(vd, vq) == pytest.approx(V_MAX, rel=1e-12)
        assert a * vd + b * vq == pytest.approx(0.0, abs=1e-9)  # the mean has no d part
        assert math.copysign(1.0, a * vq - b * vd) == math.copysign(1.0, w)


# ---- the model: the current limit holds -----------------------------------------------------------------
def _impact(level, speed, params=PS):
    sc = _scenario(
        0.3,
        mode={"kind": "constant", "value": "speed"},
        speed_cmd_rad_s={"kind": "step", "time_s": 0.01, "initial": 0.0, "final": speed},
    )
    m, out = _run(level, sc, params)
    assert m.status_counts()["endstop_steps"] > 100  # it did run into the stop
    return out


@pytest.mark.parametrize("level", DQ_LEVELS)
@pytest.mark.parametrize("speed", [280.0, -280.0])
def test_current_limit_holds_at_a_rigid_endstop_impact(level, speed):
    """At the speed limit into the rod endstop (the rotor stops in one step while the feedforward
    still carries the anti-aliased speed: 27-35 A before the hard limit).  Bound: the limiter
    predicts the step's current from the measured state, so what exceeds I_lim is what its model
    misses over one step, dt/L times the unknown voltage: 2 current LSBs of measurement (0.05 A)
    at the healthy levels; at V22 the drive does not know the magnet loss (-20 % flux: back-EMF
    error p w_lim 0.2 psi = 25.9 V at the speed limit) nor the open switch (a leg clamped by its
    diode, up to 2/3 V_dc in dq), dt/L (25.9 V + 180 V) = 7.8 A."""
    out = _impact(level, speed)
    i_mag = _i_mag(out)
    peak = float(i_mag.max())
    # from the full level on the stops are elastic (F_ELASTIC): the rotor decelerates over a few
    # steps in the stop, faster than the resolver-to-digital speed follows, and the prediction's
    # back-EMF misses p psi (w - w_measured): dt/L_q times that voltage over the impact (30 rad/s of
    # lag, 0.53 A, measured 0.48 A above the limit); rigid stops (lean) have no such lag
    k = int(np.argmax(i_mag))
    w = out[:, L.OUTPUT_NAMES.index("rotor_speed_rad_s")]
    w_m = out[:, L.OUTPUT_NAMES.index("rotor_speed_measured_rad_s")]
    lag = float(np.abs(w - w_m)[max(0, k - 30) : k + 1].max())
    if level == "V22":
        miss = P * PS["controller.speed_limit_rad_s"] * 0.2 * PSI + 2 / 3 * PS["supply.voltage_v"]
        assert peak <= I_LIM + DT / LQ * miss
        assert peak <= 1.1 * I_LIM  # measured 21.17 A (21.5 A with the start-of-step MBDO clamp)
    else:
        assert peak <= I_LIM + 2 * LSB + DT / LQ * P * PSI * lag
        assert peak <= 1.03 * I_LIM  # measured 20.01 A at lean, 20.50 A at full
    assert peak >= I_LIM - 2 * LSB  # the drive does use its whole current


def _back_driven(level, speed, params=PS):
    sc = _scenario(
        0.1,
        mode={"kind": "constant", "value": "position"},
        rotor_condition={"kind": "constant", "value": "imposed"},
        imposed_speed_rad_s={"kind": "ramp", "start_s": 0.0, "end_s": 0.05, "initial": 0.0, "final": speed},
    )
    _, out = _run(level, sc, params)
    return float(_i_mag(out)[-600:].max())  # the last 50 ms at constant speed


def least_current(speed, hold=False):
    """The least steady-state current magnitude any voltage |v| <= v_max gives at a held speed:
    i = (v - j w_e psi) / Z, Z = R + j w_e L, least for v = j v_max: (w_e psi - v_max) / |Z|.
    With the phase voltages held over the step (abc levels) the mean voltage reaches
    v_max sinc(w_e dt / 2) at most (``inverter.stator_hold``)."""
    we = P * speed
    v = V_MAX * (math.sin(0.5 * we * DT) / (0.5 * we * DT) if hold else 1.0)
    return max(we * PSI - v, 0.0) / math.hypot(R, we * LQ)


@pytest.mark.parametrize("level", ("lean", "full", "V17"))
def test_current_limit_holds_back_driven_up_to_the_field_weakening_speed_and_is_least_beyond(level):
    """Back-driven (imposed speed) while the position loop brakes with all its current.  Up to
    400 rad/s (25 % above the 320 rad/s voltage-limited speed) field weakening holds |i| <= I_lim
    (before: 32-35 A at 400 rad/s); past the speed where even v_max cannot (600, 1000, 2000 rad/s:
    least currents 31.6, 47.2, 58.9 A) the drive applies the voltage of least current and the current
    is within 1 % of that physical minimum (before: 58, 69, 70 A).  Dead time off: with it the
    error voltage adds at most (4/pi) V_err / |Z| (0.2 A at 1000 rad/s)."""
    ps = PS.with_overrides(NO_DEAD_TIME)
    for speed in (330.0, 400.0):
        assert _back_driven(level, speed, ps) <= I_LIM + 2 * LSB
    for speed in (600.0, 1000.0, 2000.0):
        i_min = least_current(speed, hold=level != "lean")
        assert i_min > I_LIM
        got = _back_driven(level, speed, ps)
        assert i_min - 2 * LSB <= got <= 1.01 * i_min + 2 * LSB


def test_current_limit_holds_back_driven_at_v22_up_to_the_field_weakening_speed():
    assert _back_driven("V22", 400.0) <= I_LIM


# ---- max_modulation: the ceiling of |v_dq| at every level ---------------------------------------------
def _no_load(level, params):
    """Current mode, 10 A from the lower stop (-17.5 mm): the rotor runs up to its voltage-limited
    speed within the stroke.  Returns (outputs at the highest speed, all outputs)."""
    sc = _scenario(
        0.18, mode={"kind": "constant", "value": "current"}, current_cmd_a={"kind": "constant", "value": 10.0}
    )
    m, out = _run(level, sc, params, rod_position_m=-0.0175)
    assert m.status_counts()["voltage_saturated_steps"] > 100
    return out[int(np.argmax(out[:, L.Y_OMEGA_M]))], out


def no_load_speed(i_d, i_q):
    """The speed at which the steady-state dq voltage of (i_d, i_q) reaches v_max (hand-derived):
    v_d = R i_d - w_e L i_q, v_q = R i_q + w_e (L i_d + psi), |v| = v_max, solved for w_e >= 0."""
    # |v|^2 = (a w + b)^2 + (c w + e)^2 with v_d = b + a w, v_q = e + c w
    a, b = -LQ * i_q, R * i_d
    c, e = LQ * i_d + PSI, R * i_q
    qa, qb, qc = a * a + c * c, 2 * (a * b + c * e), b * b + e * e - V_MAX * V_MAX
    return (-qb + math.sqrt(qb * qb - 4 * qa * qc)) / (2 * qa) / P


@pytest.mark.parametrize("level", ("lean", "full", "V17"))
def test_no_load_speed_is_the_hand_derived_one_from_max_modulation_at_every_level(level):
    """Field weakening and dead time off: the top speed is where |v_dq| = m V_dc / sqrt(3) with the
    small friction current; before, the full level's hexagon gave 335.7 rad/s against 320.1 at lean
    (+4.9 %).  The applied voltage never exceeds the ceiling."""
    ps = PS.with_overrides([*NO_DEAD_TIME, "controller.field_weakening=false"])
    top, out = _no_load(level, ps)
    expected = no_load_speed(top[L.Y_ID], top[L.Y_IQ])
    assert expected == pytest.approx(V_MAX / (P * PSI), rel=0.01)  # 320.5 rad/s at zero current
    assert top[L.Y_OMEGA_M] == pytest.approx(expected, rel=2e-3)
    assert float(np.hypot(out[:, L.Y_VD], out[:, L.Y_VQ]).max()) <= V_MAX * (1 + 1e-12)


def test_no_load_speed_scales_with_max_modulation():
    ps = PS.with_overrides([*NO_DEAD_TIME, "controller.field_weakening=false", "inverter.max_modulation=0.8"])
    top, _ = _no_load("full", ps)
    v_max = 0.8 * PS["supply.voltage_v"] / math.sqrt(3.0)
    assert top[L.Y_OMEGA_M] == pytest.approx(v_max / (P * PSI), rel=0.01)


# ---- dead time and device drops in the loop and in the energy balance ---------------------------------
def test_locked_rotor_current_step_with_dead_time_matches_the_hand_loop():
    """Full level, rotor blocked at theta = 0: i_d = 0 and i_q flows as i_b = -i_c = sqrt(3)/2 i_q
    (i_a = 0), so the leg errors give dv_q = -(2/sqrt(3)) V_err tanh(sqrt(3) i_q / (2 i_band)),
    which the discrete P-I loop around R-L meets each step (forward Euler, as the step)."""
    kp, ki = PS["controller.current_kp_v_per_a"], PS["controller.current_ki_v_per_a_s"]
    band = PS["inverter.sign_smoothing_current_a"]
    n, k0 = 240, 6
    sc = _scenario(
        n * DT,
        mode={"kind": "constant", "value": "current"},
        rotor_condition={"kind": "constant", "value": "blocked"},
        current_cmd_a={"kind": "step", "time_s": (k0 - 0.5) * DT, "initial": 0.0, "final": 1.0},
    )
    _, out = _run("full", sc)
    i, integ, ref = 0.0, 0.0, np.zeros(n)
    for k in range(n):
        ref[k] = i
        e = (1.0 if k >= k0 else 0.0) - i
        v = kp * e + integ
        integ += ki * e * DT
        dv = -2 / math.sqrt(3) * V_ERR * math.tanh(math.sqrt(3) * i / (2 * band))
        i += DT / LQ * (v + dv - R * i)
    assert np.max(np.abs(out[:, L.Y_IQ] - ref)) < 2 * LSB
    ideal = _run("full", sc, PS.with_overrides(NO_DEAD_TIME))[1][:, L.Y_IQ]
    assert np.max(np.abs(ideal - out[:, L.Y_IQ])) > 0.05  # the dead time shows (1.08 V on 1.05 V)


@pytest.mark.parametrize("drop", [0.0, 1.5])
def test_energy_balance_closes_with_dead_time_and_device_drops_and_books_their_loss(drop):
    ps = PS.with_overrides([f"inverter.device_drop_v={drop}"])
    res = simulate("speed_loop", ps, level="full")
    assert res.metadata["energy_balance_relative_error"] < 3e-3
    if drop > 0.0:
        base = simulate("speed_loop", PS, level="full").metadata["energy_j"]
        e = res.metadata["energy_j"]
        # V_f sum_k |i_k| over the run, with |i_k| averaging (2/pi) |i_dq| for sinusoidal currents
        i_abs = np.abs(res["i_a_a"]) + np.abs(res["i_b_a"]) + np.abs(res["i_c_a"])
        expected = drop * float(np.sum(i_abs)) / ps["controller.step_rate_hz"]
        extra = e["e_conduction"] - base["e_conduction"]
        assert extra == pytest.approx(expected, rel=0.1)  # the run itself changes a little too
