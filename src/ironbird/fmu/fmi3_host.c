/* A minimal FMI 3.0 co-simulation host for an ironbird FMU's shared library (tests, benchmark):
 * the FMI 3.0 twin of fmi2_host.c, with the same modes and output.
 *
 *   fmi3_host LIBRARY TOKEN RESOURCE_PATH STEPS STEP_S [bench REPEATS | trace FILE]
 *
 * Check mode (default): instance A alone runs STEPS doSteps of STEP_S with a position command
 * step; then A is reset and run again interleaved with a second instance B driven differently;
 * A's outputs must be the same bit for bit, B's must differ.  Prints one JSON line; exit 0 on
 * success, 1 on an FMI error, 2 on bad use, 3 if the instances interfere.
 * Bench mode: REPEATS runs of STEPS doSteps (fmi3SetFloat64 + fmi3DoStep + all outputs read),
 * each from fmi3Reset, after one warm-up run; prints mean and best ns per doStep.
 * Trace mode: one instance, the bench's command, every output after every doStep written to
 * FILE as N_OUT doubles (the Int32 outputs converted exactly), as fmi2_host.c does: the FMI 3
 * and FMI 2 traces of one model are equal bit for bit.
 * The typed variables: before the run the host sets brake_release (Boolean, true) and mode
 * (Int32, 0 = position) to their start values through the typed setters, reads the outputs
 * whose type is Int32 (OUT_TYPES, from ironbird.fmu.exporter.fmi3_types) with fmi3GetInt32 and
 * the others with fmi3GetFloat64.
 */
#include "fmu_host_os.h"

#include "fmi3Functions.h"

#ifndef VR_POSITION_CMD
#define VR_POSITION_CMD 1u
#endif
#ifndef VR_MODE
#define VR_MODE 0u
#endif
#ifndef VR_BRAKE_RELEASE
#define VR_BRAKE_RELEASE 4u
#endif
#ifndef VR_OUT0
#define VR_OUT0 1000u
#endif
#ifndef N_OUT
#define N_OUT 39
#endif

static const int out_types[N_OUT] = OUT_TYPES; /* 0 Float64, 1 Int32 */

typedef struct {
    fmi3InstantiateCoSimulationTYPE *instantiate;
    fmi3FreeInstanceTYPE *free_instance;
    fmi3EnterInitializationModeTYPE *enter_init;
    fmi3ExitInitializationModeTYPE *exit_init;
    fmi3SetFloat64TYPE *set_float64;
    fmi3GetFloat64TYPE *get_float64;
    fmi3SetInt32TYPE *set_int32;
    fmi3GetInt32TYPE *get_int32;
    fmi3SetBooleanTYPE *set_boolean;
    fmi3DoStepTYPE *do_step;
    fmi3TerminateTYPE *terminate;
    fmi3ResetTYPE *reset;
    fmi3ValueReference vr_f[N_OUT], vr_i[N_OUT];
    int idx_f[N_OUT], idx_i[N_OUT], nf, ni;
} api;

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                   fmi3String message)
{
    fprintf(stderr, "[%s %d %s] %s\n", env ? (const char *)env : "?", (int)status,
            category ? category : "", message ? message : "");
}

#define CHECK(call)                                                               \
    do {                                                                          \
        if ((call) != fmi3OK) {                                                   \
            fprintf(stderr, "FMI call failed: %s (line %d)\n", #call, __LINE__); \
            exit(1);                                                              \
        }                                                                         \
    } while (0)

static void init(const api *f, fmi3Instance c)
{
    fmi3ValueReference vb = VR_BRAKE_RELEASE, vm = VR_MODE;
    fmi3Boolean released = fmi3True;
    fmi3Int32 position_mode = 0;
    CHECK(f->enter_init(c, fmi3False, 0.0, 0.0, fmi3False, 0.0));
    CHECK(f->set_boolean(c, &vb, 1, &released, 1));
    CHECK(f->set_int32(c, &vm, 1, &position_mode, 1));
    CHECK(f->exit_init(c));
}

static fmi3Instance start(const api *f, const char *name, const char *token, const char *path)
{
    fmi3Instance c = f->instantiate(name, token, path, fmi3False, fmi3False, fmi3False, fmi3False,
                                    NULL, 0, (fmi3InstanceEnvironment)name, logger, NULL);
    if (c == NULL) {
        fprintf(stderr, "fmi3InstantiateCoSimulation failed\n");
        exit(1);
    }
    init(f, c);
    return c;
}

static int do_step(const api *f, fmi3Instance c, double t, double h)
{
    fmi3Boolean event, terminate, early;
    fmi3Float64 last;
    if (f->do_step(c, t, h, fmi3True, &event, &terminate, &early, &last) != fmi3OK)
        return 0;
    return !event && !terminate && !early && last == t + h;
}

/* all outputs in value-reference order, as doubles */
static int get_outputs(const api *f, fmi3Instance c, double *y)
{
    double yf[N_OUT];
    fmi3Int32 yi[N_OUT];
    int i;
    if (f->get_float64(c, f->vr_f, (size_t)f->nf, yf, (size_t)f->nf) != fmi3OK)
        return 0;
    if (f->ni > 0 && f->get_int32(c, f->vr_i, (size_t)f->ni, yi, (size_t)f->ni) != fmi3OK)
        return 0;
    for (i = 0; i < f->nf; i++)
        y[f->idx_f[i]] = yf[i];
    for (i = 0; i < f->ni; i++)
        y[f->idx_i[i]] = (double)yi[i];
    return 1;
}

static double command(int which, long k, double h)
{
    double t = k * h;
    return which == 0 ? (t >= 0.01 ? 0.0015 : 0.001) : -0.002;
}

int main(int argc, char **argv)
{
    fmi3ValueReference vin = VR_POSITION_CMD;
    double ya[N_OUT], ya2[N_OUT], yb[N_OUT];
    api f;
    ib_lib lib;
    long steps, k;
    double h;
    int i;
    if (argc < 6) {
        fprintf(stderr, "usage: %s LIBRARY TOKEN RESOURCE_PATH STEPS STEP_S [bench REPEATS | "
                "trace FILE]\n", argv[0]);
        return 2;
    }
    steps = strtol(argv[4], NULL, 10);
    h = strtod(argv[5], NULL);
    lib = lib_open(argv[1]);
    f.instantiate = (fmi3InstantiateCoSimulationTYPE *)sym(lib, "fmi3InstantiateCoSimulation");
    f.free_instance = (fmi3FreeInstanceTYPE *)sym(lib, "fmi3FreeInstance");
    f.enter_init = (fmi3EnterInitializationModeTYPE *)sym(lib, "fmi3EnterInitializationMode");
    f.exit_init = (fmi3ExitInitializationModeTYPE *)sym(lib, "fmi3ExitInitializationMode");
    f.set_float64 = (fmi3SetFloat64TYPE *)sym(lib, "fmi3SetFloat64");
    f.get_float64 = (fmi3GetFloat64TYPE *)sym(lib, "fmi3GetFloat64");
    f.set_int32 = (fmi3SetInt32TYPE *)sym(lib, "fmi3SetInt32");
    f.get_int32 = (fmi3GetInt32TYPE *)sym(lib, "fmi3GetInt32");
    f.set_boolean = (fmi3SetBooleanTYPE *)sym(lib, "fmi3SetBoolean");
    f.do_step = (fmi3DoStepTYPE *)sym(lib, "fmi3DoStep");
    f.terminate = (fmi3TerminateTYPE *)sym(lib, "fmi3Terminate");
    f.reset = (fmi3ResetTYPE *)sym(lib, "fmi3Reset");
    f.nf = f.ni = 0;
    for (i = 0; i < N_OUT; i++) {
        if (out_types[i] == 1) {
            f.vr_i[f.ni] = VR_OUT0 + (fmi3ValueReference)i;
            f.idx_i[f.ni++] = i;
        } else {
            f.vr_f[f.nf] = VR_OUT0 + (fmi3ValueReference)i;
            f.idx_f[f.nf++] = i;
        }
    }

    if (argc >= 8 && strcmp(argv[6], "trace") == 0) {
        FILE *out = fopen(argv[7], "wb");
        fmi3Instance a = start(&f, "trace", argv[2], argv[3]);
        if (out == NULL) {
            fprintf(stderr, "cannot write %s\n", argv[7]);
            return 2;
        }
        for (k = 0; k < steps; k++) {
            double x = TRACE_COMMAND(k);
            CHECK(f.set_float64(a, &vin, 1, &x, 1));
            if (!do_step(&f, a, k * h, h) || !get_outputs(&f, a, ya)) {
                fprintf(stderr, "FMI call failed at step %ld\n", k);
                return 1;
            }
            if (fwrite(ya, sizeof ya, 1, out) != 1) {
                fprintf(stderr, "cannot write %s\n", argv[7]);
                return 2;
            }
        }
        fclose(out);
        printf("{\"steps\": %ld, \"rod_position_m\": %.17g}\n", steps, ya[0]);
        CHECK(f.terminate(a));
        f.free_instance(a);
        lib_close(lib);
        return 0;
    }
    if (argc >= 8 && strcmp(argv[6], "bench") == 0) {
        long repeats = strtol(argv[7], NULL, 10), r;
        double best = 1e300, total = 0.0, x;
        fmi3Instance a = start(&f, "bench", argv[2], argv[3]);
        for (r = 0; r <= repeats; r++) { /* run 0 warms the caches up */
            double t0, dt;
            CHECK(f.reset(a));
            init(&f, a);
            t0 = now_ns();
            for (k = 0; k < steps; k++) {
                x = TRACE_COMMAND(k);
                if (f.set_float64(a, &vin, 1, &x, 1) != fmi3OK || !do_step(&f, a, k * h, h)
                    || !get_outputs(&f, a, ya)) {
                    fprintf(stderr, "FMI call failed at step %ld\n", k);
                    return 1;
                }
            }
            dt = (now_ns() - t0) / (double)steps;
            if (r > 0) {
                total += dt;
                if (dt < best)
                    best = dt;
            }
        }
        printf("{\"steps\": %ld, \"repeats\": %ld, \"mean_ns_per_do_step\": %.1f, "
               "\"min_ns_per_do_step\": %.1f, \"rod_position_m\": %.17g}\n",
               steps, repeats, total / (double)repeats, best, ya[0]);
        CHECK(f.terminate(a));
        f.free_instance(a);
        lib_close(lib);
        return 0;
    }

    {
        fmi3Instance a = start(&f, "A", argv[2], argv[3]), b;
        for (k = 0; k < steps; k++) {
            double x = command(0, k, h);
            CHECK(f.set_float64(a, &vin, 1, &x, 1));
            if (!do_step(&f, a, k * h, h))
                return 1;
        }
        if (!get_outputs(&f, a, ya))
            return 1;
        CHECK(f.reset(a));
        init(&f, a);
        b = start(&f, "B", argv[2], argv[3]);
        for (k = 0; k < steps; k++) {
            double xa = command(0, k, h), xb = command(1, k, h);
            CHECK(f.set_float64(b, &vin, 1, &xb, 1));
            CHECK(f.set_float64(a, &vin, 1, &xa, 1));
            if (!do_step(&f, b, k * h, h) || !do_step(&f, a, k * h, h))
                return 1;
        }
        if (!get_outputs(&f, a, ya2) || !get_outputs(&f, b, yb))
            return 1;
        CHECK(f.terminate(a));
        CHECK(f.terminate(b));
        f.free_instance(a);
        f.free_instance(b);
    }
    lib_close(lib);
    printf("{\"steps\": %ld, \"a_rod_position_m\": %.17g, \"b_rod_position_m\": %.17g, "
           "\"a_repeat_identical\": %s}\n", steps, ya[0], yb[0],
           memcmp(ya, ya2, sizeof ya) == 0 ? "true" : "false");
    if (memcmp(ya, ya2, sizeof ya) != 0 || memcmp(ya, yb, sizeof ya) == 0)
        return 3;
    return 0;
}
