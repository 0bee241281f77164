"""Scenarios: what is commanded and imposed over time, as data (TOML).

The same scenario runs on the real-time model and on the high-fidelity model.  The full reference
is ``FORMAT.md`` next to this file; in short::

    [scenario]
    name = "position_loop"              # default: the file name without .toml
    description = "first line: a one-line summary ..."
    duration_s = 0.6                    # (0, 86400] s
    key_signals = ["rod_position_m"]    # what a plot shows; free strings (optional)

    [initial]                           # optional
    rod_position_m = 0.0                # the model starts at rest here (surface through linkage)

    [inputs]                            # shorthand for a constant: input = number (or name)
    mode = "position"

    [inputs.position_cmd_m]             # one table per input of core.layout.INPUTS
    kind = "step"
    time_s = 0.1
    final = 0.0005

    [[inputs.hinge_moment_nm]]          # an array of tables: the components are summed
    kind = "step"
    time_s = 0.3
    final = 160.0

    [[inputs.hinge_moment_nm]]
    kind = "sine"
    amplitude = 20.0
    frequency_hz = 2.0

Signal kinds (times in s from the scenario start, inside ``[0, duration_s]``; windows half-open):

* ``constant(value)``
* ``step(time_s, final, initial = input default, end_time_s)``: ``final`` from ``time_s``; with
  ``end_time_s`` a pulse, back to ``initial`` from ``end_time_s``
* ``ramp(start_s, end_s, final, initial = input default)``: linear between, held before and after
* ``sine(amplitude, frequency_hz, offset = 0, phase_rad = 0, start_s = 0, end_s = duration)``:
  ``offset + amplitude*sin(2 pi f (t - start_s) + phase)`` on ``[start_s, end_s)``, else ``offset``
* ``chirp(amplitude, f0_hz, f1_hz, start_s = 0, end_s = duration, offset = 0, phase_rad = 0)``:
  linear frequency sweep, instantaneous frequency ``f0 + (f1 - f0)(t - start_s)/(end_s - start_s)``
* ``table(times_s, values, interpolation = "linear" | "previous" | "smooth")``: strictly
  increasing times, end values held
* ``csv(file, column, time_column = "time_s", interpolation, sha256)``: a CSV column against its
  time column, like a table; ``file`` is relative to the scenario file's directory

Inputs not driven keep their defaults (:data:`DEFAULTS`): mode position, commands and loads 0,
brake released (1), rotor free, no faults; a step or ramp starts from that default unless it
gives ``initial``.  ``mode`` accepts ``position|speed|current`` (0/1/2),
``rotor_condition`` ``free|blocked|imposed`` (0/1/2), ``brake_release`` ``engaged|released``
(0/1); these discrete inputs take only constant, step, table (default interpolation
``previous``) and csv signals.  Every generated input is checked against
``core.layout.INPUT_RANGES``.  All problems of one file are raised together as
:class:`ironbird.errors.InputErrors`; an unreadable file or a TOML syntax error as one
:class:`ironbird.errors.InputError`.

API: :func:`load_scenario` (built-in name or ``.toml`` path), :func:`builtin_names`,
:func:`describe_builtins`, :func:`parse_scenario` (an already parsed dict), and :class:`Scenario`
with ``inputs(step_rate_hz)`` -> ``(n_steps, layout.N_INPUTS)`` float64 array, ``inputs_at(t)``,
``signal(name, t)``, ``times(rate)``, ``to_dict()`` / ``from_dict()``.
"""

from ironbird.scenarios.scenario import (
    BUILTIN_DIR,
    CHOICES,
    DEFAULTS,
    FORMAT_VERSION,
    INITIAL_CONDITIONS,
    SIGNAL_FIELDS,
    Scenario,
    builtin_names,
    describe_builtins,
    load_scenario,
    parse_scenario,
)
from ironbird.scenarios.signals import (
    INTERPOLATIONS,
    SIGNAL_KINDS,
    Chirp,
    Constant,
    Csv,
    Ramp,
    Signal,
    Sine,
    Step,
    Table,
)

__all__ = [
    "BUILTIN_DIR",
    "CHOICES",
    "DEFAULTS",
    "FORMAT_VERSION",
    "INITIAL_CONDITIONS",
    "INTERPOLATIONS",
    "SIGNAL_FIELDS",
    "SIGNAL_KINDS",
    "Chirp",
    "Constant",
    "Csv",
    "Ramp",
    "Scenario",
    "Signal",
    "Sine",
    "Step",
    "Table",
    "builtin_names",
    "describe_builtins",
    "load_scenario",
    "parse_scenario",
]
