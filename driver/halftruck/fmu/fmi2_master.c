/*
 * A small FMI 2.0 co-simulation master in C, with no Python anywhere in the process: what
 * fmusim, FMI Library based tools or a Simulink FMU block do with an FMU's binary.
 *
 *   fmi2_master BINARY RESOURCE_URI GUID COMMAND...
 *
 * Commands run in order; each prints one line ("<command> status=<n>" or values):
 *   inst SLOT LOGGING   fmi2Instantiate into slot 0..7 (LOGGING 0 or 1; the logger prints
 *                       "log: [STATUS] category: message")
 *   use SLOT            later commands act on this slot
 *   init T0 T1          fmi2SetupExperiment(start T0, stop T1) + fmi2EnterInitializationMode
 *   real VR VALUE       fmi2SetReal       int VR VALUE   fmi2SetInteger
 *   exit                fmi2ExitInitializationMode
 *   step T1 H           fmi2DoStep from the slot's time to T1 in steps of H (stops at the
 *                       first status that is not fmi2OK and prints it)
 *   get VR[,VR...]      fmi2GetReal; prints "values v1 v2 ..." with 17 digits
 *   reset               fmi2Reset          term   fmi2Terminate
 *   free                fmi2FreeInstance
 * and, to check that misuse is refused with fmi2Error (never a crash):
 *   setup T0 T1         fmi2SetupExperiment alone    enter   fmi2EnterInitializationMode alone
 *   dostep T H          one fmi2DoStep(T, H)         bool VR VALUE   fmi2SetBoolean
 *   getint VR           fmi2GetInteger               freekeep   fmi2FreeInstance, keeping the
 *                                                    pointer (later commands use a freed one)
 *   getstate / setstate / freestate   fmi2GetFMUstate into the slot's state, fmi2SetFMUstate
 *                       and fmi2FreeFMUstate of it
 *   setstate-null / setstate-bad      fmi2SetFMUstate(NULL) / with a pointer it never made
 *   inst-bogus          later commands act on a pointer that is no instance
 *   dlclose / dlopen    unload / reload the binary
 *   clock               prints "clock SECONDS" (monotonic), to time what runs in between
 * The process then returns 0 from main, so that exit handlers run as in any host.
 *
 * Self-contained (the few FMI 2.0 declarations it needs are below), so that it builds on a
 * target machine with only a C compiler:  cc -O2 -o fmi2_master fmi2_master.c -ldl
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/* From the FMI 2.0 standard headers (fmi2TypesPlatform.h, fmi2FunctionTypes.h). */
typedef void* fmi2Component;
typedef void* fmi2ComponentEnvironment;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef const char* fmi2String;
#define fmi2True 1
#define fmi2False 0
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String,
                                   fmi2String, ...);
typedef void* (*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void*);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);
typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocateMemory;
    fmi2CallbackFreeMemory freeMemory;
    fmi2StepFinished stepFinished;
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;
typedef fmi2Component fmi2InstantiateTYPE(fmi2String, fmi2Type, fmi2String, fmi2String,
                                          const fmi2CallbackFunctions*, fmi2Boolean,
                                          fmi2Boolean);
typedef void fmi2FreeInstanceTYPE(fmi2Component);
typedef fmi2Status fmi2SetupExperimentTYPE(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real,
                                           fmi2Boolean, fmi2Real);
typedef fmi2Status fmi2EnterInitializationModeTYPE(fmi2Component);
typedef fmi2Status fmi2ExitInitializationModeTYPE(fmi2Component);
typedef fmi2Status fmi2SetRealTYPE(fmi2Component, const fmi2ValueReference[], size_t,
                                   const fmi2Real[]);
typedef fmi2Status fmi2SetIntegerTYPE(fmi2Component, const fmi2ValueReference[], size_t,
                                      const fmi2Integer[]);
typedef fmi2Status fmi2GetRealTYPE(fmi2Component, const fmi2ValueReference[], size_t,
                                   fmi2Real[]);
typedef fmi2Status fmi2DoStepTYPE(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef fmi2Status fmi2ResetTYPE(fmi2Component);
typedef fmi2Status fmi2TerminateTYPE(fmi2Component);
typedef fmi2Status fmi2SetBooleanTYPE(fmi2Component, const fmi2ValueReference[], size_t,
                                      const fmi2Boolean[]);
typedef fmi2Status fmi2GetIntegerTYPE(fmi2Component, const fmi2ValueReference[], size_t,
                                      fmi2Integer[]);
typedef void* fmi2FMUstate;
typedef fmi2Status fmi2GetFMUstateTYPE(fmi2Component, fmi2FMUstate*);
typedef fmi2Status fmi2SetFMUstateTYPE(fmi2Component, fmi2FMUstate);
typedef fmi2Status fmi2FreeFMUstateTYPE(fmi2Component, fmi2FMUstate*);

#define SLOTS 8

static void* lib;
static const char* lib_path;
static fmi2InstantiateTYPE* Instantiate;
static fmi2FreeInstanceTYPE* FreeInstance;
static fmi2SetupExperimentTYPE* SetupExperiment;
static fmi2EnterInitializationModeTYPE* EnterInit;
static fmi2ExitInitializationModeTYPE* ExitInit;
static fmi2SetRealTYPE* SetReal;
static fmi2SetIntegerTYPE* SetInteger;
static fmi2GetRealTYPE* GetReal;
static fmi2DoStepTYPE* DoStep;
static fmi2ResetTYPE* Reset;
static fmi2TerminateTYPE* Terminate;
static fmi2SetBooleanTYPE* SetBoolean;
static fmi2GetIntegerTYPE* GetInteger;
static fmi2GetFMUstateTYPE* GetFMUstate;
static fmi2SetFMUstateTYPE* SetFMUstate;
static fmi2FreeFMUstateTYPE* FreeFMUstate;

static const char* LABELS[] = {"OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING"};

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    va_list ap;
    (void)env;
    (void)name;
    printf("log: [%s] %s: ", (unsigned)status < 6 ? LABELS[status] : "?",
           category ? category : "");
    va_start(ap, message);
    vprintf(message, ap);
    va_end(ap);
    printf("\n");
    fflush(stdout);
}

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static void* sym(const char* name)
{
    void* p = dlsym(lib, name);
    if (p == NULL) {
        printf("missing symbol %s\n", name);
        exit(3);
    }
    return p;
}

static void load(void)
{
    lib = dlopen(lib_path, RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        printf("dlopen failed: %s\n", dlerror());
        exit(3);
    }
    *(void**)&Instantiate = sym("fmi2Instantiate");
    *(void**)&FreeInstance = sym("fmi2FreeInstance");
    *(void**)&SetupExperiment = sym("fmi2SetupExperiment");
    *(void**)&EnterInit = sym("fmi2EnterInitializationMode");
    *(void**)&ExitInit = sym("fmi2ExitInitializationMode");
    *(void**)&SetReal = sym("fmi2SetReal");
    *(void**)&SetInteger = sym("fmi2SetInteger");
    *(void**)&GetReal = sym("fmi2GetReal");
    *(void**)&DoStep = sym("fmi2DoStep");
    *(void**)&Reset = sym("fmi2Reset");
    *(void**)&Terminate = sym("fmi2Terminate");
    *(void**)&SetBoolean = sym("fmi2SetBoolean");
    *(void**)&GetInteger = sym("fmi2GetInteger");
    *(void**)&GetFMUstate = sym("fmi2GetFMUstate");
    *(void**)&SetFMUstate = sym("fmi2SetFMUstate");
    *(void**)&FreeFMUstate = sym("fmi2FreeFMUstate");
}

int main(int argc, char** argv)
{
    fmi2Component slot[SLOTS] = {0};
    fmi2FMUstate state[SLOTS] = {0};
    double now[SLOTS] = {0};
    static double bogus[64]; /* what a stale or wrong pointer points at: never an instance */
    int cur = 0;
    int i = 4;
    const char *uri, *guid;
    if (argc < 4) {
        fprintf(stderr, "usage: %s BINARY RESOURCE_URI GUID COMMAND...\n", argv[0]);
        return 2;
    }
    lib_path = argv[1];
    uri = argv[2];
    guid = argv[3];
    load();
#define ARG (i < argc ? argv[i++] : (fprintf(stderr, "missing argument\n"), exit(2), ""))
    while (i < argc) {
        const char* cmd = argv[i++];
        if (strcmp(cmd, "inst") == 0) {
            int k = atoi(ARG);
            int logging = atoi(ARG);
            cur = k;
            slot[k] = Instantiate("truck", fmi2CoSimulation, guid, uri, &callbacks, fmi2False,
                                  logging ? fmi2True : fmi2False);
            printf("inst %s\n", slot[k] ? "ok" : "NULL");
        } else if (strcmp(cmd, "use") == 0) {
            cur = atoi(ARG);
        } else if (strcmp(cmd, "init") == 0) {
            double t0 = atof(ARG), t1 = atof(ARG);
            fmi2Status a = SetupExperiment(slot[cur], fmi2False, 0.0, t0, fmi2True, t1);
            fmi2Status b = EnterInit(slot[cur]);
            now[cur] = t0;
            printf("init status=%d\n", a > b ? a : b);
        } else if (strcmp(cmd, "real") == 0) {
            fmi2ValueReference vr = (fmi2ValueReference)atol(ARG);
            fmi2Real v = atof(ARG);
            printf("real status=%d\n", SetReal(slot[cur], &vr, 1, &v));
        } else if (strcmp(cmd, "int") == 0) {
            fmi2ValueReference vr = (fmi2ValueReference)atol(ARG);
            fmi2Integer v = atoi(ARG);
            printf("int status=%d\n", SetInteger(slot[cur], &vr, 1, &v));
        } else if (strcmp(cmd, "exit") == 0) {
            printf("exit status=%d\n", ExitInit(slot[cur]));
        } else if (strcmp(cmd, "step") == 0) {
            double t1 = atof(ARG), h = atof(ARG);
            long n = (long)((t1 - now[cur]) / h + 0.5), k;
            fmi2Status st = fmi2OK;
            double t0 = now[cur];
            for (k = 0; k < n && st == fmi2OK; k++) {
                /* times as k*h from the start: no drift of a running sum */
                double a = t0 + (double)k * h, b = (k + 1 == n) ? t1 : t0 + (double)(k + 1) * h;
                st = DoStep(slot[cur], a, b - a, fmi2True);
                if (st == fmi2OK) now[cur] = b;
            }
            printf("step status=%d t=%.17g\n", st, now[cur]);
        } else if (strcmp(cmd, "get") == 0) {
            char* list = strdup(ARG);
            char* tok;
            char line[8192] = "values";
            size_t used = strlen(line);
            /* The line is printed whole after the calls: a message logged by one of them
               must not land inside it. */
            for (tok = strtok(list, ","); tok != NULL; tok = strtok(NULL, ",")) {
                fmi2ValueReference vr = (fmi2ValueReference)atol(tok);
                fmi2Real v = 0.0;
                fmi2Status st = GetReal(slot[cur], &vr, 1, &v);
                if (used + 40 < sizeof(line)) {
                    used += (size_t)(st != fmi2OK ? snprintf(line + used, sizeof(line) - used,
                                                             " status=%d", st)
                                     : snprintf(line + used, sizeof(line) - used, " %.17g", v));
                }
            }
            printf("%s\n", line);
            free(list);
        } else if (strcmp(cmd, "reset") == 0) {
            printf("reset status=%d\n", Reset(slot[cur]));
            now[cur] = 0.0;
        } else if (strcmp(cmd, "term") == 0) {
            printf("term status=%d\n", Terminate(slot[cur]));
        } else if (strcmp(cmd, "free") == 0) {
            FreeInstance(slot[cur]);
            slot[cur] = NULL;
            printf("free\n");
        } else if (strcmp(cmd, "setup") == 0) {
            double t0 = atof(ARG), t1 = atof(ARG);
            now[cur] = t0;
            printf("setup status=%d\n", SetupExperiment(slot[cur], fmi2False, 0.0, t0, fmi2True, t1));
        } else if (strcmp(cmd, "enter") == 0) {
            printf("enter status=%d\n", EnterInit(slot[cur]));
        } else if (strcmp(cmd, "dostep") == 0) {
            double t = atof(ARG), h = atof(ARG);
            printf("dostep status=%d\n", DoStep(slot[cur], t, h, fmi2True));
        } else if (strcmp(cmd, "bool") == 0) {
            fmi2ValueReference vr = (fmi2ValueReference)atol(ARG);
            fmi2Boolean v = atoi(ARG);
            printf("bool status=%d\n", SetBoolean(slot[cur], &vr, 1, &v));
        } else if (strcmp(cmd, "getint") == 0) {
            fmi2ValueReference vr = (fmi2ValueReference)atol(ARG);
            fmi2Integer v = 0;
            fmi2Status st = GetInteger(slot[cur], &vr, 1, &v);
            printf("getint status=%d value=%d\n", st, v);
        } else if (strcmp(cmd, "freekeep") == 0) {
            FreeInstance(slot[cur]);
            printf("freekeep\n");
        } else if (strcmp(cmd, "inst-bogus") == 0) {
            slot[cur] = (fmi2Component)bogus;
            printf("inst-bogus\n");
        } else if (strcmp(cmd, "getstate") == 0) {
            printf("getstate status=%d\n", GetFMUstate(slot[cur], &state[cur]));
        } else if (strcmp(cmd, "setstate") == 0) {
            printf("setstate status=%d\n", SetFMUstate(slot[cur], state[cur]));
        } else if (strcmp(cmd, "freestate") == 0) {
            fmi2FMUstate kept = state[cur];
            printf("freestate status=%d\n", FreeFMUstate(slot[cur], &state[cur]));
            if (state[cur] == NULL) state[cur] = kept; /* a later setstate uses the freed one */
        } else if (strcmp(cmd, "setstate-null") == 0) {
            printf("setstate-null status=%d\n", SetFMUstate(slot[cur], NULL));
        } else if (strcmp(cmd, "setstate-bad") == 0) {
            printf("setstate-bad status=%d\n", SetFMUstate(slot[cur], (fmi2FMUstate)(bogus + 8)));
        } else if (strcmp(cmd, "dlclose") == 0) {
            printf("dlclose %d\n", dlclose(lib));
            lib = NULL;
        } else if (strcmp(cmd, "clock") == 0) {
            struct timespec ts;
            clock_gettime(CLOCK_MONOTONIC, &ts);
            printf("clock %.9f\n", (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec);
        } else if (strcmp(cmd, "dlopen") == 0) {
            load();
            printf("dlopen ok\n");
        } else {
            fprintf(stderr, "unknown command %s\n", cmd);
            return 2;
        }
        fflush(stdout);
    }
    return 0;
}
