/* The linear example's closed loop, with the controller FMU loaded from its shared library.
 * Built for each platform the FMU carries (cc, x86_64-w64-mingw32-gcc, aarch64-linux-gnu-gcc)
 * and run natively, under wine and under qemu-aarch64 by cli/tests/platforms.rs, which compares
 * the printed control signals bit for bit. Built with -DFMI3 it drives the FMI 3.0 library of
 * the same controller through the FMI 3.0 functions (arrays: y, setpoint and u are one value
 * reference each), and must print the same bits as the FMI 2.0 build.
 *
 * The plant is the exact zero-order-hold discretisation x <- Ad x + Bd u, y = C x, whose matrices
 * the test computes with the project's own plant crate and passes as IEEE-754 bit patterns, so
 * that this program does only additions and multiplications (compiled with -ffp-contract=off: no
 * fused multiply-add), which every platform rounds the same way. The measurement noise is uniform,
 * from a 64-bit xorshift generator, again without any libm call.
 *
 * usage: closed_loop LIBRARY SPEC_FILE
 * SPEC_FILE, whitespace-separated: guid resource_uri steps n_states
 *   vr_y1 vr_y2 vr_setpoint1 vr_setpoint2 vr_u1 vr_u2, then the bits (hex) of h, Ad (n x n, row
 *   major), Bd (n x 2), C (2 x n). For FMI 3.0: the instantiation token, the resource path (with
 *   its trailing separator), and each array's value reference twice (vr_y vr_y vr_sp vr_sp vr_u
 *   vr_u).
 * With n_states = 0 the host replays recorded inputs instead of closing the loop (the three-tank
 * example, whose plant is not linear): h is followed by one line per step, "y1 y2 setpoint1
 * setpoint2" (bits), set as they are.
 * Output: one line per step, "u1 u2 y1 y2" as 16 hex digits each (the bits of the doubles; y
 * without the noise). */
#include <stdarg.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#ifdef _WIN32
#include <windows.h>
#else
#include <dlfcn.h>
#endif

typedef void *fmi2Component;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Boolean;
typedef int fmi2Status; /* fmi2OK = 0 */
typedef struct {
    void (*logger)(void *, const char *, fmi2Status, const char *, const char *, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, fmi2Status);
    void *componentEnvironment;
} fmi2CallbackFunctions;

typedef fmi2Component (*Instantiate)(const char *, int, const char *, const char *,
                                     const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
typedef fmi2Status (*SetupExperiment)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean,
                                      fmi2Real);
typedef fmi2Status (*Simple)(fmi2Component);
typedef fmi2Status (*RealIO)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);
typedef fmi2Status (*DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef void (*FreeInstance)(fmi2Component);

#ifdef FMI3
/* The FMI 3.0 functions this host calls (fmi3FunctionTypes.h). */
typedef void (*LogMessage)(void *, int, const char *, const char *);
typedef void *(*Instantiate3)(const char *, const char *, const char *, bool, bool, bool, bool,
                              const unsigned *, size_t, void *, LogMessage, void *);
typedef int (*EnterInit3)(void *, bool, double, double, bool, double);
typedef int (*Simple3)(void *);
typedef int (*SetFloat64)(void *, const unsigned *, size_t, const double *, size_t);
typedef int (*GetFloat64)(void *, const unsigned *, size_t, double *, size_t);
typedef int (*DoStep3)(void *, double, double, bool, bool *, bool *, bool *, double *);
typedef void (*Free3)(void *);

static void log_message(void *env, int status, const char *category, const char *message) {
    (void)env;
    fprintf(stderr, "[%d %s] %s\n", status, category, message);
}
#endif

#ifndef FMI3
static void logger(void *env, const char *name, fmi2Status status, const char *category,
                   const char *message, ...) {
    va_list ap;
    (void)env;
    fprintf(stderr, "[%s %d %s] ", name, status, category);
    va_start(ap, message);
    vfprintf(stderr, message, ap);
    va_end(ap);
    fputc('\n', stderr);
}
#endif

static void die(const char *what) {
    fprintf(stderr, "closed_loop: %s\n", what);
    exit(1);
}

static void *symbol(void *lib, const char *name) {
#ifdef _WIN32
    void *f = (void *)GetProcAddress((HMODULE)lib, name);
#else
    void *f = dlsym(lib, name);
#endif
    if (!f) die(name);
    return f;
}

static double read_bits(FILE *f) {
    char tok[32];
    uint64_t b = 0;
    double d;
    if (fscanf(f, "%31s", tok) != 1) die("spec file too short");
    for (const char *p = tok; *p; p++) {
        int v = (*p >= '0' && *p <= '9') ? *p - '0' : (*p >= 'a' && *p <= 'f') ? *p - 'a' + 10 : -1;
        if (v < 0) die("bad hex in spec file");
        b = (b << 4) | (uint64_t)v;
    }
    memcpy(&d, &b, sizeof d);
    return d;
}

static void print_bits(double d) {
    uint64_t b;
    char s[17];
    memcpy(&b, &d, sizeof b);
    for (int i = 15; i >= 0; i--, b >>= 4) s[i] = "0123456789abcdef"[b & 15];
    s[16] = 0;
    fputs(s, stdout);
}

/* Uniform in [-0.5, 0.5) * 2 * amplitude: xorshift64, top 53 bits, exact scaling. */
static uint64_t rng = 0x9e3779b97f4a7c15u;
static double noise(double amplitude) {
    rng ^= rng << 13;
    rng ^= rng >> 7;
    rng ^= rng << 17;
    return ((double)(rng >> 11) * (1.0 / 9007199254740992.0) - 0.5) * 2.0 * amplitude;
}

int main(int argc, char **argv) {
    char guid[128], uri[4096];
    int steps, n;
    unsigned vr[6];
    if (argc != 3) die("usage: closed_loop LIBRARY SPEC_FILE");
    FILE *spec = fopen(argv[2], "r");
    if (!spec) die("cannot open spec file");
    if (fscanf(spec, "%127s %4095s %d %d", guid, uri, &steps, &n) != 4 || n < 0 || n > 64 ||
        steps < 1)
        die("bad spec header");
    for (int i = 0; i < 6; i++)
        if (fscanf(spec, "%u", &vr[i]) != 1) die("bad value references");
    double h = read_bits(spec);
    /* One more element each, so that no allocation is of size 0 (which may return NULL). */
    double *ad = malloc(sizeof(double) * (n * n + 1)), *bd = malloc(sizeof(double) * (n * 2 + 1));
    double *c = malloc(sizeof(double) * (2 * n + 1)), *x = calloc(n + 1, sizeof(double));
    double *xn = calloc(n + 1, sizeof(double));
    double *replay = n == 0 ? malloc(sizeof(double) * 4 * steps) : NULL;
    if (!ad || !bd || !c || !x || !xn || (n == 0 && !replay)) die("out of memory");
    for (int i = 0; n == 0 && i < 4 * steps; i++) replay[i] = read_bits(spec);
    for (int i = 0; i < n * n; i++) ad[i] = read_bits(spec);
    for (int i = 0; i < n * 2; i++) bd[i] = read_bits(spec);
    for (int i = 0; i < 2 * n; i++) c[i] = read_bits(spec);
    fclose(spec);

#ifdef _WIN32
    void *lib = (void *)LoadLibraryA(argv[1]);
#else
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
#endif
    if (!lib) die("cannot load the library");
#ifdef FMI3
    Instantiate3 instantiate = (Instantiate3)symbol(lib, "fmi3InstantiateCoSimulation");
    EnterInit3 enter = (EnterInit3)symbol(lib, "fmi3EnterInitializationMode");
    Simple3 exit_init = (Simple3)symbol(lib, "fmi3ExitInitializationMode");
    Simple3 terminate = (Simple3)symbol(lib, "fmi3Terminate");
    SetFloat64 set_real = (SetFloat64)symbol(lib, "fmi3SetFloat64");
    GetFloat64 get_real = (GetFloat64)symbol(lib, "fmi3GetFloat64");
    DoStep3 do_step = (DoStep3)symbol(lib, "fmi3DoStep");
    Free3 free_instance = (Free3)symbol(lib, "fmi3FreeInstance");
    void *comp = instantiate("ctrl", guid, uri, false, false, false, false, NULL, 0, NULL,
                             log_message, NULL);
    if (!comp) die("fmi3InstantiateCoSimulation failed");
    if (enter(comp, false, 0.0, 0.0, false, 0.0) || exit_init(comp)) die("initialisation failed");
    const unsigned in_vr[2] = {vr[0], vr[2]}; /* y, setpoint: 2 values each */
    const unsigned out_vr[1] = {vr[4]};       /* u: 2 values */
#define SET_INPUTS(in) set_real(comp, in_vr, 2, in, 4)
#define GET_U(u) get_real(comp, out_vr, 1, u, 2)
    bool event, stop, early;
    double last;
#define DO_STEP(t, h) do_step(comp, t, h, true, &event, &stop, &early, &last)
#else
    Instantiate instantiate = (Instantiate)symbol(lib, "fmi2Instantiate");
    SetupExperiment setup = (SetupExperiment)symbol(lib, "fmi2SetupExperiment");
    Simple enter = (Simple)symbol(lib, "fmi2EnterInitializationMode");
    Simple exit_init = (Simple)symbol(lib, "fmi2ExitInitializationMode");
    Simple terminate = (Simple)symbol(lib, "fmi2Terminate");
    RealIO set_real = (RealIO)symbol(lib, "fmi2SetReal");
    RealIO get_real = (RealIO)symbol(lib, "fmi2GetReal");
    DoStep do_step = (DoStep)symbol(lib, "fmi2DoStep");
    FreeInstance free_instance = (FreeInstance)symbol(lib, "fmi2FreeInstance");

    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    /* fmi2CoSimulation = 1 */
    fmi2Component comp = instantiate("ctrl", 1, guid, uri, &cb, 0, 0);
    if (!comp) die("fmi2Instantiate failed");
    if (setup(comp, 0, 0.0, 0.0, 0, 0.0) || enter(comp) || exit_init(comp)) die("initialisation failed");

    const fmi2ValueReference in_vr[4] = {vr[0], vr[1], vr[2], vr[3]};
    const fmi2ValueReference out_vr[2] = {vr[4], vr[5]};
#define SET_INPUTS(in) set_real(comp, in_vr, 4, in)
#define GET_U(u) get_real(comp, out_vr, 2, u)
#define DO_STEP(t, h) do_step(comp, t, h, 1)
#endif
    for (int k = 0; k < steps; k++) {
        double t = k * h;
        double in[4], u[2], y[2];
        if (n == 0) {
            memcpy(in, replay + 4 * k, sizeof in);
            memcpy(y, in, sizeof y);
        } else {
            for (int j = 0; j < 2; j++) {
                y[j] = 0.0;
                for (int i = 0; i < n; i++) y[j] += c[j * n + i] * x[i];
                in[j] = y[j] + noise(0.01);
            }
            in[2] = t >= 1.0 ? 1.0 : 0.0; /* setpoint steps at t = 1 s and 3 s */
            in[3] = t >= 3.0 ? 0.5 : 0.0;
        }
        if (SET_INPUTS(in) || GET_U(u)) die("set/get failed");
        if (DO_STEP(t, h)) die("fmi2DoStep/fmi3DoStep failed");
        for (int i = 0; i < n; i++) {
            double s = bd[i * 2] * u[0] + bd[i * 2 + 1] * u[1];
            for (int m = 0; m < n; m++) s += ad[i * n + m] * x[m];
            xn[i] = s;
        }
        memcpy(x, xn, sizeof(double) * n);
        for (int j = 0; j < 4; j++) {
            print_bits(j < 2 ? u[j] : y[j - 2]);
            fputc(j < 3 ? ' ' : '\n', stdout);
        }
    }
    if (terminate(comp)) die("terminate failed");
    free_instance(comp);
    free(ad);
    free(bd);
    free(c);
    free(x);
    free(xn);
    free(replay);
    return 0;
}
