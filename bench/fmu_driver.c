/*
 * fmu_driver.c - the smallest possible FMI 2.0 co-simulation master, used by
 * bench_fmu.py as the lower bound on what stepping an FMU can cost.
 *
 * It dlopens the FMU's shared library, instantiates it once, initialises it
 * and then loops  [fmi2SetReal(inputs)]  fmi2DoStep  fmi2GetReal(outputs)
 * with no allocation and no I/O inside the loop.  The wall time of the loop
 * is measured with clock_gettime(CLOCK_MONOTONIC).
 *
 * Usage:
 *   fmu_driver --lib BAT.so --model BAT --guid {...} --resources file:///...
 *              --seconds 3000 --dt 0.025
 *              --outputs 62,64,75 --stats 95,96
 *              --inputs 55=0,56=0,... [--set-inputs] [--replay FILE] [--params 4=0.48,...]
 *
 *   --outputs  value references read after every step
 *   --stats    value references of the "CVODE steps" and "CVODE RHS evaluations
 *              in the last doStep" outputs (read in the same fmi2GetReal call)
 *   --inputs   value reference = value pairs, written before every step with
 *              --set-inputs, the first one toggled by 1e-9 each step so that
 *              every step follows a changed input (without it the inputs keep
 *              their start values
 *              and fmi2SetReal is never called)
 *   --replay   a text file with one row of input values per step (in the order
 *              of --inputs), written before every step instead (recorded from a
 *              closed-loop episode by bench_fmu.py)
 *   --derivatives  value references whose first and second time derivatives
 *              follow the inputs in each --replay row (vr1', vr1'', vr2', ...),
 *              given by fmi2SetRealInputDerivatives after the inputs
 *   --params   value reference = value pairs set in initialization mode
 *
 * Prints one JSON object on stdout:
 *   {"wall_s": ..., "steps": ..., "time": ..., "mean_cvode_steps": ...,
 *    "mean_cvode_rhs_evals": ..., "final": [outputs after the last step]}
 * Exits non-zero (with a message on stderr) if any FMI call fails.
 *
 * Build:  cc -O2 -I<fmpy>/c-code fmu_driver.c -ldl -o fmu_driver
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

#define MAX_VARS 64

/* ---- callbacks ------------------------------------------------------------ */

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    (void)env;
    va_list ap;
    va_start(ap, message);
    printf("[%s] %d %s: ", instance ? instance : "?", (int)status, category ? category : "");
    vprintf(message, ap);
    printf("\n");
    va_end(ap);
}

static void *allocate(size_t n, size_t size) { return calloc(n, size); }

/* ---- helpers -------------------------------------------------------------- */

static void die(const char *what)
{
    fprintf(stderr, "fmu_driver: %s\n", what);
    exit(1);
}

static void *symbol(void *lib, const char *model, const char *name)
{
    void *f = dlsym(lib, name);
    if (!f) {  /* FMUs compiled with FMI2_FUNCTION_PREFIX export BAT_fmi2DoStep etc. */
        char prefixed[256];
        snprintf(prefixed, sizeof prefixed, "%s_%s", model, name);
        f = dlsym(lib, prefixed);
    }
    if (!f) {
        fprintf(stderr, "fmu_driver: %s not found in the shared library\n", name);
        exit(1);
    }
    return f;
}

/* "62,64,75" -> refs;  "55=0,59=0.606" -> refs and values */
static int parse_list(const char *text, fmi2ValueReference *refs, fmi2Real *values)
{
    int n = 0;
    const char *p = text;
    while (*p) {
        if (n == MAX_VARS)
            die("too many value references");
        char *end;
        refs[n] = (fmi2ValueReference)strtoul(p, &end, 10);
        if (end == p)
            die("malformed value reference list");
        p = end;
        if (values) {
            if (*p++ != '=')
                die("--inputs expects vr=value pairs");
            values[n] = strtod(p, &end);
            if (end == p)
                die("malformed input value");
            p = end;
        }
        n++;
        if (*p == ',')
            p++;
        else if (*p)
            die("malformed list (expected ',')");
    }
    return n;
}

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

#define CHECK(call) do { if ((call) > fmi2Warning) die(#call " failed"); } while (0)

/* ---- main ----------------------------------------------------------------- */

int main(int argc, char **argv)
{
    const char *lib_path = NULL, *model = "BAT", *guid = NULL, *resources = "";
    const char *outputs = "", *stats = NULL, *inputs = "", *replay = NULL, *params = "", *derivatives = "";
    double seconds = 3000.0, dt = 0.025;
    int set_inputs = 0;

    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--set-inputs")) { set_inputs = 1; continue; }
        if (!v) die("missing value after an option");
        if (!strcmp(a, "--lib")) lib_path = v;
        else if (!strcmp(a, "--model")) model = v;
        else if (!strcmp(a, "--guid")) guid = v;
        else if (!strcmp(a, "--resources")) resources = v;
        else if (!strcmp(a, "--seconds")) seconds = atof(v);
        else if (!strcmp(a, "--dt")) dt = atof(v);
        else if (!strcmp(a, "--outputs")) outputs = v;
        else if (!strcmp(a, "--stats")) stats = v;
        else if (!strcmp(a, "--inputs")) inputs = v;
        else if (!strcmp(a, "--replay")) replay = v;
        else if (!strcmp(a, "--params")) params = v;
        else if (!strcmp(a, "--derivatives")) derivatives = v;
        else die("unknown option");
        i++;
    }
    if (!lib_path || !guid || !stats)
        die("--lib, --guid and --stats are required");

    /* outputs first, then the two solver statistics, all in one fmi2GetReal */
    fmi2ValueReference out_vr[MAX_VARS + 2], in_vr[MAX_VARS];
    fmi2Real out[MAX_VARS + 2], in[MAX_VARS];
    const int n_out = parse_list(outputs, out_vr, NULL);
    if (parse_list(stats, out_vr + n_out, NULL) != 2)
        die("--stats expects exactly two value references");
    const int n_get = n_out + 2;
    const int n_in = parse_list(inputs, in_vr, in);
    fmi2ValueReference par_vr[MAX_VARS];
    fmi2Real par[MAX_VARS];
    const int n_par = parse_list(params, par_vr, par);
    fmi2ValueReference der_vr[2 * MAX_VARS];
    fmi2Integer der_order[2 * MAX_VARS];
    const int n_der_vars = parse_list(derivatives, der_vr, NULL);
    for (int i = n_der_vars - 1; i >= 0; i--) {  /* each value reference twice: orders 1 and 2 */
        der_vr[2 * i] = der_vr[2 * i + 1] = der_vr[i];
        der_order[2 * i] = 1;
        der_order[2 * i + 1] = 2;
    }
    const int n_der = 2 * n_der_vars, n_row = n_in + n_der;
    const long n_steps = (long)(seconds / dt + 0.5);
    fmi2Real *rows = NULL;
    if (n_der && !replay)
        die("--derivatives needs --replay");
    if (replay) {
        FILE *f = fopen(replay, "r");
        if (!f)
            die("cannot open the --replay file");
        rows = (fmi2Real *)malloc(sizeof(fmi2Real) * (size_t)(n_steps * n_row));
        for (long i = 0; i < n_steps * n_row; i++)
            if (fscanf(f, "%lf", &rows[i]) != 1)
                die("the --replay file has fewer rows than steps");
        fclose(f);
    }

    void *lib = dlopen(lib_path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "fmu_driver: %s\n", dlerror());
        return 1;
    }
    fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)symbol(lib, model, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)symbol(lib, model, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter_init =
        (fmi2EnterInitializationModeTYPE *)symbol(lib, model, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *exit_init =
        (fmi2ExitInitializationModeTYPE *)symbol(lib, model, "fmi2ExitInitializationMode");
    fmi2DoStepTYPE *do_step = (fmi2DoStepTYPE *)symbol(lib, model, "fmi2DoStep");
    fmi2GetRealTYPE *get_real = (fmi2GetRealTYPE *)symbol(lib, model, "fmi2GetReal");
    fmi2SetRealTYPE *set_real = (fmi2SetRealTYPE *)symbol(lib, model, "fmi2SetReal");
    fmi2SetRealInputDerivativesTYPE *set_derivatives =
        (fmi2SetRealInputDerivativesTYPE *)symbol(lib, model, "fmi2SetRealInputDerivatives");
    fmi2TerminateTYPE *terminate = (fmi2TerminateTYPE *)symbol(lib, model, "fmi2Terminate");
    fmi2FreeInstanceTYPE *free_instance = (fmi2FreeInstanceTYPE *)symbol(lib, model, "fmi2FreeInstance");

    const fmi2CallbackFunctions callbacks = {logger, allocate, free, NULL, NULL};
    fmi2Component c = instantiate("driver", fmi2CoSimulation, guid, resources, &callbacks, fmi2False, fmi2False);
    if (!c)
        die("fmi2Instantiate failed");
    CHECK(setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CHECK(enter_init(c));
    if (n_par)
        CHECK(set_real(c, par_vr, (size_t)n_par, par));
    CHECK(exit_init(c));

    double t = 0.0, sum_steps = 0.0, sum_rhs = 0.0;
    const double t0 = now();
    for (long k = 0; k < n_steps; k++) {
        if (rows) {
            CHECK(set_real(c, in_vr, (size_t)n_in, rows + k * n_row));
            if (n_der)
                CHECK(set_derivatives(c, der_vr, (size_t)n_der, der_order, rows + k * n_row + n_in));
        }
        else if (set_inputs) {
            /* a changed input is a discontinuity: the FMU restarts CVODE, as in a closed loop */
            in[0] += (k & 1) ? -1e-9 : 1e-9;
            CHECK(set_real(c, in_vr, (size_t)n_in, in));
        }
        CHECK(do_step(c, t, dt, fmi2True));
        t += dt;
        CHECK(get_real(c, out_vr, (size_t)n_get, out));
        sum_steps += out[n_out];
        sum_rhs += out[n_out + 1];
    }
    const double wall = now() - t0;

    printf("{\"wall_s\": %.9g, \"steps\": %ld, \"time\": %.17g, \"mean_cvode_steps\": %.9g, "
           "\"mean_cvode_rhs_evals\": %.9g, \"final\": [",
           wall, n_steps, t, sum_steps / (double)n_steps, sum_rhs / (double)n_steps);
    for (int i = 0; i < n_out; i++)
        printf("%s%.17g", i ? ", " : "", out[i]);
    printf("]}\n");

    free(rows);
    terminate(c);
    free_instance(c);
    dlclose(lib);
    return 0;
}
