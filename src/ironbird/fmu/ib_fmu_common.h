/* The FMI-version-neutral part of the ironbird FMU wrappers (fmi2_wrapper.c, fmi3_wrapper.c).
 *
 * Each wrapper defines IB_FMI (its function prefix: "fmi2" or "fmi3") and includes this header
 * after its fmiXFunctions.h and the generated ironbird_fmu_config.h.  What is here knows nothing
 * of an FMI version's types or callbacks: the kernel's arrays and the instance's life-cycle state
 * (ib_model), and the checks and calls that both standards make the same way.  Each check writes
 * its message into the caller's buffer and returns 0 on a refusal; the wrapper logs it through
 * its own callback with its own status type.
 *
 * Nothing here allocates; ib_model_run calls nothing but the kernel.
 */
#ifndef IRONBIRD_FMU_COMMON_H
#define IRONBIRD_FMU_COMMON_H

#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#ifndef IB_FMI
#error "define IB_FMI (the FMI function prefix, \"fmi2\" or \"fmi3\") before including ib_fmu_common.h"
#endif

/* the life-cycle states of the FMI standards' state machines, as bits (ib_model_allowed) */
typedef enum {
    IB_INSTANTIATED = 1,
    IB_INITIALIZATION = 2,
    IB_STEPPING = 4,
    IB_TERMINATED = 8,
    IB_ERROR = 16
} ib_state;

/* the kernel's flat arrays (contiguous, each 8-byte aligned), the exported parameters and time */
typedef struct {
    double x[IB_N_STATES];
    int64_t ks[IB_N_KSTATES];
    double u[IB_N_INPUTS];
    double c[IB_N_COEFFS];
    int64_t fl[IB_N_FLAGS];
    double y[IB_N_OUTPUTS];
    double p[IB_N_PARAMS_ALLOC];
    double time;
    ib_state state;
} ib_model;

/* the state after instantiation: baked initial state, start values, coefficients */
static void ib_model_reset(ib_model *m)
{
    memcpy(m->x, ib_x0, sizeof m->x);
    memcpy(m->ks, ib_ks0, sizeof m->ks);
    memcpy(m->u, ib_u0, sizeof m->u);
    memcpy(m->c, ib_coefficients, sizeof m->c);
    memcpy(m->fl, ib_flags, sizeof m->fl);
    memset(m->y, 0, sizeof m->y);
    memcpy(m->p, ib_p0, sizeof m->p);
    m->time = 0.0;
    m->state = IB_INSTANTIATED;
}

/* 1 if function fn may be called in the model's state (one of the bits of states) */
static int ib_model_allowed(const ib_model *m, const char *fn, int states, char *msg, size_t len)
{
    if (m->state & states)
        return 1;
    snprintf(msg, len, "%s: not allowed in the current state (%d)", fn, (int)m->state);
    return 0;
}

/* set exported parameter k: only before ExitInitializationMode, inside its schema range */
static int ib_model_set_parameter(ib_model *m, size_t k, double value, const char *fn, char *msg,
                                  size_t len)
{
    if (m->state == IB_STEPPING) {
        snprintf(msg, len, "%s: parameter %s is fixed: set it before " IB_FMI
                 "ExitInitializationMode", fn, ib_param_names[k]);
        return 0;
    }
    if (!(value >= ib_param_min[k] && value <= ib_param_max[k])) {
        snprintf(msg, len, "%s: %s: out of range; got %g; allowed: [%g, %g]", fn,
                 ib_param_names[k], value, ib_param_min[k], ib_param_max[k]);
        return 0;
    }
    m->p[k] = value;
    return 1;
}

/* the kernel steps *n in a communication step of h [s]: a whole number 1 ... IB_MAX_STEPS_PER_CALL
 * of model steps (to 1e-6 of a step per step), else a refusal naming the allowed values */
static int ib_model_steps(double h, const char *fn, int64_t *n, char *msg, size_t len)
{
    double steps = h * IB_STEP_RATE_HZ;
    *n = (steps >= 0.5 && steps < IB_MAX_STEPS_PER_CALL + 0.5) ? (int64_t)llround(steps) : 0;
    if (*n >= 1 && fabs(steps - (double)*n) <= 1e-6 * (double)*n)
        return 1;
    snprintf(msg, len, "%s: communication step %.17g s is not a whole multiple of the model step "
             "1/%.0f s; allowed: k/%.0f s, k = 1 ... %d (exported for %.17g s = %d steps)", fn, h,
             IB_STEP_RATE_HZ, IB_STEP_RATE_HZ, IB_MAX_STEPS_PER_CALL, IB_COMMUNICATION_STEP_S,
             IB_N_SUB);
    return 0;
}

/* n kernel steps with the inputs held; a kernel status (a defect: it raises nothing by
 * construction) puts the model in IB_ERROR */
static int ib_model_run(ib_model *m, int64_t n, const char *fn, char *msg, size_t len)
{
    void *retptr = NULL;
    void *excinfo = NULL;
    int32_t rc = ironbird_kernel_step_n(&retptr, &excinfo, m->x, m->ks, m->u, m->c, m->fl, m->y, n);
    if (rc == IB_STATUS_OK || rc == IB_STATUS_NONE)
        return 1;
    snprintf(msg, len, "%s: the kernel returned status %d", fn, (int)rc);
    m->state = IB_ERROR;
    return 0;
}

#endif /* IRONBIRD_FMU_COMMON_H */
