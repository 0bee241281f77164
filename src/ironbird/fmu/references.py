"""Value references of the FMU's variables, shared by the model description, the generated C
configuration of the wrapper (``fmi2_wrapper.c``) and the C host (``fmi2_host.c``).

Input ``i`` of ``layout.INPUTS`` is ``VR_INPUT0 + i``, output ``i`` of ``layout.OUTPUTS`` is
``VR_OUTPUT0 + i`` and exported parameter ``k`` is ``VR_PARAM0 + k``; FMI 3.0 adds its
independent variable ``time`` as ``VR_TIME`` (the FMI 2.0 export has no such variable), and an
FMI 3.0 export with Scheduled Execution its periodic input clock ``frame_clock`` as ``VR_CLOCK``.
"""

VR_INPUT0, VR_OUTPUT0, VR_PARAM0, VR_TIME, VR_CLOCK = 0, 1000, 2000, 3000, 4000
