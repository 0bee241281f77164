/* FMI 3.0 co-simulation wrapper of the ironbird step kernel.
 *
 * Built by ironbird.fmu.build with the same generated files as the FMI 2.0 wrapper
 * (fmi2_wrapper.c): ironbird_fmu_config.h (sizes, value references, variable types, the kernel
 * entry's prototype) and ironbird_fmu_data.c (the baked coefficients, flags, initial state, start
 * values), and the kernel object compiled from Numba's LLVM IR (ironbird_kernel_step_n).
 *
 * The kernel works on doubles; FMI 3 types the variables (IB_INPUT_TYPES / IB_OUTPUT_TYPES):
 *   IB_T_FLOAT64  continuous signals, the parameter
 *   IB_T_INT32    whole-valued inputs with more than two values (mode, selectors), the discrete
 *                 outputs (friction_mode) and the status word
 *   IB_T_BOOLEAN  two-valued inputs (brake_release, tts_onset): false = 0.0, true = 1.0
 * An Int32 or Boolean value is converted exactly to the double the kernel reads, and a whole
 * output double back to Int32, so that the results equal the FMI 2.0 export's bit for bit.
 * Each value reference has one type: a getter or setter of another type is refused.
 *
 * Value references (as for FMI 2.0): IB_VR_INPUT0 + i input i, IB_VR_OUTPUT0 + i output i,
 * IB_VR_PARAM0 + k exported parameter k (fixed: applied at fmi3ExitInitializationMode), and
 * IB_VR_TIME the independent variable time (read-only).
 * fmi3DoStep runs h * step_rate kernel steps with the inputs held and allocates nothing.
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "ironbird_fmu_config.h"

#define IB_FMI "fmi3"
#include "ib_fmu_common.h"

#define IB_T_FLOAT64 0
#define IB_T_INT32 1
#define IB_T_BOOLEAN 2

static const unsigned char ib_input_type[IB_N_INPUTS] = IB_INPUT_TYPES;
static const unsigned char ib_output_type[IB_N_OUTPUTS] = IB_OUTPUT_TYPES;
static const char *const ib_type_name[3] = {"Float64", "Int32", "Boolean"};

typedef struct {
    ib_model m; /* the kernel arrays, time and life-cycle state (ib_fmu_common.h) */
    int logging_on;
    int scheduled; /* instantiated for Scheduled Execution (fmi3ActivateModelPartition) */
    char instance_name[128];
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
} ib_instance;

static void ib_log(ib_instance *inst, fmi3Status status, const char *category, const char *msg)
{
    if (inst == NULL || inst->log == NULL)
        return;
    if (status == fmi3OK && !inst->logging_on)
        return;
    inst->log(inst->env, status, category, msg);
}

static int ib_allowed(ib_instance *inst, const char *fn, int states)
{
    char msg[160];
    if (inst == NULL)
        return 0;
    if (ib_model_allowed(&inst->m, fn, states, msg, sizeof msg))
        return 1;
    ib_log(inst, fmi3Error, "logStatusError", msg);
    return 0;
}

/* the type of value reference r, -1 if there is no such variable; *slot its value's address */
static int ib_lookup(ib_instance *inst, fmi3ValueReference r, double **slot, int *is_input)
{
    *is_input = 0;
    if (r - IB_VR_OUTPUT0 < IB_N_OUTPUTS) {
        *slot = &inst->m.y[r - IB_VR_OUTPUT0];
        return ib_output_type[r - IB_VR_OUTPUT0];
    }
    if (r - IB_VR_INPUT0 < IB_N_INPUTS) {
        *slot = &inst->m.u[r - IB_VR_INPUT0];
        *is_input = 1;
        return ib_input_type[r - IB_VR_INPUT0];
    }
    if (r - IB_VR_PARAM0 < IB_N_PARAMS) {
        *slot = &inst->m.p[r - IB_VR_PARAM0];
        return IB_T_FLOAT64;
    }
    if (r == IB_VR_TIME) { /* the independent variable: read-only (ib_set_slot refuses it) */
        *slot = &inst->m.time;
        return IB_T_FLOAT64;
    }
    return -1;
}

static fmi3Status ib_bad_vr(ib_instance *inst, const char *fn, fmi3ValueReference r, int type,
                            int want)
{
    char msg[200];
    if (type < 0)
        snprintf(msg, sizeof msg, "%s: unknown value reference %u", fn, (unsigned)r);
    else
        snprintf(msg, sizeof msg, "%s: value reference %u is a %s variable, not %s", fn,
                 (unsigned)r, ib_type_name[type], ib_type_name[want]);
    ib_log(inst, fmi3Error, "logStatusError", msg);
    return fmi3Error;
}

/* ---- inquiry and logging ------------------------------------------------------------------- */
const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    ib_instance *inst = (ib_instance *)instance;
    (void)nCategories;
    (void)categories;
    if (inst == NULL)
        return fmi3Error;
    inst->logging_on = loggingOn ? 1 : 0;
    return fmi3OK;
}

/* ---- creation and destruction -------------------------------------------------------------- */
fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible;
    (void)loggingOn;
    if (logMessage != NULL)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateModelExchange: this FMU supports co-simulation only");
    return NULL;
}

static ib_instance *ib_new(fmi3String instanceName, fmi3Boolean loggingOn,
                           fmi3InstanceEnvironment instanceEnvironment,
                           fmi3LogMessageCallback logMessage, int scheduled)
{
    ib_instance *inst = (ib_instance *)calloc(1, sizeof(ib_instance));
    if (inst == NULL)
        return NULL;
    inst->env = instanceEnvironment;
    inst->log = logMessage;
    inst->scheduled = scheduled;
    if (instanceName != NULL) {
        strncpy(inst->instance_name, instanceName, sizeof inst->instance_name - 1);
        inst->instance_name[sizeof inst->instance_name - 1] = '\0';
    }
    inst->logging_on = loggingOn ? 1 : 0;
    ib_model_reset(&inst->m);
    ib_log(inst, fmi3OK, "logAll", scheduled ? "fmi3InstantiateScheduledExecution: " IB_MODEL_NAME
                                              : "fmi3InstantiateCoSimulation: " IB_MODEL_NAME);
    return inst;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)resourcePath; (void)visible; (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables; (void)intermediateUpdate;
    if (instantiationToken == NULL || strcmp(instantiationToken, IB_GUID) != 0 || eventModeUsed
        || nRequiredIntermediateVariables > 0) {
        if (logMessage != NULL)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       eventModeUsed ? "fmi3InstantiateCoSimulation: this FMU has no event mode "
                                       "(hasEventMode=\"false\")"
                       : nRequiredIntermediateVariables > 0
                           ? "fmi3InstantiateCoSimulation: no intermediate variable access"
                           : "fmi3InstantiateCoSimulation: instantiationToken does not match "
                             "this FMU's modelDescription.xml (" IB_GUID ")");
        return NULL;
    }
    return (fmi3Instance)ib_new(instanceName, loggingOn, instanceEnvironment, logMessage, 0);
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption)
{
    /* one input clock and no clock raised by the FMU: clockUpdate and the preemption locks are
     * never called */
    (void)resourcePath; (void)visible; (void)clockUpdate; (void)lockPreemption;
    (void)unlockPreemption;
    if (!IB_SCHEDULED || instantiationToken == NULL || strcmp(instantiationToken, IB_GUID) != 0) {
        if (logMessage != NULL)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       !IB_SCHEDULED ? "fmi3InstantiateScheduledExecution: this FMU was exported "
                                       "for co-simulation only (export-fmu --fmi 3 --scheduled "
                                       "adds Scheduled Execution)"
                                     : "fmi3InstantiateScheduledExecution: instantiationToken "
                                       "does not match this FMU's modelDescription.xml (" IB_GUID
                                       ")");
        return NULL;
    }
    return (fmi3Instance)ib_new(instanceName, loggingOn, instanceEnvironment, logMessage, 1);
}

void fmi3FreeInstance(fmi3Instance instance)
{
    free(instance);
}

/* ---- initialization, termination ----------------------------------------------------------- */
fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    ib_instance *inst = (ib_instance *)instance;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (!ib_allowed(inst, "fmi3EnterInitializationMode", IB_INSTANTIATED))
        return fmi3Error;
    inst->m.time = startTime;
    inst->m.state = IB_INITIALIZATION;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    ib_instance *inst = (ib_instance *)instance;
    if (!ib_allowed(inst, "fmi3ExitInitializationMode", IB_INITIALIZATION))
        return fmi3Error;
    ib_apply_parameters(inst->m.c, inst->m.p);
    inst->m.state = IB_STEPPING;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    ib_instance *inst = (ib_instance *)instance;
    if (!ib_allowed(inst, "fmi3Terminate", IB_STEPPING | IB_ERROR))
        return fmi3Error;
    inst->m.state = IB_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    ib_instance *inst = (ib_instance *)instance;
    if (inst == NULL)
        return fmi3Error;
    ib_model_reset(&inst->m);
    return fmi3OK;
}

/* ---- the three types of this FMU ------------------------------------------------------------ */
#define IB_CHECK_ARRAYS(fn)                                                                    \
    do {                                                                                       \
        if (nValueReferences != nValues) {                                                     \
            ib_log(inst, fmi3Error, "logStatusError",                                          \
                   fn ": nValues must equal nValueReferences (scalar variables only)");        \
            return fmi3Error;                                                                  \
        }                                                                                      \
        if (nValues > 0 && (valueReferences == NULL || values == NULL))                        \
            return fmi3Error;                                                                  \
    } while (0)

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues)
{
    ib_instance *inst = (ib_instance *)instance;
    size_t i;
    if (inst == NULL)
        return fmi3Error;
    IB_CHECK_ARRAYS("fmi3GetFloat64");
    for (i = 0; i < nValues; i++) {
        fmi3ValueReference r = valueReferences[i];
        /* unsigned differences: one compare per range, as in fmi2GetReal */
        if (r - IB_VR_OUTPUT0 < IB_N_OUTPUTS && ib_output_type[r - IB_VR_OUTPUT0] == IB_T_FLOAT64)
            values[i] = inst->m.y[r - IB_VR_OUTPUT0];
        else {
            double *slot;
            int in, t = ib_lookup(inst, r, &slot, &in);
            if (t != IB_T_FLOAT64)
                return ib_bad_vr(inst, "fmi3GetFloat64", r, t, IB_T_FLOAT64);
            values[i] = *slot;
        }
    }
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Int32 values[], size_t nValues)
{
    ib_instance *inst = (ib_instance *)instance;
    size_t i;
    if (inst == NULL)
        return fmi3Error;
    IB_CHECK_ARRAYS("fmi3GetInt32");
    for (i = 0; i < nValues; i++) {
        double *slot, v;
        int in, t = ib_lookup(inst, valueReferences[i], &slot, &in);
        if (t != IB_T_INT32)
            return ib_bad_vr(inst, "fmi3GetInt32", valueReferences[i], t, IB_T_INT32);
        v = *slot;
        /* whole values by construction (the kernel's discrete outputs, the status word) */
        values[i] = v >= 2147483647.0 ? 2147483647 : v <= -2147483648.0 ? (-2147483647 - 1)
                  : v == v ? (fmi3Int32)v : 0;
    }
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Boolean values[], size_t nValues)
{
    ib_instance *inst = (ib_instance *)instance;
    size_t i;
    if (inst == NULL)
        return fmi3Error;
    IB_CHECK_ARRAYS("fmi3GetBoolean");
    for (i = 0; i < nValues; i++) {
        double *slot;
        int in, t = ib_lookup(inst, valueReferences[i], &slot, &in);
        if (t != IB_T_BOOLEAN)
            return ib_bad_vr(inst, "fmi3GetBoolean", valueReferences[i], t, IB_T_BOOLEAN);
        values[i] = *slot != 0.0 ? fmi3True : fmi3False;
    }
    return fmi3OK;
}

/* the checks of a set: an input, or the parameter before fmi3ExitInitializationMode (range) */
static fmi3Status ib_set_slot(ib_instance *inst, const char *fn, fmi3ValueReference r, int want,
                              double value)
{
    double *slot;
    int in, t = ib_lookup(inst, r, &slot, &in);
    char msg[200];
    if (t != want)
        return ib_bad_vr(inst, fn, r, t, want);
    if (in) {
        /* out-of-range and non-finite inputs are clamped / held by the kernel and counted */
        *slot = value;
        return fmi3OK;
    }
    if (r - IB_VR_PARAM0 < IB_N_PARAMS) {
        if (ib_model_set_parameter(&inst->m, r - IB_VR_PARAM0, value, fn, msg, sizeof msg))
            return fmi3OK;
        ib_log(inst, fmi3Error, "logStatusError", msg);
        return fmi3Error;
    }
    snprintf(msg, sizeof msg, "%s: value reference %u is not an input or a parameter", fn,
             (unsigned)r);
    ib_log(inst, fmi3Error, "logStatusError", msg);
    return fmi3Error;
}

#define IB_SETTABLE (IB_INSTANTIATED | IB_INITIALIZATION | IB_STEPPING)

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues)
{
    ib_instance *inst = (ib_instance *)instance;
    size_t i;
    if (!ib_allowed(inst, "fmi3SetFloat64", IB_SETTABLE))
        return fmi3Error;
    IB_CHECK_ARRAYS("fmi3SetFloat64");
    for (i = 0; i < nValues; i++) {
        fmi3ValueReference r = valueReferences[i];
        if (r - IB_VR_INPUT0 < IB_N_INPUTS && ib_input_type[r - IB_VR_INPUT0] == IB_T_FLOAT64)
            inst->m.u[r - IB_VR_INPUT0] = values[i];
        else if (ib_set_slot(inst, "fmi3SetFloat64", r, IB_T_FLOAT64, values[i]) != fmi3OK)
            return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Int32 values[], size_t nValues)
{
    ib_instance *inst = (ib_instance *)instance;
    size_t i;
    if (!ib_allowed(inst, "fmi3SetInt32", IB_SETTABLE))
        return fmi3Error;
    IB_CHECK_ARRAYS("fmi3SetInt32");
    for (i = 0; i < nValues; i++)
        if (ib_set_slot(inst, "fmi3SetInt32", valueReferences[i], IB_T_INT32, (double)values[i])
            != fmi3OK)
            return fmi3Error;
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Boolean values[], size_t nValues)
{
    ib_instance *inst = (ib_instance *)instance;
    size_t i;
    if (!ib_allowed(inst, "fmi3SetBoolean", IB_SETTABLE))
        return fmi3Error;
    IB_CHECK_ARRAYS("fmi3SetBoolean");
    for (i = 0; i < nValues; i++)
        if (ib_set_slot(inst, "fmi3SetBoolean", valueReferences[i], IB_T_BOOLEAN,
                        values[i] ? 1.0 : 0.0) != fmi3OK)
            return fmi3Error;
    return fmi3OK;
}

/* ---- types this FMU has no variable of: only empty requests succeed ---------------------- */
static fmi3Status ib_no_variables(fmi3Instance instance, const char *fn, size_t n)
{
    char msg[160];
    if (n == 0)
        return fmi3OK;
    snprintf(msg, sizeof msg, "%s: this FMU has Float64, Int32 and Boolean variables only", fn);
    ib_log((ib_instance *)instance, fmi3Error, "logStatusError", msg);
    return fmi3Error;
}

#define IB_NO_GET(T, CT)                                                                      \
    fmi3Status fmi3Get##T(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,    \
                          CT values[], size_t nValues)                                         \
    {                                                                                          \
        (void)vr; (void)values; (void)nValues;                                                 \
        return ib_no_variables(instance, "fmi3Get" #T, nvr);                                   \
    }
#define IB_NO_SET(T, CT)                                                                      \
    fmi3Status fmi3Set##T(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,    \
                          const CT values[], size_t nValues)                                   \
    {                                                                                          \
        (void)vr; (void)values; (void)nValues;                                                 \
        return ib_no_variables(instance, "fmi3Set" #T, nvr);                                   \
    }
IB_NO_GET(Float32, fmi3Float32)
IB_NO_GET(Int8, fmi3Int8)
IB_NO_GET(UInt8, fmi3UInt8)
IB_NO_GET(Int16, fmi3Int16)
IB_NO_GET(UInt16, fmi3UInt16)
IB_NO_GET(UInt32, fmi3UInt32)
IB_NO_GET(Int64, fmi3Int64)
IB_NO_GET(UInt64, fmi3UInt64)
IB_NO_GET(String, fmi3String)
IB_NO_SET(Float32, fmi3Float32)
IB_NO_SET(Int8, fmi3Int8)
IB_NO_SET(UInt8, fmi3UInt8)
IB_NO_SET(Int16, fmi3Int16)
IB_NO_SET(UInt16, fmi3UInt16)
IB_NO_SET(UInt32, fmi3UInt32)
IB_NO_SET(Int64, fmi3Int64)
IB_NO_SET(UInt64, fmi3UInt64)
IB_NO_SET(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    return ib_no_variables(instance, "fmi3GetBinary", nvr);
}
fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    return ib_no_variables(instance, "fmi3SetBinary", nvr);
}
fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[])
{
    (void)vr; (void)values;
    return ib_no_variables(instance, "fmi3GetClock", nvr);
}
fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[])
{
    (void)vr; (void)values;
    return ib_no_variables(instance, "fmi3SetClock", nvr);
}

/* ---- variable dependencies: no output depends on an input at a communication point ------- */
fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance,
                                               fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    ib_instance *inst = (ib_instance *)instance;
    if (inst == NULL || nDependencies == NULL)
        return fmi3Error;
    if (valueReference - IB_VR_OUTPUT0 < IB_N_OUTPUTS) {
        *nDependencies = 0;
        return fmi3OK;
    }
    return ib_bad_vr(inst, "fmi3GetNumberOfVariableDependencies", valueReference, -1, 0);
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    ib_instance *inst = (ib_instance *)instance;
    (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    if (inst == NULL)
        return fmi3Error;
    if (dependent - IB_VR_OUTPUT0 < IB_N_OUTPUTS && nDependencies == 0)
        return fmi3OK;
    return ib_bad_vr(inst, "fmi3GetVariableDependencies", dependent, -1, 0);
}

/* ---- unsupported optional features (capability flags false in modelDescription.xml) ------ */
static fmi3Status ib_unsupported(fmi3Instance instance, const char *fn)
{
    char msg[160];
    snprintf(msg, sizeof msg, "%s: not supported by this FMU", fn);
    ib_log((ib_instance *)instance, fmi3Error, "logStatusError", msg);
    return fmi3Error;
}

#define IB_UNSUPPORTED(name, args, uses)                                                      \
    fmi3Status name args                                                                       \
    {                                                                                          \
        uses;                                                                                  \
        return ib_unsupported(instance, #name);                                                \
    }

IB_UNSUPPORTED(fmi3EnterEventMode, (fmi3Instance instance), (void)0)
IB_UNSUPPORTED(fmi3GetFMUState, (fmi3Instance instance, fmi3FMUState *s), (void)s)
IB_UNSUPPORTED(fmi3SetFMUState, (fmi3Instance instance, fmi3FMUState s), (void)s)
IB_UNSUPPORTED(fmi3FreeFMUState, (fmi3Instance instance, fmi3FMUState *s), (void)s)
IB_UNSUPPORTED(fmi3SerializedFMUStateSize, (fmi3Instance instance, fmi3FMUState s, size_t *n),
               (void)s; (void)n)
IB_UNSUPPORTED(fmi3SerializeFMUState,
               (fmi3Instance instance, fmi3FMUState s, fmi3Byte b[], size_t n),
               (void)s; (void)b; (void)n)
IB_UNSUPPORTED(fmi3DeserializeFMUState,
               (fmi3Instance instance, const fmi3Byte b[], size_t n, fmi3FMUState *s),
               (void)s; (void)b; (void)n)
IB_UNSUPPORTED(fmi3GetDirectionalDerivative,
               (fmi3Instance instance, const fmi3ValueReference u[], size_t nu,
                const fmi3ValueReference k[], size_t nk, const fmi3Float64 seed[], size_t ns,
                fmi3Float64 sens[], size_t nsens),
               (void)u; (void)nu; (void)k; (void)nk; (void)seed; (void)ns; (void)sens;
               (void)nsens)
IB_UNSUPPORTED(fmi3GetAdjointDerivative,
               (fmi3Instance instance, const fmi3ValueReference u[], size_t nu,
                const fmi3ValueReference k[], size_t nk, const fmi3Float64 seed[], size_t ns,
                fmi3Float64 sens[], size_t nsens),
               (void)u; (void)nu; (void)k; (void)nk; (void)seed; (void)ns; (void)sens;
               (void)nsens)
IB_UNSUPPORTED(fmi3EnterConfigurationMode, (fmi3Instance instance), (void)0)
IB_UNSUPPORTED(fmi3ExitConfigurationMode, (fmi3Instance instance), (void)0)
IB_UNSUPPORTED(fmi3GetIntervalFraction,
               (fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                fmi3UInt64 c[], fmi3UInt64 r[], fmi3IntervalQualifier q[]),
               (void)vr; (void)n; (void)c; (void)r; (void)q)
IB_UNSUPPORTED(fmi3GetShiftDecimal,
               (fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3Float64 s[]),
               (void)vr; (void)n; (void)s)
IB_UNSUPPORTED(fmi3GetShiftFraction,
               (fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3UInt64 c[],
                fmi3UInt64 r[]),
               (void)vr; (void)n; (void)c; (void)r)
IB_UNSUPPORTED(fmi3SetIntervalDecimal,
               (fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                const fmi3Float64 iv[]),
               (void)vr; (void)n; (void)iv)
IB_UNSUPPORTED(fmi3SetIntervalFraction,
               (fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                const fmi3UInt64 c[], const fmi3UInt64 r[]),
               (void)vr; (void)n; (void)c; (void)r)
IB_UNSUPPORTED(fmi3SetShiftDecimal,
               (fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                const fmi3Float64 s[]),
               (void)vr; (void)n; (void)s)
IB_UNSUPPORTED(fmi3SetShiftFraction,
               (fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                const fmi3UInt64 c[], const fmi3UInt64 r[]),
               (void)vr; (void)n; (void)c; (void)r)
IB_UNSUPPORTED(fmi3EvaluateDiscreteStates, (fmi3Instance instance), (void)0)
IB_UNSUPPORTED(fmi3UpdateDiscreteStates,
               (fmi3Instance instance, fmi3Boolean *a, fmi3Boolean *b, fmi3Boolean *c,
                fmi3Boolean *d, fmi3Boolean *e, fmi3Float64 *f),
               (void)a; (void)b; (void)c; (void)d; (void)e; (void)f)
/* model exchange */
IB_UNSUPPORTED(fmi3EnterContinuousTimeMode, (fmi3Instance instance), (void)0)
IB_UNSUPPORTED(fmi3CompletedIntegratorStep,
               (fmi3Instance instance, fmi3Boolean p, fmi3Boolean *e, fmi3Boolean *t),
               (void)p; (void)e; (void)t)
IB_UNSUPPORTED(fmi3SetTime, (fmi3Instance instance, fmi3Float64 t), (void)t)
IB_UNSUPPORTED(fmi3SetContinuousStates,
               (fmi3Instance instance, const fmi3Float64 x[], size_t n), (void)x; (void)n)
IB_UNSUPPORTED(fmi3GetContinuousStateDerivatives,
               (fmi3Instance instance, fmi3Float64 x[], size_t n), (void)x; (void)n)
IB_UNSUPPORTED(fmi3GetEventIndicators, (fmi3Instance instance, fmi3Float64 x[], size_t n),
               (void)x; (void)n)
IB_UNSUPPORTED(fmi3GetContinuousStates, (fmi3Instance instance, fmi3Float64 x[], size_t n),
               (void)x; (void)n)
IB_UNSUPPORTED(fmi3GetNominalsOfContinuousStates,
               (fmi3Instance instance, fmi3Float64 x[], size_t n), (void)x; (void)n)
IB_UNSUPPORTED(fmi3GetNumberOfEventIndicators, (fmi3Instance instance, size_t *n), (void)n)
IB_UNSUPPORTED(fmi3GetNumberOfContinuousStates, (fmi3Instance instance, size_t *n), (void)n)
/* co-simulation: event mode and output derivatives */
IB_UNSUPPORTED(fmi3EnterStepMode, (fmi3Instance instance), (void)0)
IB_UNSUPPORTED(fmi3GetOutputDerivatives,
               (fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                const fmi3Int32 o[], fmi3Float64 v[], size_t nv),
               (void)vr; (void)n; (void)o; (void)v; (void)nv)
/* the interval of the frame clock (constant: the communication step) */
fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                                  fmi3Float64 iv[], fmi3IntervalQualifier q[])
{
    size_t i;
    if (instance == NULL || (n > 0 && (vr == NULL || iv == NULL || q == NULL)))
        return fmi3Error;
    for (i = 0; i < n; i++) {
        if (!IB_SCHEDULED || vr[i] != IB_VR_CLOCK)
            return ib_bad_vr((ib_instance *)instance, "fmi3GetIntervalDecimal", vr[i], -1, 0);
        iv[i] = IB_COMMUNICATION_STEP_S;
        q[i] = fmi3IntervalUnchanged;
    }
    return fmi3OK;
}

/* ---- stepping ------------------------------------------------------------------------------- */
fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    ib_instance *inst = (ib_instance *)instance;
    int64_t n;
    char msg[240];
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!ib_allowed(inst, "fmi3DoStep", IB_STEPPING))
        return fmi3Error;
    if (inst->scheduled) {
        ib_log(inst, fmi3Error, "logStatusError", "fmi3DoStep: a Scheduled Execution instance is "
               "stepped by fmi3ActivateModelPartition");
        return fmi3Error;
    }
    if (eventHandlingNeeded != NULL)
        *eventHandlingNeeded = fmi3False;
    if (terminateSimulation != NULL)
        *terminateSimulation = fmi3False;
    if (earlyReturn != NULL)
        *earlyReturn = fmi3False;
    if (lastSuccessfulTime != NULL)
        *lastSuccessfulTime = inst->m.time;
    if (!ib_model_steps(communicationStepSize, "fmi3DoStep", &n, msg, sizeof msg)
        || !ib_model_run(&inst->m, n, "fmi3DoStep", msg, sizeof msg)) {
        ib_log(inst, fmi3Error, "logStatusError", msg);
        return fmi3Error;
    }
    inst->m.time = currentCommunicationPoint + communicationStepSize;
    if (lastSuccessfulTime != NULL)
        *lastSuccessfulTime = inst->m.time;
    return fmi3OK;
}

/* ---- Scheduled Execution: the frame clock's model partition ----------------------------------- */
fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    ib_instance *inst = (ib_instance *)instance;
    char msg[200];
    if (!ib_allowed(inst, "fmi3ActivateModelPartition", IB_STEPPING))
        return fmi3Error;
    if (!inst->scheduled || clockReference != IB_VR_CLOCK) {
        snprintf(msg, sizeof msg, "fmi3ActivateModelPartition: %s (clock %u)",
                 inst->scheduled ? "not an input clock of this FMU; its clock is frame_clock"
                                 : "the instance was made for co-simulation",
                 (unsigned)clockReference);
        ib_log(inst, fmi3Error, "logStatusError", msg);
        return fmi3Error;
    }
    /* one frame: the communication step's kernel steps with the inputs held, as fmi3DoStep */
    if (!ib_model_run(&inst->m, (int64_t)IB_N_SUB, "fmi3ActivateModelPartition", msg, sizeof msg)) {
        ib_log(inst, fmi3Error, "logStatusError", msg);
        return fmi3Error;
    }
    inst->m.time = activationTime + IB_COMMUNICATION_STEP_S;
    return fmi3OK;
}
