/*
 * FMI 2.0 status shim for the HalfTruck FMU (linux64).
 *
 * Why: pythonfmu 0.7 has only two ways to report a failure from Python. A Python exception
 * becomes fmi2Fatal *and* destroys the Python slave object, and do_step() returning False
 * becomes fmi2Discard. Neither is the fmi2Error (with a logged reason) that FMI asks for when a
 * parameter is out of range or a step fails, and a call after the fatal path can touch freed
 * memory.
 *
 * How: this library is the FMU's binaries/linux64/<modelIdentifier>.so. It loads pythonfmu's
 * export library (shipped beside it as INNER_LIBRARY) and forwards every FMI call. The Python
 * slave never raises; it logs the reason and sets its Integer variable `error_code` (value
 * reference ERROR_CODE_VR, fixed at build time). After each call that can fail, the shim reads
 * that variable and returns fmi2Error when it is non-zero. After an fmi2Fatal from the inner
 * library the instance is marked dead: every later call returns fmi2Fatal without touching it.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#ifndef ERROR_CODE_VR
#error "ERROR_CODE_VR must be defined (value reference of the slave's error_code variable)"
#endif
#ifndef INNER_LIBRARY
#define INNER_LIBRARY "pythonfmu-export.so"
#endif

typedef struct {
    fmi2Component inner;
    const fmi2CallbackFunctions* callbacks;
    char* instance_name;
    int dead;
} Shim;

/* Inner entry points, resolved once per process. */
static void* g_handle = NULL;
static fmi2GetTypesPlatformTYPE* p_GetTypesPlatform;
static fmi2GetVersionTYPE* p_GetVersion;
static fmi2SetDebugLoggingTYPE* p_SetDebugLogging;
static fmi2InstantiateTYPE* p_Instantiate;
static fmi2FreeInstanceTYPE* p_FreeInstance;
static fmi2SetupExperimentTYPE* p_SetupExperiment;
static fmi2EnterInitializationModeTYPE* p_EnterInitializationMode;
static fmi2ExitInitializationModeTYPE* p_ExitInitializationMode;
static fmi2TerminateTYPE* p_Terminate;
static fmi2ResetTYPE* p_Reset;
static fmi2GetRealTYPE* p_GetReal;
static fmi2GetIntegerTYPE* p_GetInteger;
static fmi2GetBooleanTYPE* p_GetBoolean;
static fmi2GetStringTYPE* p_GetString;
static fmi2SetRealTYPE* p_SetReal;
static fmi2SetIntegerTYPE* p_SetInteger;
static fmi2SetBooleanTYPE* p_SetBoolean;
static fmi2SetStringTYPE* p_SetString;
static fmi2GetFMUstateTYPE* p_GetFMUstate;
static fmi2SetFMUstateTYPE* p_SetFMUstate;
static fmi2FreeFMUstateTYPE* p_FreeFMUstate;
static fmi2SerializedFMUstateSizeTYPE* p_SerializedFMUstateSize;
static fmi2SerializeFMUstateTYPE* p_SerializeFMUstate;
static fmi2DeSerializeFMUstateTYPE* p_DeSerializeFMUstate;
static fmi2GetDirectionalDerivativeTYPE* p_GetDirectionalDerivative;
static fmi2SetRealInputDerivativesTYPE* p_SetRealInputDerivatives;
static fmi2GetRealOutputDerivativesTYPE* p_GetRealOutputDerivatives;
static fmi2DoStepTYPE* p_DoStep;
static fmi2CancelStepTYPE* p_CancelStep;
static fmi2GetStatusTYPE* p_GetStatus;
static fmi2GetRealStatusTYPE* p_GetRealStatus;
static fmi2GetIntegerStatusTYPE* p_GetIntegerStatus;
static fmi2GetBooleanStatusTYPE* p_GetBooleanStatus;
static fmi2GetStringStatusTYPE* p_GetStringStatus;

static void shim_log(const fmi2CallbackFunctions* cb, const char* name, fmi2Status status,
                     const char* message)
{
    if (cb != NULL && cb->logger != NULL) {
        cb->logger(cb->componentEnvironment, name ? name : "HalfTruck", status,
                   status == fmi2Error ? "logStatusError" : "logStatusFatal", "%s", message);
    } else {
        fprintf(stderr, "[HalfTruck shim] %s\n", message);
    }
}

#define RESOLVE(var, sym)                                                      \
    do {                                                                       \
        *(void**)(&var) = dlsym(g_handle, #sym);                              \
        if (var == NULL) {                                                     \
            snprintf(err, err_size, "symbol %s missing in inner library", #sym); \
            return 0;                                                          \
        }                                                                      \
    } while (0)

static int load_inner(char* err, size_t err_size)
{
    Dl_info info;
    char path[4096];
    char* slash;
    if (g_handle != NULL) return 1;
    if (dladdr((void*)&load_inner, &info) == 0 || info.dli_fname == NULL) {
        snprintf(err, err_size, "cannot locate the shim library on disk");
        return 0;
    }
    snprintf(path, sizeof(path), "%s", info.dli_fname);
    slash = strrchr(path, '/');
    if (slash == NULL) {
        snprintf(path, sizeof(path), "./%s", INNER_LIBRARY);
    } else {
        snprintf(slash + 1, sizeof(path) - (size_t)(slash + 1 - path), "%s", INNER_LIBRARY);
    }
    g_handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (g_handle == NULL) {
        snprintf(err, err_size, "cannot load %s: %s", path, dlerror());
        return 0;
    }
    RESOLVE(p_GetTypesPlatform, fmi2GetTypesPlatform);
    RESOLVE(p_GetVersion, fmi2GetVersion);
    RESOLVE(p_SetDebugLogging, fmi2SetDebugLogging);
    RESOLVE(p_Instantiate, fmi2Instantiate);
    RESOLVE(p_FreeInstance, fmi2FreeInstance);
    RESOLVE(p_SetupExperiment, fmi2SetupExperiment);
    RESOLVE(p_EnterInitializationMode, fmi2EnterInitializationMode);
    RESOLVE(p_ExitInitializationMode, fmi2ExitInitializationMode);
    RESOLVE(p_Terminate, fmi2Terminate);
    RESOLVE(p_Reset, fmi2Reset);
    RESOLVE(p_GetReal, fmi2GetReal);
    RESOLVE(p_GetInteger, fmi2GetInteger);
    RESOLVE(p_GetBoolean, fmi2GetBoolean);
    RESOLVE(p_GetString, fmi2GetString);
    RESOLVE(p_SetReal, fmi2SetReal);
    RESOLVE(p_SetInteger, fmi2SetInteger);
    RESOLVE(p_SetBoolean, fmi2SetBoolean);
    RESOLVE(p_SetString, fmi2SetString);
    RESOLVE(p_GetFMUstate, fmi2GetFMUstate);
    RESOLVE(p_SetFMUstate, fmi2SetFMUstate);
    RESOLVE(p_FreeFMUstate, fmi2FreeFMUstate);
    RESOLVE(p_SerializedFMUstateSize, fmi2SerializedFMUstateSize);
    RESOLVE(p_SerializeFMUstate, fmi2SerializeFMUstate);
    RESOLVE(p_DeSerializeFMUstate, fmi2DeSerializeFMUstate);
    RESOLVE(p_GetDirectionalDerivative, fmi2GetDirectionalDerivative);
    RESOLVE(p_SetRealInputDerivatives, fmi2SetRealInputDerivatives);
    RESOLVE(p_GetRealOutputDerivatives, fmi2GetRealOutputDerivatives);
    RESOLVE(p_DoStep, fmi2DoStep);
    RESOLVE(p_CancelStep, fmi2CancelStep);
    RESOLVE(p_GetStatus, fmi2GetStatus);
    RESOLVE(p_GetRealStatus, fmi2GetRealStatus);
    RESOLVE(p_GetIntegerStatus, fmi2GetIntegerStatus);
    RESOLVE(p_GetBooleanStatus, fmi2GetBooleanStatus);
    RESOLVE(p_GetStringStatus, fmi2GetStringStatus);
    return 1;
}

/* Map an inner status, consulting the slave's error_code where the call can fail. */
static fmi2Status checked(Shim* s, fmi2Status st)
{
    fmi2ValueReference vr = ERROR_CODE_VR;
    fmi2Integer code = 0;
    if (st == fmi2Fatal) {
        s->dead = 1;
        return st;
    }
    if (st == fmi2Error) return st;
    if (p_GetInteger(s->inner, &vr, 1, &code) != fmi2OK) {
        s->dead = 1;
        shim_log(s->callbacks, s->instance_name, fmi2Fatal,
                 "cannot read error_code from the slave");
        return fmi2Fatal;
    }
    return code != 0 ? fmi2Error : st;
}

#define SHIM(c) ((Shim*)(c))
#define GUARD(c)                                                                     \
    do {                                                                             \
        if ((c) == NULL) return fmi2Error;                                           \
        if (SHIM(c)->dead) {                                                         \
            shim_log(SHIM(c)->callbacks, SHIM(c)->instance_name, fmi2Fatal,          \
                     "instance is unusable after an earlier fatal error; free it");   \
            return fmi2Fatal;                                                        \
        }                                                                            \
    } while (0)

const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions* functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    char err[4400];
    Shim* s;
    fmi2Component inner;
    if (!load_inner(err, sizeof(err))) {
        shim_log(functions, instanceName, fmi2Fatal, err);
        return NULL;
    }
    inner = p_Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, functions,
                          visible, loggingOn);
    if (inner == NULL) return NULL;
    s = (Shim*)calloc(1, sizeof(Shim));
    if (s == NULL) {
        p_FreeInstance(inner);
        return NULL;
    }
    s->inner = inner;
    s->callbacks = functions;
    s->instance_name = strdup(instanceName ? instanceName : "HalfTruck");
    return s;
}

void fmi2FreeInstance(fmi2Component c)
{
    Shim* s = SHIM(c);
    if (s == NULL) return;
    /* After a fatal error pythonfmu has already released the Python objects this instance
       holds; freeing it again would release them twice, so a dead instance is leaked. */
    if (!s->dead) p_FreeInstance(s->inner);
    free(s->instance_name);
    free(s);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n,
                               const fmi2String categories[])
{
    GUARD(c);
    return p_SetDebugLogging(SHIM(c)->inner, loggingOn, n, categories);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    GUARD(c);
    return checked(SHIM(c), p_SetupExperiment(SHIM(c)->inner, toleranceDefined, tolerance,
                                              startTime, stopTimeDefined, stopTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    GUARD(c);
    return checked(SHIM(c), p_EnterInitializationMode(SHIM(c)->inner));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    GUARD(c);
    return checked(SHIM(c), p_ExitInitializationMode(SHIM(c)->inner));
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    GUARD(c);
    return p_Terminate(SHIM(c)->inner);
}

fmi2Status fmi2Reset(fmi2Component c)
{
    fmi2Status st;
    GUARD(c);
    st = p_Reset(SHIM(c)->inner);
    if (st == fmi2Fatal) SHIM(c)->dead = 1;
    return st;
}

#define FORWARD_GET(NAME, T)                                                              \
    fmi2Status fmi2Get##NAME(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,  \
                             T value[])                                                   \
    {                                                                                     \
        fmi2Status st;                                                                    \
        GUARD(c);                                                                         \
        st = p_Get##NAME(SHIM(c)->inner, vr, nvr, value);                                 \
        if (st == fmi2Fatal) SHIM(c)->dead = 1;                                           \
        return st;                                                                        \
    }

#define FORWARD_SET(NAME, T)                                                              \
    fmi2Status fmi2Set##NAME(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,  \
                             const T value[])                                             \
    {                                                                                     \
        GUARD(c);                                                                         \
        return checked(SHIM(c), p_Set##NAME(SHIM(c)->inner, vr, nvr, value));             \
    }

FORWARD_GET(Real, fmi2Real)
FORWARD_GET(Integer, fmi2Integer)
FORWARD_GET(Boolean, fmi2Boolean)
FORWARD_GET(String, fmi2String)
FORWARD_SET(Real, fmi2Real)
FORWARD_SET(Integer, fmi2Integer)
FORWARD_SET(Boolean, fmi2Boolean)
FORWARD_SET(String, fmi2String)

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* state)
{
    GUARD(c);
    return checked(SHIM(c), p_GetFMUstate(SHIM(c)->inner, state));
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    GUARD(c);
    return checked(SHIM(c), p_SetFMUstate(SHIM(c)->inner, state));
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* state)
{
    GUARD(c);
    return p_FreeFMUstate(SHIM(c)->inner, state);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t* size)
{
    GUARD(c);
    return p_SerializedFMUstateSize(SHIM(c)->inner, state, size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[],
                                 size_t size)
{
    GUARD(c);
    return p_SerializeFMUstate(SHIM(c)->inner, state, bytes, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate* state)
{
    GUARD(c);
    return p_DeSerializeFMUstate(SHIM(c)->inner, bytes, size, state);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vU[],
                                        size_t nU, const fmi2ValueReference vK[], size_t nK,
                                        const fmi2Real dvK[], fmi2Real dvU[])
{
    GUARD(c);
    return p_GetDirectionalDerivative(SHIM(c)->inner, vU, nU, vK, nK, dvK, dvU);
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[])
{
    GUARD(c);
    return p_SetRealInputDerivatives(SHIM(c)->inner, vr, nvr, order, value);
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[])
{
    GUARD(c);
    return p_GetRealOutputDerivatives(SHIM(c)->inner, vr, nvr, order, value);
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior)
{
    GUARD(c);
    return checked(SHIM(c), p_DoStep(SHIM(c)->inner, t, h, noSetPrior));
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    GUARD(c);
    return p_CancelStep(SHIM(c)->inner);
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status* value)
{
    GUARD(c);
    return p_GetStatus(SHIM(c)->inner, s, value);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real* value)
{
    GUARD(c);
    return p_GetRealStatus(SHIM(c)->inner, s, value);
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer* value)
{
    GUARD(c);
    return p_GetIntegerStatus(SHIM(c)->inner, s, value);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean* value)
{
    GUARD(c);
    return p_GetBooleanStatus(SHIM(c)->inner, s, value);
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String* value)
{
    GUARD(c);
    return p_GetStringStatus(SHIM(c)->inner, s, value);
}
