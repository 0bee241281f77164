/* A minimal FMI 2.0 co-simulation host for an ironbird FMU's shared library (tests, benchmark).
 *
 *   fmi2_host LIBRARY GUID RESOURCE_URI STEPS STEP_S [bench REPEATS | trace FILE]
 *
 * Check mode (default): instance A alone runs STEPS doSteps of STEP_S with a position command
 * step; then A is reset and run again interleaved with a second instance B driven differently;
 * A's outputs must be the same bit for bit (instances are independent), B's must differ.
 * Prints one JSON line; exit 0 on success, 1 on an FMI error, 2 on bad use, 3 if the instances
 * interfere.
 * Bench mode: REPEATS runs of STEPS doSteps on one instance, each from fmi2Reset (one more run
 * first warms the caches up); prints the mean and the best
 * nanoseconds per doStep (clock_gettime CLOCK_MONOTONIC).
 * Trace mode: one instance runs STEPS doSteps with the bench's command and writes every output
 * after every doStep to FILE (N_OUT little-endian doubles per doStep): the Linux and the Windows
 * binary (this host built with MinGW-w64, run under Wine) are compared from these files.
 * Value references: inputs 0.., outputs 1000.. (ironbird.fmu.exporter).
 * Builds on Linux (dlopen) and, with MinGW-w64, on Windows (LoadLibrary): fmu_host_os.h.
 */
#include "fmu_host_os.h"

#include "fmi2Functions.h"

/* set by ironbird.fmu.build.compile_host from the layout (-D); these defaults are layout 0.1 */
#ifndef VR_POSITION_CMD
#define VR_POSITION_CMD 1u
#endif
#ifndef VR_OUT0
#define VR_OUT0 1000u
#endif
#ifndef N_OUT
#define N_OUT 39
#endif

typedef struct {
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter_init;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;
    fmi2TerminateTYPE *terminate;
    fmi2ResetTYPE *reset;
} api;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    va_list ap;
    (void)env;
    fprintf(stderr, "[%s %d %s] ", name ? name : "?", (int)status, category ? category : "");
    va_start(ap, message);
    vfprintf(stderr, message, ap);
    va_end(ap);
    fputc('\n', stderr);
}


#define CHECK(call)                                                               \
    do {                                                                          \
        if ((call) != fmi2OK) {                                                   \
            fprintf(stderr, "FMI call failed: %s (line %d)\n", #call, __LINE__); \
            exit(1);                                                              \
        }                                                                         \
    } while (0)

static fmi2Component start(const api *f, const char *name, const char *guid, const char *uri,
                           const fmi2CallbackFunctions *cb)
{
    fmi2Component c = f->instantiate(name, fmi2CoSimulation, guid, uri, cb, fmi2False, fmi2False);
    if (c == NULL) {
        fprintf(stderr, "fmi2Instantiate failed\n");
        exit(1);
    }
    CHECK(f->setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CHECK(f->enter_init(c));
    CHECK(f->exit_init(c));
    return c;
}

/* position command of instance A (1 mm, from 10 ms 1.5 mm) and B (-2 mm) at step k */
static double command(int which, long k, double h)
{
    double t = k * h;
    return which == 0 ? (t >= 0.01 ? 0.0015 : 0.001) : -0.002;
}


int main(int argc, char **argv)
{
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2ValueReference vin = VR_POSITION_CMD;
    fmi2ValueReference vout[N_OUT];
    double ya[N_OUT], ya2[N_OUT], yb[N_OUT];
    api f;
    ib_lib lib;
    long steps, k;
    double h;
    int i;
    if (argc < 6) {
        fprintf(stderr, "usage: %s LIBRARY GUID RESOURCE_URI STEPS STEP_S [bench REPEATS | "
                "trace FILE]\n",
                argv[0]);
        return 2;
    }
    steps = strtol(argv[4], NULL, 10);
    h = strtod(argv[5], NULL);
    lib = lib_open(argv[1]);
    f.instantiate = (fmi2InstantiateTYPE *)sym(lib, "fmi2Instantiate");
    f.free_instance = (fmi2FreeInstanceTYPE *)sym(lib, "fmi2FreeInstance");
    f.setup = (fmi2SetupExperimentTYPE *)sym(lib, "fmi2SetupExperiment");
    f.enter_init = (fmi2EnterInitializationModeTYPE *)sym(lib, "fmi2EnterInitializationMode");
    f.exit_init = (fmi2ExitInitializationModeTYPE *)sym(lib, "fmi2ExitInitializationMode");
    f.set_real = (fmi2SetRealTYPE *)sym(lib, "fmi2SetReal");
    f.get_real = (fmi2GetRealTYPE *)sym(lib, "fmi2GetReal");
    f.do_step = (fmi2DoStepTYPE *)sym(lib, "fmi2DoStep");
    f.terminate = (fmi2TerminateTYPE *)sym(lib, "fmi2Terminate");
    f.reset = (fmi2ResetTYPE *)sym(lib, "fmi2Reset");
    for (i = 0; i < N_OUT; i++)
        vout[i] = VR_OUT0 + (fmi2ValueReference)i;

    if (argc >= 8 && strcmp(argv[6], "trace") == 0) {
        FILE *out = fopen(argv[7], "wb");
        fmi2Component a = start(&f, "trace", argv[2], argv[3], &cb);
        if (out == NULL) {
            fprintf(stderr, "cannot write %s\n", argv[7]);
            return 2;
        }
        for (k = 0; k < steps; k++) {
            double x = TRACE_COMMAND(k);
            CHECK(f.set_real(a, &vin, 1, &x));
            CHECK(f.do_step(a, k * h, h, fmi2True));
            CHECK(f.get_real(a, vout, N_OUT, ya));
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
        fmi2Component a = start(&f, "bench", argv[2], argv[3], &cb);
        for (r = 0; r <= repeats; r++) {          /* run 0 warms the caches up */
            double t0, dt;
            CHECK(f.reset(a));                    /* every run from the initial state */
            CHECK(f.setup(a, fmi2False, 0.0, 0.0, fmi2False, 0.0));
            CHECK(f.enter_init(a));
            CHECK(f.exit_init(a));
            t0 = now_ns();
            for (k = 0; k < steps; k++) {
                x = TRACE_COMMAND(k);
                if (f.set_real(a, &vin, 1, &x) != fmi2OK || f.do_step(a, k * h, h, fmi2True)
                    != fmi2OK || f.get_real(a, vout, N_OUT, ya) != fmi2OK) {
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

    /* check mode: A alone */
    {
        fmi2Component a = start(&f, "A", argv[2], argv[3], &cb), b;
        for (k = 0; k < steps; k++) {
            double x = command(0, k, h);
            CHECK(f.set_real(a, &vin, 1, &x));
            CHECK(f.do_step(a, k * h, h, fmi2True));
        }
        CHECK(f.get_real(a, vout, N_OUT, ya));
        /* A again after fmi2Reset, interleaved with B */
        CHECK(f.reset(a));
        CHECK(f.setup(a, fmi2False, 0.0, 0.0, fmi2False, 0.0));
        CHECK(f.enter_init(a));
        CHECK(f.exit_init(a));
        b = start(&f, "B", argv[2], argv[3], &cb);
        for (k = 0; k < steps; k++) {
            double xa = command(0, k, h), xb = command(1, k, h);
            CHECK(f.set_real(b, &vin, 1, &xb));
            CHECK(f.set_real(a, &vin, 1, &xa));
            CHECK(f.do_step(b, k * h, h, fmi2True));
            CHECK(f.do_step(a, k * h, h, fmi2True));
        }
        CHECK(f.get_real(a, vout, N_OUT, ya2));
        CHECK(f.get_real(b, vout, N_OUT, yb));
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
