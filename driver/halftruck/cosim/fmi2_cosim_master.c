/*
 * A C co-simulation master for two or three FMI 2.0 FMUs (the truck, its road, its damper
 * controller), with no Python in the master itself: fixed communication step, Jacobi or
 * Gauss-Seidel, with or without input derivatives. It runs the plan that
 * halftruck.cosim.c_master writes from an SSP file:
 *
 *   fmi2_cosim_master PLAN
 *
 * PLAN is text, one directive per line, fields separated by tabs:
 *   fmu NAME BINARY RESOURCE_URI GUID INTERPOLATES DERIVATIVE_ORDER
 *   param NAME r|i|b|s VR VALUE        a parameter value, set in initialization mode
 *   connect SOURCE VR TARGET VR        an output to an input (Real)
 *   method jacobi|gauss-seidel         order ELEMENT...  (the stepping order)
 *   step H    stop T    derivatives 0|1
 *   result NAME VR...                  Real values printed at the stop time
 *
 * Jacobi: at each communication point every connected output is read, then every input is
 * set, then every element steps. Gauss-Seidel: elements step in ORDER, each setting its
 * inputs from the latest outputs first. With derivatives, where the target interpolates and
 * the source gives order-1 output derivatives, they are passed on (fmi2SetRealInputDerivatives).
 * Prints "result v1 v2 ..." (17 digits) and returns 0; a failing call prints its element,
 * function and status, and returns 1. Plain C99 and -ldl: cc -O2 -o m fmi2_cosim_master.c -ldl
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void* fmi2Component;
typedef void* fmi2ComponentEnvironment;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef const char* fmi2String;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String,
                                   fmi2String, ...);
typedef struct {
    fmi2CallbackLogger logger;
    void* (*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void*);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

#define MAX_ELEMENTS 4
#define MAX_LINKS 64
#define MAX_PARAMS 256
#define MAX_RESULT 64
#define LINE 8192

typedef struct {
    char name[64];
    void* lib;
    fmi2Component c;
    int interpolates, derivative_order;
    fmi2Component (*Instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                 const fmi2CallbackFunctions*, fmi2Boolean, fmi2Boolean);
    void (*FreeInstance)(fmi2Component);
    fmi2Status (*SetupExperiment)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean,
                                  fmi2Real);
    fmi2Status (*EnterInit)(fmi2Component);
    fmi2Status (*ExitInit)(fmi2Component);
    fmi2Status (*Terminate)(fmi2Component);
    fmi2Status (*SetReal)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Real[]);
    fmi2Status (*SetInteger)(fmi2Component, const fmi2ValueReference[], size_t,
                             const fmi2Integer[]);
    fmi2Status (*SetBoolean)(fmi2Component, const fmi2ValueReference[], size_t,
                             const fmi2Boolean[]);
    fmi2Status (*SetString)(fmi2Component, const fmi2ValueReference[], size_t,
                            const fmi2String[]);
    fmi2Status (*GetReal)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Real[]);
    fmi2Status (*SetRealInputDerivatives)(fmi2Component, const fmi2ValueReference[], size_t,
                                          const fmi2Integer[], const fmi2Real[]);
    fmi2Status (*GetRealOutputDerivatives)(fmi2Component, const fmi2ValueReference[], size_t,
                                           const fmi2Integer[], fmi2Real[]);
    fmi2Status (*DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
} Element;

typedef struct { int src, dst; fmi2ValueReference src_vr, dst_vr; double value, slope; } Link;
typedef struct { int element; char type; fmi2ValueReference vr; char value[LINE]; } Param;

static Element E[MAX_ELEMENTS];
static int n_elements;
static Link L[MAX_LINKS];
static int n_links;
static Param P[MAX_PARAMS];
static int n_params;
static int order[MAX_ELEMENTS], n_order;
static int result_element = -1, n_result;
static fmi2ValueReference result_vr[MAX_RESULT];
static double step = 1e-3, stop_time = 0.0;
static int derivatives = 0, gauss_seidel = 0;

static const char* LABELS[] = {"OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING"};

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    va_list ap;
    (void)env;
    if (status < fmi2Warning) return;
    fprintf(stderr, "log: %s [%s] %s: ", name ? name : "?",
            (unsigned)status < 6 ? LABELS[status] : "?", category ? category : "");
    va_start(ap, message);
    vfprintf(stderr, message, ap);
    va_end(ap);
    fprintf(stderr, "\n");
}

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static void fail(const char* fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vprintf(fmt, ap);
    va_end(ap);
    printf("\n");
    exit(1);
}

static void check(int e, const char* function, fmi2Status st)
{
    if (st > fmi2Warning) fail("%s: %s returned %s", E[e].name, function, LABELS[st]);
}

static int element_index(const char* name)
{
    int i;
    for (i = 0; i < n_elements; i++) if (strcmp(E[i].name, name) == 0) return i;
    fail("plan: unknown element %s", name);
    return -1;
}

static void* sym(Element* e, const char* name, int required)
{
    void* p = dlsym(e->lib, name);
    if (p == NULL && required) fail("%s: missing symbol %s", e->name, name);
    return p;
}

/* Split a line at tabs into at most n fields; returns the count. */
static int fields(char* line, char** out, int n)
{
    int k = 0;
    char* p = line;
    while (k < n) {
        out[k++] = p;
        p = strchr(p, '\t');
        if (p == NULL) break;
        *p++ = '\0';
    }
    return k;
}

static void load(Element* e, const char* binary, const char* uri, const char* guid)
{
    e->lib = dlopen(binary, RTLD_NOW | RTLD_LOCAL);
    if (e->lib == NULL) fail("%s: cannot load %s: %s", e->name, binary, dlerror());
    *(void**)&e->Instantiate = sym(e, "fmi2Instantiate", 1);
    *(void**)&e->FreeInstance = sym(e, "fmi2FreeInstance", 1);
    *(void**)&e->SetupExperiment = sym(e, "fmi2SetupExperiment", 1);
    *(void**)&e->EnterInit = sym(e, "fmi2EnterInitializationMode", 1);
    *(void**)&e->ExitInit = sym(e, "fmi2ExitInitializationMode", 1);
    *(void**)&e->Terminate = sym(e, "fmi2Terminate", 1);
    *(void**)&e->SetReal = sym(e, "fmi2SetReal", 1);
    *(void**)&e->SetInteger = sym(e, "fmi2SetInteger", 1);
    *(void**)&e->SetBoolean = sym(e, "fmi2SetBoolean", 1);
    *(void**)&e->SetString = sym(e, "fmi2SetString", 1);
    *(void**)&e->GetReal = sym(e, "fmi2GetReal", 1);
    *(void**)&e->SetRealInputDerivatives = sym(e, "fmi2SetRealInputDerivatives", 1);
    *(void**)&e->GetRealOutputDerivatives = sym(e, "fmi2GetRealOutputDerivatives", 1);
    *(void**)&e->DoStep = sym(e, "fmi2DoStep", 1);
    e->c = e->Instantiate(e->name, fmi2CoSimulation, guid, uri, &callbacks, 0, 1);
    if (e->c == NULL) fail("%s: fmi2Instantiate returned NULL", e->name);
}

static void read_plan(const char* path)
{
    char line[LINE];
    char* f[8];
    FILE* fp = fopen(path, "r");
    if (fp == NULL) fail("cannot open plan %s", path);
    while (fgets(line, sizeof line, fp)) {
        int n;
        line[strcspn(line, "\r\n")] = '\0';
        if (line[0] == '\0' || line[0] == '#') continue;
        n = fields(line, f, 8);
        if (strcmp(f[0], "fmu") == 0 && n == 7) {
            Element* e;
            if (n_elements == MAX_ELEMENTS) fail("plan: more than %d elements", MAX_ELEMENTS);
            e = &E[n_elements++];
            snprintf(e->name, sizeof e->name, "%s", f[1]);
            e->interpolates = atoi(f[5]);
            e->derivative_order = atoi(f[6]);
            load(e, f[2], f[3], f[4]);
        } else if (strcmp(f[0], "param") == 0 && n == 5) {
            Param* p;
            if (n_params == MAX_PARAMS) fail("plan: more than %d parameters", MAX_PARAMS);
            p = &P[n_params++];
            p->element = element_index(f[1]);
            p->type = f[2][0];
            p->vr = (fmi2ValueReference)strtoul(f[3], NULL, 10);
            snprintf(p->value, sizeof p->value, "%s", f[4]);
        } else if (strcmp(f[0], "connect") == 0 && n == 5) {
            Link* k;
            if (n_links == MAX_LINKS) fail("plan: more than %d connections", MAX_LINKS);
            k = &L[n_links++];
            k->src = element_index(f[1]);
            k->src_vr = (fmi2ValueReference)strtoul(f[2], NULL, 10);
            k->dst = element_index(f[3]);
            k->dst_vr = (fmi2ValueReference)strtoul(f[4], NULL, 10);
        } else if (strcmp(f[0], "method") == 0 && n == 2) {
            gauss_seidel = strcmp(f[1], "gauss-seidel") == 0;
        } else if (strcmp(f[0], "order") == 0) {
            int i;
            for (i = 1; i < n && n_order < MAX_ELEMENTS; i++) order[n_order++] = element_index(f[i]);
        } else if (strcmp(f[0], "step") == 0 && n == 2) {
            step = strtod(f[1], NULL);
        } else if (strcmp(f[0], "stop") == 0 && n == 2) {
            stop_time = strtod(f[1], NULL);
        } else if (strcmp(f[0], "derivatives") == 0 && n == 2) {
            derivatives = atoi(f[1]);
        } else if (strcmp(f[0], "result") == 0 && n >= 2) {
            char* vr;
            result_element = element_index(f[1]);
            if (n > 2) {
                for (vr = strtok(f[2], " "); vr && n_result < MAX_RESULT; vr = strtok(NULL, " "))
                    result_vr[n_result++] = (fmi2ValueReference)strtoul(vr, NULL, 10);
            }
        } else {
            fail("plan: cannot read the line starting %s", f[0]);
        }
    }
    fclose(fp);
    if (n_order != n_elements) fail("plan: order names %d of %d elements", n_order, n_elements);
    if (!(step > 0.0 && stop_time > 0.0)) fail("plan: step and stop must be > 0");
}

static void set_params(void)
{
    int i;
    for (i = 0; i < n_params; i++) {
        Param* p = &P[i];
        Element* e = &E[p->element];
        if (p->type == 'r') {
            fmi2Real v = strtod(p->value, NULL);
            check(p->element, "fmi2SetReal", e->SetReal(e->c, &p->vr, 1, &v));
        } else if (p->type == 'i') {
            fmi2Integer v = atoi(p->value);
            check(p->element, "fmi2SetInteger", e->SetInteger(e->c, &p->vr, 1, &v));
        } else if (p->type == 'b') {
            fmi2Boolean v = strcmp(p->value, "true") == 0 || strcmp(p->value, "1") == 0;
            check(p->element, "fmi2SetBoolean", e->SetBoolean(e->c, &p->vr, 1, &v));
        } else {
            fmi2String v = p->value;
            check(p->element, "fmi2SetString", e->SetString(e->c, &p->vr, 1, &v));
        }
    }
}

static int passes_derivative(const Link* k)
{
    return derivatives && E[k->dst].interpolates && E[k->src].derivative_order >= 1;
}

/* Read link k's source value (and slope). */
static void read_link(Link* k)
{
    static const fmi2Integer one = 1;
    Element* s = &E[k->src];
    check(k->src, "fmi2GetReal", s->GetReal(s->c, &k->src_vr, 1, &k->value));
    if (passes_derivative(k)) {
        check(k->src, "fmi2GetRealOutputDerivatives",
              s->GetRealOutputDerivatives(s->c, &k->src_vr, 1, &one, &k->slope));
    }
}

static void write_link(const Link* k)
{
    static const fmi2Integer one = 1;
    Element* d = &E[k->dst];
    check(k->dst, "fmi2SetReal", d->SetReal(d->c, &k->dst_vr, 1, &k->value));
    if (passes_derivative(k)) {
        check(k->dst, "fmi2SetRealInputDerivatives",
              d->SetRealInputDerivatives(d->c, &k->dst_vr, 1, &one, &k->slope));
    }
}

static void inputs_of(int e)
{
    int i;
    for (i = 0; i < n_links; i++) {
        if (L[i].dst == e) {
            read_link(&L[i]);
            write_link(&L[i]);
        }
    }
}

int main(int argc, char** argv)
{
    long k, n_steps;
    int i, j;
    fmi2Real values[MAX_RESULT];
    if (argc != 2) {
        fprintf(stderr, "usage: %s PLAN\n", argv[0]);
        return 2;
    }
    read_plan(argv[1]);
    n_steps = lround(stop_time / step);
    if (fabs(n_steps * step - stop_time) > 1e-9 * stop_time) fail("stop is no whole number of steps");
    for (i = 0; i < n_elements; i++) {
        check(i, "fmi2SetupExperiment", E[i].SetupExperiment(E[i].c, 0, 0.0, 0.0, 1, stop_time));
        check(i, "fmi2EnterInitializationMode", E[i].EnterInit(E[i].c));
    }
    set_params();
    for (i = 0; i < n_elements; i++) check(i, "fmi2ExitInitializationMode", E[i].ExitInit(E[i].c));
    for (j = 0; j < n_order; j++) inputs_of(order[j]); /* inputs start from their sources */
    for (k = 0; k < n_steps; k++) {
        fmi2Real t = k * step;
        if (gauss_seidel) {
            for (j = 0; j < n_order; j++) {
                if (k) inputs_of(order[j]);
                check(order[j], "fmi2DoStep", E[order[j]].DoStep(E[order[j]].c, t, step, 1));
            }
        } else {
            if (k) {
                for (i = 0; i < n_links; i++) read_link(&L[i]);
                for (i = 0; i < n_links; i++) write_link(&L[i]);
            }
            for (j = 0; j < n_order; j++)
                check(order[j], "fmi2DoStep", E[order[j]].DoStep(E[order[j]].c, t, step, 1));
        }
    }
    if (result_element >= 0) {
        Element* e = &E[result_element];
        check(result_element, "fmi2GetReal", e->GetReal(e->c, result_vr, (size_t)n_result, values));
        printf("result");
        for (i = 0; i < n_result; i++) printf(" %.17g", values[i]);
        printf("\n");
    }
    for (i = 0; i < n_elements; i++) {
        check(i, "fmi2Terminate", E[i].Terminate(E[i].c));
        E[i].FreeInstance(E[i].c);
    }
    fflush(stdout);
    return 0;
}
