/* A trivial pass-through FMU in C (u = gain * y), written for the benchmark as the API's floor
 * (tools/benches/benches/performance.rs, group c_api, "passthrough_c"): the checks a careful C FMU
 * makes on every call, in the manner of the Reference FMUs (instance, state machine, value
 * references, NULL arrays, step size and time), and no other work. It implements the calls the
 * benchmark host makes; it is not shipped.
 * Built by bench-prepare: cc -O2 -shared -fPIC -fvisibility=hidden. */
#include <math.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef const char *fmi2String;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String,
                                   fmi2String, ...);
typedef struct {
    fmi2CallbackLogger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

#define EXPORT __attribute__((visibility("default")))
#define GUID "{modelfree-bench-passthrough-c}"

enum { VR_Y = 0, VR_U = 1, VR_GAIN = 2, N_VR = 3 };

typedef enum {
    Instantiated = 1 << 0,
    InitializationMode = 1 << 1,
    StepComplete = 1 << 2,
    Terminated = 1 << 3,
    Error = 1 << 4
} State;

typedef struct {
    unsigned magic;
    State state;
    double time;
    double y, gain;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
    char name[64];
} Instance;

#define MAGIC 0x70617373u

static fmi2Status fail(Instance *s, const char *call, const char *why) {
    if (s->logger) s->logger(s->env, s->name, fmi2Error, "logStatusError", "%s: %s", call, why);
    return fmi2Error;
}

/* The check every call starts with: a live instance in an allowed state. */
#define ENTER(c, allowed, call)                                                                  \
    Instance *s = (Instance *)(c);                                                               \
    if (!s || s->magic != MAGIC) return fmi2Error;                                               \
    if (!(s->state & (allowed))) return fail(s, call, "illegal call sequence");

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                     fmi2String resources, const fmi2CallbackFunctions *cb,
                                     fmi2Boolean visible, fmi2Boolean logging) {
    (void)resources;
    (void)visible;
    (void)logging;
    if (!name || !*name || !guid || strcmp(guid, GUID) != 0 || type != fmi2CoSimulation) return NULL;
    Instance *s = calloc(1, sizeof *s);
    if (!s) return NULL;
    s->magic = MAGIC;
    s->state = Instantiated;
    s->gain = 1.0;
    s->logger = cb ? cb->logger : NULL;
    s->env = cb ? cb->componentEnvironment : NULL;
    strncpy(s->name, name, sizeof s->name - 1);
    return s;
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    Instance *s = (Instance *)c;
    if (s && s->magic == MAGIC) {
        s->magic = 0;
        free(s);
    }
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol,
                                      fmi2Real start, fmi2Boolean stopDefined, fmi2Real stop) {
    (void)tolDefined;
    (void)tol;
    (void)stopDefined;
    (void)stop;
    ENTER(c, Instantiated, "fmi2SetupExperiment");
    s->time = start;
    return fmi2OK;
}

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    ENTER(c, Instantiated, "fmi2EnterInitializationMode");
    s->state = InitializationMode;
    return fmi2OK;
}

EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    ENTER(c, InitializationMode, "fmi2ExitInitializationMode");
    s->state = StepComplete;
    return fmi2OK;
}

EXPORT fmi2Status fmi2Terminate(fmi2Component c) {
    ENTER(c, StepComplete, "fmi2Terminate");
    s->state = Terminated;
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                              const fmi2Real value[]) {
    ENTER(c, Instantiated | InitializationMode | StepComplete, "fmi2SetReal");
    if (nvr > 0 && (!vr || !value)) return fail(s, "fmi2SetReal", "NULL array");
    /* Validate first, so that a refused call changes nothing. */
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] != VR_Y && vr[i] != VR_GAIN) return fail(s, "fmi2SetReal", "not settable");
        if (!isfinite(value[i])) return fail(s, "fmi2SetReal", "not finite");
    }
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == VR_Y)
            s->y = value[i];
        else
            s->gain = value[i];
    }
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                              fmi2Real value[]) {
    ENTER(c, InitializationMode | StepComplete | Terminated | Error, "fmi2GetReal");
    if (nvr > 0 && (!vr || !value)) return fail(s, "fmi2GetReal", "NULL array");
    for (size_t i = 0; i < nvr; i++) {
        switch (vr[i]) {
        case VR_Y: value[i] = s->y; break;
        case VR_U: value[i] = s->gain * s->y; break;
        case VR_GAIN: value[i] = s->gain; break;
        default: return fail(s, "fmi2GetReal", "unknown value reference");
        }
    }
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                 const fmi2Integer value[]) {
    (void)vr;
    (void)value;
    ENTER(c, Instantiated | InitializationMode | StepComplete, "fmi2SetInteger");
    return nvr == 0 ? fmi2OK : fail(s, "fmi2SetInteger", "no Integer variables");
}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noPrior) {
    (void)noPrior;
    ENTER(c, StepComplete, "fmi2DoStep");
    if (!(h > 0.0) || !isfinite(h)) return fail(s, "fmi2DoStep", "step size must be > 0");
    if (fabs(t - s->time) > 1e-9 * fmax(1.0, fabs(s->time)))
        return fail(s, "fmi2DoStep", "currentCommunicationPoint is not the instance's time");
    s->time = t + h;
    return fmi2OK;
}
