/* FMI 2.0 co-simulation wrapper of the ironbird step kernel.
 *
 * Built by ironbird.fmu.build with two generated files:
 *   ironbird_fmu_config.h  sizes, value references, the kernel entry's prototype (from its LLVM IR)
 *   ironbird_fmu_data.c    the baked coefficient vector, level flags, initial state, start values
 * and the kernel object compiled from Numba's LLVM IR (ironbird_kernel_step_n).
 *
 * Per instance: the kernel's flat arrays (x, ks, u, c, fl, y), allocated once in fmi2Instantiate.
 * fmi2DoStep runs h * step_rate kernel steps inside the compiled code with the inputs held;
 * it allocates nothing and calls nothing but the kernel.  Value references:
 *   IB_VR_INPUT0  + i  input i of layout.INPUTS   (u[i])
 *   IB_VR_OUTPUT0 + i  output i of layout.OUTPUTS (y[i]: the signals of the last kernel step)
 *   IB_VR_PARAM0  + i  exported parameter i (fixed: applied at fmi2ExitInitializationMode)
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "ironbird_fmu_config.h"

#define IB_FMI "fmi2"
#include "ib_fmu_common.h"

typedef struct {
    ib_model m; /* the kernel arrays, time and life-cycle state (ib_fmu_common.h) */
    int logging_on;
    char instance_name[128];
    fmi2CallbackFunctions cb;
} ib_instance;

static void ib_log(ib_instance *inst, fmi2Status status, const char *category, const char *msg)
{
    if (inst == NULL || inst->cb.logger == NULL)
        return;
    if (status == fmi2OK && !inst->logging_on)
        return;
    inst->cb.logger(inst->cb.componentEnvironment, inst->instance_name, status, category, "%s",
                    msg);
}

static int ib_allowed(ib_instance *inst, const char *fn, int states)
{
    char msg[160];
    if (inst == NULL)
        return 0;
    if (ib_model_allowed(&inst->m, fn, states, msg, sizeof msg))
        return 1;
    ib_log(inst, fmi2Error, "logStatusError", msg);
    return 0;
}

/* ---- inquiry ----------------------------------------------------------------------------- */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    ib_instance *inst = (ib_instance *)c;
    (void)nCategories;
    (void)categories;
    if (inst == NULL)
        return fmi2Error;
    inst->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

/* ---- creation and destruction -------------------------------------------------------------- */
fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    ib_instance *inst;
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL)
        return NULL;
    if (fmuType != fmi2CoSimulation || fmuGUID == NULL || strcmp(fmuGUID, IB_GUID) != 0) {
        if (functions->logger != NULL)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                              "logStatusError",
                              fmuType != fmi2CoSimulation
                                  ? "fmi2Instantiate: this FMU supports co-simulation only"
                                  : "fmi2Instantiate: GUID does not match this FMU's "
                                    "modelDescription.xml (" IB_GUID ")");
        return NULL;
    }
    if (functions->allocateMemory != NULL)
        inst = (ib_instance *)functions->allocateMemory(1, sizeof(ib_instance));
    else
        inst = (ib_instance *)calloc(1, sizeof(ib_instance));
    if (inst == NULL)
        return NULL;
    memset(inst, 0, sizeof *inst);
    inst->cb = *functions;
    if (instanceName != NULL) {
        strncpy(inst->instance_name, instanceName, sizeof inst->instance_name - 1);
        inst->instance_name[sizeof inst->instance_name - 1] = '\0';
    }
    inst->logging_on = loggingOn ? 1 : 0;
    ib_model_reset(&inst->m);
    ib_log(inst, fmi2OK, "logAll", "fmi2Instantiate: " IB_MODEL_NAME);
    return (fmi2Component)inst;
}

void fmi2FreeInstance(fmi2Component c)
{
    ib_instance *inst = (ib_instance *)c;
    if (inst == NULL)
        return;
    if (inst->cb.freeMemory != NULL && inst->cb.allocateMemory != NULL)
        inst->cb.freeMemory(inst);
    else
        free(inst);
}

/* ---- initialization ------------------------------------------------------------------------ */
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    ib_instance *inst = (ib_instance *)c;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (!ib_allowed(inst, "fmi2SetupExperiment", IB_INSTANTIATED))
        return fmi2Error;
    inst->m.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    ib_instance *inst = (ib_instance *)c;
    if (!ib_allowed(inst, "fmi2EnterInitializationMode", IB_INSTANTIATED))
        return fmi2Error;
    inst->m.state = IB_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    ib_instance *inst = (ib_instance *)c;
    if (!ib_allowed(inst, "fmi2ExitInitializationMode", IB_INITIALIZATION))
        return fmi2Error;
    ib_apply_parameters(inst->m.c, inst->m.p);
    inst->m.state = IB_STEPPING;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    ib_instance *inst = (ib_instance *)c;
    if (!ib_allowed(inst, "fmi2Terminate", IB_STEPPING | IB_ERROR))
        return fmi2Error;
    inst->m.state = IB_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    ib_instance *inst = (ib_instance *)c;
    if (inst == NULL)
        return fmi2Error;
    ib_model_reset(&inst->m);
    return fmi2OK;
}

/* ---- values --------------------------------------------------------------------------------- */
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[])
{
    ib_instance *inst = (ib_instance *)c;
    size_t i;
    if (inst == NULL)
        return fmi2Error;
    if (nvr > 0 && (vr == NULL || value == NULL))
        return fmi2Error;
    for (i = 0; i < nvr; i++) {
        fmi2ValueReference r = vr[i];
        /* unsigned differences: one compare per range (below the range wraps around) */
        if (r - IB_VR_OUTPUT0 < IB_N_OUTPUTS)
            value[i] = inst->m.y[r - IB_VR_OUTPUT0];
        else if (r - IB_VR_INPUT0 < IB_N_INPUTS)
            value[i] = inst->m.u[r - IB_VR_INPUT0];
        else if (r - IB_VR_PARAM0 < IB_N_PARAMS)
            value[i] = inst->m.p[r - IB_VR_PARAM0];
        else {
            char msg[96];
            snprintf(msg, sizeof msg, "fmi2GetReal: unknown value reference %u", (unsigned)r);
            ib_log(inst, fmi2Error, "logStatusError", msg);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    ib_instance *inst = (ib_instance *)c;
    size_t i;
    if (!ib_allowed(inst, "fmi2SetReal", IB_INSTANTIATED | IB_INITIALIZATION | IB_STEPPING))
        return fmi2Error;
    if (nvr > 0 && (vr == NULL || value == NULL))
        return fmi2Error;
    for (i = 0; i < nvr; i++) {
        fmi2ValueReference r = vr[i];
        char msg[200];
        if (r - IB_VR_INPUT0 < IB_N_INPUTS) {
            /* out-of-range and non-finite inputs are clamped / held by the kernel and counted */
            inst->m.u[r - IB_VR_INPUT0] = value[i];
        } else if (r - IB_VR_PARAM0 < IB_N_PARAMS) {
            if (!ib_model_set_parameter(&inst->m, r - IB_VR_PARAM0, value[i], "fmi2SetReal", msg,
                                        sizeof msg)) {
                ib_log(inst, fmi2Error, "logStatusError", msg);
                return fmi2Error;
            }
        } else {
            snprintf(msg, sizeof msg, "fmi2SetReal: value reference %u is not an input or a "
                     "parameter", (unsigned)r);
            ib_log(inst, fmi2Error, "logStatusError", msg);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

/* no Integer, Boolean or String variables: only empty requests succeed */
static fmi2Status ib_no_variables(fmi2Component c, const char *fn, size_t nvr)
{
    char msg[120];
    if (nvr == 0)
        return fmi2OK;
    snprintf(msg, sizeof msg, "%s: this FMU has Real variables only", fn);
    ib_log((ib_instance *)c, fmi2Error, "logStatusError", msg);
    return fmi2Error;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    (void)vr; (void)value;
    return ib_no_variables(c, "fmi2GetInteger", nvr);
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{
    (void)vr; (void)value;
    return ib_no_variables(c, "fmi2GetBoolean", nvr);
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    (void)vr; (void)value;
    return ib_no_variables(c, "fmi2GetString", nvr);
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    (void)vr; (void)value;
    return ib_no_variables(c, "fmi2SetInteger", nvr);
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    (void)vr; (void)value;
    return ib_no_variables(c, "fmi2SetBoolean", nvr);
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    (void)vr; (void)value;
    return ib_no_variables(c, "fmi2SetString", nvr);
}

/* ---- unsupported optional features (canGetAndSetFMUstate etc. are false) -------------------- */
static fmi2Status ib_unsupported(fmi2Component c, const char *fn)
{
    char msg[120];
    snprintf(msg, sizeof msg, "%s: not supported by this FMU", fn);
    ib_log((ib_instance *)c, fmi2Error, "logStatusError", msg);
    return fmi2Error;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s)
{
    (void)s;
    return ib_unsupported(c, "fmi2GetFMUstate");
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s)
{
    (void)s;
    return ib_unsupported(c, "fmi2SetFMUstate");
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s)
{
    (void)s;
    return ib_unsupported(c, "fmi2FreeFMUstate");
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size)
{
    (void)s; (void)size;
    return ib_unsupported(c, "fmi2SerializedFMUstateSize");
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t size)
{
    (void)s; (void)b; (void)size;
    return ib_unsupported(c, "fmi2SerializeFMUstate");
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t size,
                                   fmi2FMUstate *s)
{
    (void)b; (void)size; (void)s;
    return ib_unsupported(c, "fmi2DeSerializeFMUstate");
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vu[], size_t nu,
                                        const fmi2ValueReference vk[], size_t nk,
                                        const fmi2Real dvk[], fmi2Real dvu[])
{
    (void)vu; (void)nu; (void)vk; (void)nk; (void)dvk; (void)dvu;
    return ib_unsupported(c, "fmi2GetDirectionalDerivative");
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)order; (void)value;
    if (nvr == 0)
        return fmi2OK;
    return ib_unsupported(c, "fmi2SetRealInputDerivatives");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)order; (void)value;
    if (nvr == 0)
        return fmi2OK;
    return ib_unsupported(c, "fmi2GetRealOutputDerivatives");
}
fmi2Status fmi2CancelStep(fmi2Component c)
{
    return ib_unsupported(c, "fmi2CancelStep");
}

/* ---- stepping ------------------------------------------------------------------------------- */
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentCommunicationPoint)
{
    ib_instance *inst = (ib_instance *)c;
    int64_t n;
    char msg[240];
    (void)noSetFMUStatePriorToCurrentCommunicationPoint;
    if (!ib_allowed(inst, "fmi2DoStep", IB_STEPPING))
        return fmi2Error;
    if (!ib_model_steps(communicationStepSize, "fmi2DoStep", &n, msg, sizeof msg)
        || !ib_model_run(&inst->m, n, "fmi2DoStep", msg, sizeof msg)) {
        ib_log(inst, fmi2Error, "logStatusError", msg);
        return fmi2Error;
    }
    inst->m.time = currentCommunicationPoint + communicationStepSize;
    return fmi2OK;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s; (void)value;
    return ib_unsupported(c, "fmi2GetStatus");
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    ib_instance *inst = (ib_instance *)c;
    if (inst != NULL && s == fmi2LastSuccessfulTime && value != NULL) {
        *value = inst->m.time;
        return fmi2OK;
    }
    return ib_unsupported(c, "fmi2GetRealStatus");
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s; (void)value;
    return ib_unsupported(c, "fmi2GetIntegerStatus");
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    (void)s; (void)value;
    return ib_unsupported(c, "fmi2GetBooleanStatus");
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s; (void)value;
    return ib_unsupported(c, "fmi2GetStringStatus");
}
