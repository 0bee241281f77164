"""Value references of the FMU's variables, shared by the model description, the generated C
configuration of the wrapper (``fmi2_wrapper.c``) and the C host (``fmi2_host.c``).

Input ``i`` of ``layout.INPUTS`` is ``VR_INPUT0 + i``, output ``i`` of ``layout.OUTPUTS`` is
``VR_OUTPUT0 + i`` and exported parameter ``k`` is ``VR_PARAM0 + k``; FMI 3.0 adds its
independent variable ``time`` as ``VR_TIME`` (the FMI 2.0 export has no such variable), and an
FMI 3.0 export with Scheduled Execution its periodic input clock ``frame_clock`` as ``VR_CLOCK``.
"""

from ironbird.core import catalog as C

VR_INPUT0, VR_OUTPUT0, VR_PARAM0, VR_TIME, VR_CLOCK = 0, 1000, 2000, 3000, 4000


# ---- FMI 3.0 variable types -----------------------------------------------------------------------
#: type codes of the generated C configuration (fmi3_wrapper.c IB_T_*) and their FMI 3.0 elements
FMI3_TYPES = ("Float64", "Int32", "Boolean")


def fmi3_type(signal: C.Signal, is_input: bool) -> str:
    """The FMI 3.0 type of a catalogue signal: ``Float64`` for continuous signals; a discrete
    input with the two values 0 and 1 is ``Boolean`` (false/true), any other whole-valued signal
    (modes, selectors, ``friction_mode``) and the ``status`` bit word are ``Int32``."""
    if signal.kind == "continuous":
        return "Float64"
    if is_input and tuple(signal.range) == (0.0, 1.0):
        return "Boolean"
    return "Int32"


def fmi3_types() -> tuple[tuple[int, ...], tuple[int, ...]]:
    """Type codes (index into FMI3_TYPES) of the inputs and of the outputs, in layout order."""
    ins = tuple(FMI3_TYPES.index(fmi3_type(s, True)) for s in C.INPUTS)
    outs = tuple(FMI3_TYPES.index(fmi3_type(s, False)) for s in C.OUTPUTS)
    return ins, outs
