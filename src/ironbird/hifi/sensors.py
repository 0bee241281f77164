"""Sensor dynamics the real-time model neglects (section 5.4), ahead of the same ADC sampling,
quantisation and PRBS noise (``ironbird.core.physics.sensors``):

* LVDT: first-order demodulator, dx_l/dt = w_l (x_r - x_l);
* resolver-to-digital converter: type-II tracking loop on the angle error (sin/cos demodulation
  gives sin(theta_m - theta_res)); state eps = theta_m - theta_res and speed estimate w_res:
      d theta_res/dt = w_res + 2 zeta w_n sin(eps),   d w_res/dt = w_n^2 sin(eps)
* phase current sensors: first order, di_s/dt = w_c (i - i_s), one per phase.
"""

import math

from ironbird.core.jit import python_error_kernel


@python_error_kernel
def resolver_rates(eps, w_res, omega_m, wn, zeta):
    """(d eps/dt, d w_res/dt) of the tracking loop."""
    se = math.sin(eps)
    return omega_m - (w_res + 2.0 * zeta * wn * se), wn * wn * se
