"""High-fidelity reference model of the EMA (continuous time, variable-step stiff solver).

``simulate_hifi(scenario, params=None) -> Results`` with the real-time output names and units.
What it carries that the real-time model simplifies (one module per component):

* ``motor``: three-phase star-connected abc PMSM, per-phase R and L, sinusoidal back-EMF, cogging,
  winding resistance following the winding temperature (copper alpha);
* ``inverter``: averaged source with dead time and device drops (dV = -(V_dc t_dead f_pwm + V_f)
  sign(i), as the real-time PDU), the voltage limit of the real-time PDU, conduction and iron losses;
* ``screw``: rotor and nut as two inertias joined by the screw compliance; Table 3 friction
  smoothed (tanh, Stribeck stiction peak) at the nut; smooth brake with engagement lag;
* ``kinematics``: exact 3-bar linkage (eqs. 2-4);
* ``contact``: elastic endstops (rod, surface) and the rod-end dead band with contact stiffness in
  series with the structure;
* ``loading``: the loading actuator as its continuous 2nd-order ODE;
* ``sensors``: LVDT demodulator, resolver tracking loop, current-sensor bandwidth, ahead of the
  same ADC quantisation and PRBS noise;
* ``thermal``: the winding/housing/PDU network, feeding the winding resistance;
* ``faults``: every failure mode of section 5.6 in continuous-time form (closed-form eccentric
  air-gap permeance per phase, the shorted turn as a second circuit in phase a with its own
  current state and the common node connected, the open switch as a diode-clamped leg by the
  sign of the phase current, the backlash dead band growing with the wear law), driven by the
  same fault inputs as the real-time model;
* ``controller``: the digital EACU at its true rates (200 Hz / 500 Hz / 1.5 kHz / 12 kHz) with
  zero-order hold -- the real-time logic;
* ``solver``: integration period by period between the sample instants (persistent Radau).

States (``state_names()``): 40 continuous (28 physical + 12 energy integrators, listed in
``ironbird.hifi.layout``) and 14 digital (EACU integrators, filters, held setpoint/commands and the
three held phase voltages): 54 in all.
"""

from ironbird.hifi.model import build_hifi_coefficients, initial_state, simulate_hifi, state_names

__all__ = ["build_hifi_coefficients", "initial_state", "simulate_hifi", "state_names"]
