/*
 * FMI 2.0 shim for the HalfTruck, Road and Controller FMUs (linux64): status mapping, a Python
 * for hosts without one, a clean process exit, every resource-URI form, and input and output
 * derivatives.
 *
 * This library is the FMU's binaries/linux64/<modelIdentifier>.so. It loads pythonfmu's export
 * library (shipped beside it as INNER_LIBRARY) and forwards every FMI call, adding:
 *
 * 1. fmi2Error. pythonfmu 0.7 can report a failure from Python only as fmi2Fatal (and it then
 *    destroys the slave object) or, from do_step, as fmi2Discard. The Python slave never raises;
 *    it logs the reason with status fmi2Error and sets its Integer variable `error_code` (value
 *    reference ERROR_CODE_VR, fixed at build time), which stays set until fmi2Reset. The shim
 *    sees every message of the inner instance (pythonfmu delivers them before the call
 *    returns), so it keeps the same sticky flag from the messages: a call that logged an error,
 *    and every later one, returns fmi2Error, with no extra call into Python per FMI call (a
 *    host stepping every millisecond makes thousands). fmi2SetFMUstate can bring back a failed
 *    state without a message, so after it (and fmi2GetFMUstate) the shim reads error_code.
 *    After an fmi2Fatal the instance is marked dead.
 *
 * 2. A Python in hosts that have none. pythonfmu's library has no NEEDED libpython: it expects
 *    the host process to provide the Py_* symbols. When the process has no Py_IsInitialized,
 *    the shim finds a Python (HALFTRUCK_PYTHON, else `python3` on PATH), asks it where its shared
 *    libpython is, loads that (or HALFTRUCK_LIBPYTHON) with RTLD_GLOBAL, and initialises the
 *    interpreter itself with that executable as program name (so the interpreter finds its own
 *    standard library and, for a venv, its site-packages) and without signal handlers (the
 *    host's stay in place). When nothing usable is found, fmi2Instantiate returns NULL after one
 *    message saying what is missing and how to point the FMU at a Python.
 *
 * 3. A clean exit. pythonfmu keeps a global std::shared_ptr<PyState>; the C++ exit handlers
 *    destroy it and its __attribute__((destructor)) then assigns to it again: a use-after-free
 *    that aborts hosts ("corrupted double-linked list", "unsorted chunks") at exit or after
 *    fmi2FreeInstance + dlclose + a new instantiation. The shim loads the inner library with
 *    RTLD_NODELETE, pins itself likewise (so a host's dlclose unloads neither), and registers an
 *    atexit handler *after* the inner library's static constructors ran: exit handlers run in
 *    reverse order, so it releases pythonfmu's PyState through the exported
 *    finalizePythonInterpreter() first, and the later destructors find an empty pointer. An
 *    interpreter the shim started is not finalised: the process is ending, and finalising
 *    numpy or numba there can itself crash.
 *
 * 4. Resource URIs. pythonfmu strips only a literal "file://" and decodes only "%20". The shim
 *    accepts file:///p, file:/p, file://localhost/p, a trailing slash, and percent-encoding of
 *    any byte (RFC 8089 / RFC 3986), checks the folder, and hands pythonfmu a plain file:// path.
 *
 * 5. Messages. pythonfmu drops every message, errors included, when logging is off, and passes
 *    the message text as a printf format. The inner instance is always created with logging
 *    on and with the shim's own logger, which forwards each message as "%s" to the host's
 *    logger when the host turned logging on; when it did not, warnings and errors go to stderr.
 *
 * 8. Derivatives. pythonfmu 0.7's fmi2SetRealInputDerivatives and fmi2GetRealOutputDerivatives
 *    only return fmi2Error. The shim checks such a call (first order only, inputs the model
 *    interpolates, outputs it differentiates, finite values, a mode that allows it) and hands
 *    it to the slave as fmi2SetReal / fmi2GetReal of value reference + DERIVATIVE_VR_OFFSET,
 *    which the slave reads as that variable's derivative. Only then does the model description
 *    declare canInterpolateInputs / maxOutputDerivativeOrder.
 *
 * 9. FMU states. fmi2GetFMUstate / fmi2SetFMUstate / fmi2FreeFMUstate are checked against the
 *    states this library made. Serialisation is refused with fmi2Error (canSerializeFMUstate
 *    is false): pythonfmu's bytes are a pickle, and junk bytes ended the instance with
 *    fmi2Fatal. Every forwarded fmi2Fatal marks the instance dead: after it every call but
 *    fmi2FreeInstance returns fmi2Fatal again, with the reason logged.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <math.h>
#include <pthread.h>
#include <spawn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>
#include <wchar.h>

#include "fmi2Functions.h"

#ifndef ERROR_CODE_VR
#error "ERROR_CODE_VR must be defined (value reference of the slave's error_code variable)"
#endif
#ifndef INNER_LIBRARY
#define INNER_LIBRARY "pythonfmu-export.so"
#endif
#ifndef MODEL_GUID
#define MODEL_GUID ""
#endif
#ifndef MODEL_IDENTIFIER
#define MODEL_IDENTIFIER "HalfTruck"
#endif
#ifndef DERIVATIVE_VR_OFFSET
#error "DERIVATIVE_VR_OFFSET must be defined (halftruck_phys.interfaces.DERIVATIVE_VR_OFFSET)"
#endif
/* Most value references one derivative call passes on (the slave's are a few dozen). */
#define MAX_DERIVATIVE_REFS 256

extern char** environ;

#ifndef VARS_HEADER
#error "VARS_HEADER must name the generated table of the model's variables"
#endif
#include VARS_HEADER /* VARS[] (type, settable, causality, derivative, name) and N_VARS */

/* Where an instance is in the FMI 2.0 co-simulation state machine. */
enum { MODE_INSTANTIATED, MODE_INITIALIZATION, MODE_STEP, MODE_TERMINATED };

typedef struct Shim {
    fmi2Component inner;
    const fmi2CallbackFunctions* host;   /* the host's callbacks, as given */
    fmi2CallbackFunctions to_inner;      /* what pythonfmu sees: our logger, host's allocators */
    char* instance_name;
    char* resources;                     /* the resource folder the inner instance runs from */
    int logging_on;                      /* the host's wish */
    int dead;
    int failed;                          /* the slave logged an error since the last reset */
    int mode;
    int stop_time_defined;
    fmi2Real stop_time;
    struct Shim* next;                   /* in the live list or the pool */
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

/* ---- messages ------------------------------------------------------------------------------ */

static const char* status_label(fmi2Status status)
{
    switch (status) {
    case fmi2OK: return "OK";
    case fmi2Warning: return "WARNING";
    case fmi2Discard: return "DISCARD";
    case fmi2Error: return "ERROR";
    case fmi2Fatal: return "FATAL";
    default: return "PENDING";
    }
}

/* One message to the host: its logger when it turned logging on, else stderr for anything
   that is not OK. Never passes the text as a format. */
static void emit(const fmi2CallbackFunctions* cb, int logging_on, const char* name,
                 fmi2Status status, const char* category, const char* text)
{
    if (logging_on && cb != NULL && cb->logger != NULL) {
        cb->logger(cb->componentEnvironment, name ? name : MODEL_IDENTIFIER, status,
                   category ? category : "logAll", "%s", text);
    } else if (status != fmi2OK) {
        fprintf(stderr, MODEL_IDENTIFIER ".fmu [%s] %s: %s\n", name ? name : MODEL_IDENTIFIER,
                status_label(status), text);
        fflush(stderr);
    }
}

static void shim_log(const fmi2CallbackFunctions* cb, int logging_on, const char* name,
                     fmi2Status status, const char* text)
{
    emit(cb, logging_on, name, status,
         status == fmi2Error ? "logStatusError" : (status == fmi2Fatal ? "logStatusFatal" : "logAll"),
         text);
}

/* The logger pythonfmu's instance calls. pythonfmu hands the message itself as the format and no
   arguments, so the format is the text: a '%' in a message must not be expanded. */
static void inner_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                         fmi2String category, fmi2String message, ...)
{
    Shim* s = (Shim*)env;
    (void)name; /* pythonfmu's is the first instantiation's; a pooled instance has a new one */
    if (s == NULL) return;
    if (status == fmi2Error) s->failed = 1; /* the slave's failures are logged as errors */
    if (message == NULL) return;
    emit(s->host, s->logging_on, s->instance_name, status, category, message);
}

/* ---- finding and starting a Python ------------------------------------------------------- */

/* The Py_* entry points the shim itself uses (all in the stable ABI but Py_SetProgramName,
   which is looked up and skipped when absent). */
typedef int (*PyIsInitializedFn)(void);
typedef void (*PyInitializeExFn)(int);
typedef void* (*PyEvalSaveThreadFn)(void);
typedef const char* (*PyGetVersionFn)(void);
typedef void (*PySetProgramNameFn)(const wchar_t*);
typedef wchar_t* (*PyDecodeLocaleFn)(const char*, size_t*);

static int is_executable_file(const char* path)
{
    struct stat st;
    return stat(path, &st) == 0 && S_ISREG(st.st_mode) && access(path, X_OK) == 0;
}

/* `name` on PATH (or confstr's default path when PATH is unset) into out; 1 when found. */
static int find_on_path(const char* name, char* out, size_t size)
{
    const char* path = getenv("PATH");
    char fallback[256];
    char buf[PATH_MAX];
    const char* p;
    if (path == NULL || *path == '\0') {
        if (confstr(_CS_PATH, fallback, sizeof(fallback)) == 0) return 0;
        path = fallback;
    }
    p = path;
    while (*p != '\0') {
        const char* colon = strchr(p, ':');
        size_t len = colon ? (size_t)(colon - p) : strlen(p);
        if (len > 0 && len + strlen(name) + 2 < sizeof(buf)) {
            memcpy(buf, p, len);
            buf[len] = '/';
            strcpy(buf + len + 1, name);
            if (is_executable_file(buf)) {
                snprintf(out, size, "%s", buf);
                return 1;
            }
        }
        if (colon == NULL) break;
        p = colon + 1;
    }
    return 0;
}

/* What the probe prints, one item a line: "MAJOR.MINOR", sys.executable, then candidate paths
   of the shared libpython, most specific first. */
static const char PROBE[] =
    "import os, sys, sysconfig\n"
    "v = sysconfig.get_config_var\n"
    "print('%d.%d' % sys.version_info[:2])\n"
    "print(sys.executable)\n"
    "for d in (v('LIBDIR'), v('LIBPL'), os.path.join(sys.base_prefix, 'lib')):\n"
    "    for n in (v('INSTSONAME'), v('LDLIBRARY')):\n"
    "        if d and n and '.so' in n:\n"
    "            print(os.path.join(d, n))\n"
    "print('libpython%d.%d.so.1.0' % sys.version_info[:2])\n";

/* Run `python -c PROBE`; its output (at most size-1 bytes) into out. 1 on success. */
static int run_probe(const char* python, char* out, size_t size)
{
    int fds[2];
    pid_t pid;
    int status = 0;
    size_t used = 0;
    ssize_t got;
    posix_spawn_file_actions_t actions;
    char* argv[4];
    if (pipe(fds) != 0) return 0;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, fds[1], 1);
    posix_spawn_file_actions_addclose(&actions, fds[0]);
    posix_spawn_file_actions_addopen(&actions, 2, "/dev/null", O_WRONLY, 0);
    argv[0] = (char*)python;
    argv[1] = (char*)"-c";
    argv[2] = (char*)PROBE;
    argv[3] = NULL;
    if (posix_spawn(&pid, python, &actions, NULL, argv, environ) != 0) {
        posix_spawn_file_actions_destroy(&actions);
        close(fds[0]);
        close(fds[1]);
        return 0;
    }
    posix_spawn_file_actions_destroy(&actions);
    close(fds[1]);
    while (used + 1 < size && (got = read(fds[0], out + used, size - 1 - used)) != 0) {
        if (got < 0) {
            if (errno == EINTR) continue;
            break;
        }
        used += (size_t)got;
    }
    out[used] = '\0';
    close(fds[0]);
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
    }
    return WIFEXITED(status) && WEXITSTATUS(status) == 0 && used > 0;
}

static void* g_libpython = NULL;     /* our handle on libpython, when the shim loaded it */
static int g_python_ready = 0;

static void* py_symbol(const char* name)
{
    void* sym = g_libpython ? dlsym(g_libpython, name) : NULL;
    return sym ? sym : dlsym(RTLD_DEFAULT, name);
}

static const char HOW_TO[] =
    "Point the FMU at a Python 3 (3.10 or newer, no packages needed) with HALFTRUCK_PYTHON="
    "/path/to/python3, or at its shared library with HALFTRUCK_LIBPYTHON=/path/to/"
    "libpython3.X.so.1.0 (Debian/Ubuntu: apt-get install libpython3-dev or libpython3.X).";

/* Make sure an initialised interpreter is in the process; 1 on success, else err is filled. */
static int ensure_python(char* err, size_t err_size)
{
    char python[PATH_MAX] = "";
    char probe[8192];
    char version[32] = "";
    const char* env_python = getenv("HALFTRUCK_PYTHON");
    const char* env_lib = getenv("HALFTRUCK_LIBPYTHON");
    int have_probe = 0;
    PyIsInitializedFn is_initialized;
    PyInitializeExFn initialize_ex;
    PyEvalSaveThreadFn save_thread;
    PyGetVersionFn get_version;
    PySetProgramNameFn set_program_name;
    PyDecodeLocaleFn decode_locale;

    if (g_python_ready) return 1;
    is_initialized = (PyIsInitializedFn)dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    if (is_initialized != NULL && is_initialized()) {
        g_python_ready = 1; /* a Python host (fmpy, libcosimpy, ...): use its interpreter */
        return 1;
    }

    /* Which python executable: it tells where its libpython and standard library are. */
    if (env_python != NULL && *env_python != '\0') {
        if (strchr(env_python, '/') != NULL) {
            if (!is_executable_file(env_python)) {
                snprintf(err, err_size, "HALFTRUCK_PYTHON=%s is not an executable file. %s",
                         env_python, HOW_TO);
                return 0;
            }
            snprintf(python, sizeof(python), "%s", env_python);
        } else if (!find_on_path(env_python, python, sizeof(python))) {
            snprintf(err, err_size, "HALFTRUCK_PYTHON=%s was not found on PATH. %s",
                     env_python, HOW_TO);
            return 0;
        }
    } else if (!find_on_path("python3", python, sizeof(python))) {
        python[0] = '\0';
    }
    if (python[0] != '\0') {
        have_probe = run_probe(python, probe, sizeof(probe));
        if (!have_probe) {
            snprintf(err, err_size, "%s did not run (it should print its version and library "
                     "folder). %s", python, HOW_TO);
            return 0;
        }
        snprintf(version, sizeof(version), "%.*s", (int)strcspn(probe, "\n"), probe);
        {
            /* sys.executable, not the PATH hit: that may be a wrapper script (pyenv's shims),
               and the interpreter locates its prefix and any venv from the real one. */
            const char* exe = probe + strcspn(probe, "\n");
            if (*exe == '\n' && exe[1] == '/') {
                int len = (int)strcspn(exe + 1, "\n");
                if (len < (int)sizeof(python)) snprintf(python, sizeof(python), "%.*s", len, exe + 1);
            }
        }
    }

    /* Load libpython unless the process already has one (linked in, or LD_PRELOAD). */
    if (is_initialized == NULL) {
        if (env_lib != NULL && *env_lib != '\0') {
            g_libpython = dlopen(env_lib, RTLD_NOW | RTLD_GLOBAL | RTLD_NODELETE);
            if (g_libpython == NULL) {
                snprintf(err, err_size, "HALFTRUCK_LIBPYTHON=%s cannot be loaded: %s. %s",
                         env_lib, dlerror(), HOW_TO);
                return 0;
            }
        } else if (have_probe) {
            char* line = strchr(probe, '\n');               /* skip the version */
            line = line ? strchr(line + 1, '\n') : NULL;    /* skip sys.executable */
            while (line != NULL && g_libpython == NULL) {
                char* next = strchr(line + 1, '\n');
                if (next) *next = '\0';
                if (line[1] != '\0') {
                    g_libpython = dlopen(line + 1, RTLD_NOW | RTLD_GLOBAL | RTLD_NODELETE);
                }
                line = next;
            }
            if (g_libpython == NULL) {
                snprintf(err, err_size, "%s is Python %s but its shared library "
                         "libpython%s.so.1.0 was not found (a statically linked Python "
                         "cannot host the FMU). %s", python, version, version, HOW_TO);
                return 0;
            }
        } else {
            snprintf(err, err_size, "no Python found: this process has no libpython, "
                     "HALFTRUCK_PYTHON and HALFTRUCK_LIBPYTHON are unset and there is no "
                     "python3 on PATH. %s", HOW_TO);
            return 0;
        }
    }

    is_initialized = (PyIsInitializedFn)py_symbol("Py_IsInitialized");
    initialize_ex = (PyInitializeExFn)py_symbol("Py_InitializeEx");
    save_thread = (PyEvalSaveThreadFn)py_symbol("PyEval_SaveThread");
    get_version = (PyGetVersionFn)py_symbol("Py_GetVersion");
    set_program_name = (PySetProgramNameFn)py_symbol("Py_SetProgramName");
    decode_locale = (PyDecodeLocaleFn)py_symbol("Py_DecodeLocale");
    if (is_initialized == NULL || initialize_ex == NULL || save_thread == NULL
        || get_version == NULL) {
        snprintf(err, err_size, "the loaded libpython lacks Py_InitializeEx or "
                 "PyEval_SaveThread: not a CPython 3 library. %s", HOW_TO);
        return 0;
    }
    if (is_initialized()) {
        g_python_ready = 1;
        return 1;
    }
    {
        /* The library and the executable must be one Python, or the interpreter would look
           for its standard library in the wrong place and abort the host. */
        const char* lib_version = get_version();
        size_t n = strlen(version);
        if (n == 0 && getenv("PYTHONHOME") == NULL) {
            snprintf(err, err_size, "libpython %.*s is loaded but no python executable was "
                     "found to locate its standard library; set HALFTRUCK_PYTHON (or "
                     "PYTHONHOME). %s", (int)strcspn(lib_version, " "), lib_version, HOW_TO);
            return 0;
        }
        if (n > 0 && (strncmp(lib_version, version, n) != 0
                      || (lib_version[n] != '.' && lib_version[n] != ' '
                          && lib_version[n] != '\0'))) {
            snprintf(err, err_size, "the loaded libpython is %.*s but %s is Python %s; they "
                     "must be the same Python. %s", (int)strcspn(lib_version, " "),
                     lib_version, python, version, HOW_TO);
            return 0;
        }
    }
    if (python[0] != '\0' && set_program_name != NULL && decode_locale != NULL) {
        /* Never freed: Python keeps the pointer. */
        wchar_t* name = decode_locale(python, NULL);
        if (name != NULL) set_program_name(name);
    }
    {
        /* FMI paths are UTF-8, but an embedded interpreter in a host that never called
           setlocale() (the C locale) would decode them as ASCII and fail on the first
           non-ASCII folder name. UTF-8 mode fixes that, unless the user chose otherwise. */
        int* utf8_mode = (int*)py_symbol("Py_UTF8Mode");
        if (utf8_mode != NULL && getenv("PYTHONUTF8") == NULL) *utf8_mode = 1;
    }
    initialize_ex(0);         /* 0: leave the host's signal handlers alone */
    (void)save_thread();      /* release the GIL; pythonfmu takes it per call */
    g_python_ready = 1;
    return 1;
}

/* ---- resource URI -------------------------------------------------------------------------- */

static int hex_value(char c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* Well-formed UTF-8 as Python's decoder takes it (RFC 3629): no overlong forms, no UTF-16
   surrogates, nothing above U+10FFFF. */
static int valid_utf8(const unsigned char* p)
{
    while (*p) {
        int extra;
        unsigned char lo = 0x80, hi = 0xBF; /* the range of the second byte */
        if (*p < 0x80) { p++; continue; }
        if (*p >= 0xC2 && *p <= 0xDF) extra = 1;
        else if (*p >= 0xE0 && *p <= 0xEF) {
            extra = 2;
            if (*p == 0xE0) lo = 0xA0;
            if (*p == 0xED) hi = 0x9F;
        } else if (*p >= 0xF0 && *p <= 0xF4) {
            extra = 3;
            if (*p == 0xF0) lo = 0x90;
            if (*p == 0xF4) hi = 0x8F;
        } else return 0;
        p++;
        if (*p < lo || *p > hi) return 0;
        while (extra--) {
            if ((*p & 0xC0) != 0x80) return 0;
            p++;
        }
    }
    return 1;
}

/* The resource folder of an FMI 2.0 resource URI as a plain path; 1 on success. */
static int resource_path(const char* uri, char* out, size_t size, char* err, size_t err_size)
{
    const char* p = uri;
    size_t n = 0;
    struct stat st;
    char check[PATH_MAX + 32];
    if (uri == NULL || *uri == '\0') {
        snprintf(err, err_size, "fmuResourceLocation is empty; pass the URI of the extracted "
                 "FMU's resources folder, e.g. file:///tmp/HalfTruck/resources");
        return 0;
    }
    if (strncasecmp(p, "file:", 5) == 0) {
        p += 5;
        if (p[0] == '/' && p[1] == '/') {            /* an authority: empty or localhost */
            p += 2;
            if (strncasecmp(p, "localhost", 9) == 0 && (p[9] == '/' || p[9] == '\0')) p += 9;
            if (*p != '/') {
                snprintf(err, err_size, "fmuResourceLocation %s names a remote host; only "
                         "local file URIs (file:///path, file:/path, file://localhost/path) "
                         "can be loaded", uri);
                return 0;
            }
        }
    } else if (strstr(p, "://") != NULL) {
        snprintf(err, err_size, "fmuResourceLocation %s is not a file URI", uri);
        return 0;
    }
    if (*p != '/') {
        snprintf(err, err_size, "fmuResourceLocation %s is not an absolute file URI", uri);
        return 0;
    }
    while (*p != '\0' && *p != '?' && *p != '#') {
        char c = *p;
        if (c == '%') {
            int hi = hex_value(p[1]);
            int lo = hi < 0 ? -1 : hex_value(p[2]);
            if (lo < 0) {
                snprintf(err, err_size, "fmuResourceLocation %s has a malformed percent "
                         "escape", uri);
                return 0;
            }
            c = (char)(hi * 16 + lo);
            if (c == '\0') {
                snprintf(err, err_size, "fmuResourceLocation %s encodes a NUL byte", uri);
                return 0;
            }
            p += 3;
        } else {
            p++;
        }
        if (n + 1 >= size) {
            snprintf(err, err_size, "fmuResourceLocation %s is too long", uri);
            return 0;
        }
        out[n++] = c;
    }
    while (n > 1 && out[n - 1] == '/') n--;   /* a trailing slash is allowed */
    out[n] = '\0';
    if (!valid_utf8((const unsigned char*)out)) {
        snprintf(err, err_size, "the resource folder %s is not valid UTF-8, which Python "
                 "cannot put on sys.path; extract the FMU to a UTF-8 path", out);
        return 0;
    }
    if (strstr(out, "%20") != NULL) {
        snprintf(err, err_size, "the resource folder %s contains the text \"%%20\", which "
                 "pythonfmu 0.7 would read as a space; extract the FMU elsewhere", out);
        return 0;
    }
    if (stat(out, &st) != 0 || !S_ISDIR(st.st_mode)) {
        snprintf(err, err_size, "the resource folder %s (from %s) does not exist", out, uri);
        return 0;
    }
    snprintf(check, sizeof(check), "%s/slavemodule.txt", out);
    if (access(check, R_OK) != 0) {
        snprintf(err, err_size, "the resource folder %s has no readable slavemodule.txt: "
                 "not the resources of this FMU", out);
        return 0;
    }
    return 1;
}

/* ---- the inner library --------------------------------------------------------------------- */

#define RESOLVE(var, sym)                                                      \
    do {                                                                       \
        *(void**)(&var) = dlsym(g_handle, #sym);                              \
        if (var == NULL) {                                                     \
            snprintf(err, err_size, "symbol %s missing in inner library", #sym); \
            return 0;                                                          \
        }                                                                      \
    } while (0)

typedef void (*FinalizeFn)(void);
static FinalizeFn p_finalizePythonInterpreter;
static pthread_mutex_t g_setup_lock = PTHREAD_MUTEX_INITIALIZER;

/* Runs at exit, before the inner library's C++ static destructors (registered earlier). */
static void release_inner_state_at_exit(void)
{
    if (p_finalizePythonInterpreter != NULL) p_finalizePythonInterpreter();
}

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
    /* Pin this library: a host's dlclose must not unmap the exit handler registered below,
       nor forget the process-wide state kept here. */
    (void)dlopen(info.dli_fname, RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE);
    snprintf(path, sizeof(path), "%s", info.dli_fname);
    slash = strrchr(path, '/');
    if (slash == NULL) {
        snprintf(path, sizeof(path), "./%s", INNER_LIBRARY);
    } else {
        snprintf(slash + 1, sizeof(path) - (size_t)(slash + 1 - path), "%s", INNER_LIBRARY);
    }
    g_handle = dlopen(path, RTLD_NOW | RTLD_LOCAL | RTLD_NODELETE);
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
    *(void**)(&p_finalizePythonInterpreter) = dlsym(g_handle, "finalizePythonInterpreter");
    /* After dlopen, so that it runs before the static destructors the inner library
       registered while loading (exit handlers run last-registered first). */
    if (atexit(release_inner_state_at_exit) != 0) {
        snprintf(err, err_size, "cannot register the exit handler");
        return 0;
    }
    return 1;
}

/* An inner status as it is: an fmi2Fatal marks the instance dead (only fmi2FreeInstance is
   allowed after it, FMI 2.0 section 2.1.3). */
static fmi2Status forwarded(Shim* s, fmi2Status st)
{
    if (st == fmi2Fatal) s->dead = 1;
    return st;
}

/* Map an inner status: fmi2Error once the slave has logged a failure (see 1. above). */
static fmi2Status checked(Shim* s, fmi2Status st)
{
    if (st == fmi2Fatal) {
        s->dead = 1;
        return st;
    }
    if (st == fmi2Error) return st;
    return s->failed ? fmi2Error : st;
}

/* checked(), reading the slave's error_code itself: after calls that can restore a failed
   state without logging anything (fmi2SetFMUstate). */
static fmi2Status checked_code(Shim* s, fmi2Status st)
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
        shim_log(s->host, s->logging_on, s->instance_name, fmi2Fatal,
                 "cannot read error_code from the slave");
        return fmi2Fatal;
    }
    s->failed = code != 0;
    return s->failed ? fmi2Error : st;
}

/* ---- instances and states this library made ----------------------------------------------
 *
 * 6. Misuse is fmi2Error, never a crash. Every instance the shim hands out is in a live list
 *    and every FMU state in a state list; a call with a pointer that is in neither (NULL, a
 *    freed instance, a state that was freed or never made here) is refused with fmi2Error
 *    and a message, without touching the pointer. Value references and their types and
 *    causalities are checked against the model's table (VARS), and the calls against the
 *    FMI 2.0 co-simulation state machine (no second fmi2EnterInitializationMode, no
 *    fmi2DoStep before initialisation, after fmi2Terminate or past a defined stop time).
 *    Such a refused call changes nothing, so it does not make the instance fail.
 *
 * 7. No growth per instantiation. pythonfmu runs the slave's module file and leaks what it
 *    makes of it at every fmi2Instantiate, so a freed instance goes to a small pool (its
 *    Python slave released by fmi2Reset) and the next fmi2Instantiate of the same resources
 *    takes it from there: a reset instance is a new one to the host.
 */
static pthread_mutex_t g_registry_lock = PTHREAD_MUTEX_INITIALIZER;
static Shim* g_live = NULL;
static Shim* g_pool = NULL;
#define POOL_MAX 4

/* FMU states handed out and not freed, each with the shim's part of the state: where the
   instance was in the state machine and its stop time. */
typedef struct {
    void* state;
    int mode;
    int stop_time_defined;
    fmi2Real stop_time;
} StateEntry;
static StateEntry* g_states = NULL;
static size_t g_n_states = 0, g_cap_states = 0;

static int is_live(const void* c)
{
    Shim* s;
    int found = 0;
    if (c == NULL) return 0;
    pthread_mutex_lock(&g_registry_lock);
    for (s = g_live; s != NULL && !found; s = s->next) found = (const void*)s == c;
    pthread_mutex_unlock(&g_registry_lock);
    return found;
}

static void add_live(Shim* s)
{
    pthread_mutex_lock(&g_registry_lock);
    s->next = g_live;
    g_live = s;
    pthread_mutex_unlock(&g_registry_lock);
}

/* Take s out of the live list; 1 when it was there. */
static int remove_live(const void* c)
{
    Shim** p;
    int found = 0;
    pthread_mutex_lock(&g_registry_lock);
    for (p = &g_live; *p != NULL; p = &(*p)->next) {
        if ((const void*)*p == c) {
            *p = (*p)->next;
            found = 1;
            break;
        }
    }
    pthread_mutex_unlock(&g_registry_lock);
    return found;
}

/* A pooled instance of these resources, or NULL. */
static Shim* take_pooled(const char* resources)
{
    Shim** p;
    Shim* s = NULL;
    pthread_mutex_lock(&g_registry_lock);
    for (p = &g_pool; *p != NULL; p = &(*p)->next) {
        if (strcmp((*p)->resources, resources) == 0) {
            s = *p;
            *p = s->next;
            break;
        }
    }
    pthread_mutex_unlock(&g_registry_lock);
    return s;
}

/* Put s in the pool; 0 when the pool is full. */
static int pool(Shim* s)
{
    Shim* q;
    int n = 0;
    pthread_mutex_lock(&g_registry_lock);
    for (q = g_pool; q != NULL; q = q->next) n++;
    if (n < POOL_MAX) {
        s->next = g_pool;
        g_pool = s;
    }
    pthread_mutex_unlock(&g_registry_lock);
    return n < POOL_MAX;
}

/* Whether st is a live state; with out, its entry is copied there. */
static int find_state(const void* st, StateEntry* out)
{
    size_t i;
    int found = 0;
    if (st == NULL) return 0;
    pthread_mutex_lock(&g_registry_lock);
    for (i = 0; i < g_n_states && !found; i++) {
        if (g_states[i].state == st) {
            found = 1;
            if (out != NULL) *out = g_states[i];
        }
    }
    pthread_mutex_unlock(&g_registry_lock);
    return found;
}

static int state_known(const void* st) { return find_state(st, NULL); }

/* Record st (or update its entry) with s's place in the state machine. */
static int add_state(void* st, const struct Shim* s)
{
    size_t i;
    int ok = 1;
    StateEntry e;
    e.state = st;
    e.mode = s->mode;
    e.stop_time_defined = s->stop_time_defined;
    e.stop_time = s->stop_time;
    pthread_mutex_lock(&g_registry_lock);
    for (i = 0; i < g_n_states; i++) {
        if (g_states[i].state == st) {
            g_states[i] = e;
            pthread_mutex_unlock(&g_registry_lock);
            return 1;
        }
    }
    if (g_n_states == g_cap_states) {
        size_t cap = g_cap_states ? 2 * g_cap_states : 16;
        StateEntry* grown = (StateEntry*)realloc(g_states, cap * sizeof(StateEntry));
        if (grown == NULL) ok = 0;
        else {
            g_states = grown;
            g_cap_states = cap;
        }
    }
    if (ok) g_states[g_n_states++] = e;
    pthread_mutex_unlock(&g_registry_lock);
    return ok;
}

static void remove_state(const void* st)
{
    size_t i;
    pthread_mutex_lock(&g_registry_lock);
    for (i = 0; i < g_n_states; i++) {
        if (g_states[i].state == st) {
            g_states[i] = g_states[--g_n_states];
            break;
        }
    }
    pthread_mutex_unlock(&g_registry_lock);
}

/* A refused call: the reason to the host (or stderr), fmi2Error. */
static fmi2Status refuse(Shim* s, const char* fmt, ...)
{
    char text[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof(text), fmt, ap);
    va_end(ap);
    shim_log(s->host, s->logging_on, s->instance_name, fmi2Error, text);
    return fmi2Error;
}

static fmi2Status unknown_instance(const char* function, const void* c)
{
    fprintf(stderr, MODEL_IDENTIFIER ".fmu [?] ERROR: %s called with %s%p, which is no live instance "
            "of this FMU (never instantiated here, or already freed)\n", function,
            c == NULL ? "NULL " : "", c);
    fflush(stderr);
    return fmi2Error;
}

static const char* mode_name(int mode)
{
    switch (mode) {
    case MODE_INSTANTIATED: return "instantiated (before fmi2EnterInitializationMode)";
    case MODE_INITIALIZATION: return "in initialization mode";
    case MODE_STEP: return "in step mode";
    default: return "terminated (only fmi2Reset, getters and fmi2FreeInstance are allowed)";
    }
}

static const char* type_name(char t)
{
    switch (t) {
    case 'R': return "Real";
    case 'I': return "Integer";
    case 'B': return "Boolean";
    case 'S': return "String";
    default: return "no";
    }
}

/* Refuse value references that are unknown, of another type, or (to set) not settable. */
static fmi2Status check_refs(Shim* s, const char* function, const fmi2ValueReference vr[],
                             size_t nvr, char type, int to_set)
{
    size_t i;
    if (nvr > 0 && vr == NULL) return refuse(s, "%s: vr is NULL for nvr = %zu", function, nvr);
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= N_VARS || VARS[vr[i]].type == 0) {
            return refuse(s, "%s: value reference %u is not a variable of this model (value "
                          "references 0 .. %d)", function, (unsigned)vr[i], N_VARS - 1);
        }
        if (VARS[vr[i]].type != type) {
            return refuse(s, "%s: value reference %u (%s) is a %s variable, not %s", function,
                          (unsigned)vr[i], VARS[vr[i]].name, type_name(VARS[vr[i]].type),
                          type_name(type));
        }
        if (to_set && !VARS[vr[i]].settable) {
            return refuse(s, "%s: %s (value reference %u) is %s and cannot be set; only "
                          "parameters and inputs can", function, VARS[vr[i]].name,
                          (unsigned)vr[i], VARS[vr[i]].causality);
        }
    }
    return fmi2OK;
}

#define SHIM(c) ((Shim*)(c))
#define GUARD(c)                                                                     \
    do {                                                                             \
        if (!is_live(c)) return unknown_instance(__func__, (c));                    \
        if (SHIM(c)->dead) {                                                         \
            shim_log(SHIM(c)->host, SHIM(c)->logging_on, SHIM(c)->instance_name,    \
                     fmi2Fatal, "instance is unusable after an earlier fatal error; free it"); \
            return fmi2Fatal;                                                        \
        }                                                                            \
    } while (0)

const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }

/* Everything the process needs once: the inner library, a Python, the exit handler. */
static int setup_process(char* err, size_t err_size)
{
    int ok;
    pthread_mutex_lock(&g_setup_lock);
    ok = ensure_python(err, err_size) && load_inner(err, err_size);
    pthread_mutex_unlock(&g_setup_lock);
    return ok;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions* functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    char err[8600];
    char resources[PATH_MAX];
    char uri[PATH_MAX + 16];
    const char* name = instanceName ? instanceName : MODEL_IDENTIFIER;
    Shim* s;
    fmi2Component inner;
    if (fmuType != fmi2CoSimulation) {
        shim_log(functions, loggingOn, name, fmi2Error,
                 MODEL_IDENTIFIER ".fmu supports co-simulation only (fmuType must be fmi2CoSimulation)");
        return NULL;
    }
    if (MODEL_GUID[0] != '\0' && (fmuGUID == NULL || strcmp(fmuGUID, MODEL_GUID) != 0)) {
        snprintf(err, sizeof(err), "fmuGUID %s does not match this binary's %s: the "
                 "modelDescription.xml and the binary come from different builds",
                 fmuGUID ? fmuGUID : "(null)", MODEL_GUID);
        shim_log(functions, loggingOn, name, fmi2Error, err);
        return NULL;
    }
    if (!resource_path(fmuResourceLocation, resources, sizeof(resources), err, sizeof(err))) {
        shim_log(functions, loggingOn, name, fmi2Error, err);
        return NULL;
    }
    if (!setup_process(err, sizeof(err))) {
        shim_log(functions, loggingOn, name, fmi2Fatal, err);
        return NULL;
    }
    while ((s = take_pooled(resources)) != NULL) {
        /* A freed instance of the same resources, made new by fmi2Reset (see 7. above). */
        char* new_name = strdup(name);
        if (new_name == NULL) {
            pool(s);
            return NULL;
        }
        free(s->instance_name);
        s->instance_name = new_name;
        s->host = functions;
        s->logging_on = loggingOn ? 1 : 0;
        if (functions != NULL) {
            s->to_inner.allocateMemory = functions->allocateMemory;
            s->to_inner.freeMemory = functions->freeMemory;
            s->to_inner.stepFinished = functions->stepFinished;
        }
        if (p_Reset(s->inner) <= fmi2Warning) {
            s->failed = 0;
            s->dead = 0;
            s->mode = MODE_INSTANTIATED;
            s->stop_time_defined = 0;
            add_live(s);
            return s;
        }
        /* A slave that cannot be reset is let go (never freed: see fmi2FreeInstance). */
        free(s->instance_name);
        free(s->resources);
        free(s);
    }
    s = (Shim*)calloc(1, sizeof(Shim));
    if (s == NULL) return NULL;
    s->host = functions;
    s->logging_on = loggingOn ? 1 : 0;
    s->instance_name = strdup(name);
    s->resources = strdup(resources);
    if (s->instance_name == NULL || s->resources == NULL) {
        free(s->instance_name);
        free(s->resources);
        free(s);
        return NULL;
    }
    if (functions != NULL) s->to_inner = *functions;
    s->to_inner.logger = inner_logger;
    s->to_inner.componentEnvironment = s;
    snprintf(uri, sizeof(uri), "file://%s", resources);
    /* Logging always on inside: the shim decides what reaches the host (see emit()). */
    inner = p_Instantiate(name, fmuType, fmuGUID, uri, &s->to_inner, visible, fmi2True);
    if (inner == NULL) {
        free(s->instance_name);
        free(s->resources);
        free(s);
        return NULL;
    }
    s->inner = inner;
    s->mode = MODE_INSTANTIATED;
    add_live(s);
    return s;
}

void fmi2FreeInstance(fmi2Component c)
{
    Shim* s = SHIM(c);
    if (!remove_live(c)) {  /* NULL, freed already, or never ours: not touched */
        if (c != NULL) (void)unknown_instance(__func__, c);
        return;
    }
    /* After a fatal error pythonfmu has already released the Python objects this instance
       holds; freeing it again would release them twice, so a dead instance is leaked. */
    if (!s->dead) {
        /* pythonfmu destroys an instance's logger before its slave, whose destructor then
           delivers any message still queued through that logger: a crash whenever a message
           is pending (logged in the constructor, or by the last call's slave after fmi2Reset).
           Any getter delivers the queue first. */
        fmi2ValueReference vr = ERROR_CODE_VR;
        fmi2Integer code = 0;
        (void)p_GetInteger(s->inner, &vr, 1, &code);
        /* From now on nothing may reach the host's callbacks, which it may free. */
        s->host = NULL;
        s->logging_on = 0;
        if (pool(s)) return;
        p_FreeInstance(s->inner);
    }
    free(s->instance_name);
    free(s->resources);
    free(s);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n,
                               const fmi2String categories[])
{
    (void)n;
    (void)categories;
    GUARD(c);
    /* The inner instance keeps logging on; this only changes what the host is sent. */
    SHIM(c)->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

#define REQUIRE_MODE(s, wanted, function)                                               \
    do {                                                                                \
        if ((s)->mode != (wanted)) {                                                    \
            return refuse((s), "%s is not allowed now: the instance is %s", (function),  \
                          mode_name((s)->mode));                                        \
        }                                                                               \
    } while (0)

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    fmi2Status st;
    GUARD(c);
    REQUIRE_MODE(SHIM(c), MODE_INSTANTIATED, __func__);
    if (stopTimeDefined && !(stopTime >= startTime)) {
        return refuse(SHIM(c), "%s: stopTime %g is before startTime %g", __func__, stopTime,
                      startTime);
    }
    st = checked(SHIM(c), p_SetupExperiment(SHIM(c)->inner, toleranceDefined, tolerance,
                                            startTime, stopTimeDefined, stopTime));
    if (st <= fmi2Warning) {
        SHIM(c)->stop_time_defined = stopTimeDefined ? 1 : 0;
        SHIM(c)->stop_time = stopTime;
    }
    return st;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    fmi2Status st;
    GUARD(c);
    REQUIRE_MODE(SHIM(c), MODE_INSTANTIATED, __func__);
    st = checked(SHIM(c), p_EnterInitializationMode(SHIM(c)->inner));
    if (st <= fmi2Warning) SHIM(c)->mode = MODE_INITIALIZATION;
    return st;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    fmi2Status st;
    GUARD(c);
    REQUIRE_MODE(SHIM(c), MODE_INITIALIZATION, __func__);
    st = checked(SHIM(c), p_ExitInitializationMode(SHIM(c)->inner));
    if (st <= fmi2Warning) SHIM(c)->mode = MODE_STEP;
    return st;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    fmi2Status st;
    GUARD(c);
    if (SHIM(c)->mode != MODE_STEP && !SHIM(c)->failed) {
        return refuse(SHIM(c), "%s is not allowed now: the instance is %s", __func__,
                      mode_name(SHIM(c)->mode));
    }
    st = p_Terminate(SHIM(c)->inner);
    if (st == fmi2Fatal) SHIM(c)->dead = 1;
    else SHIM(c)->mode = MODE_TERMINATED;
    return st;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    fmi2Status st;
    GUARD(c);
    st = p_Reset(SHIM(c)->inner);
    if (st == fmi2Fatal) SHIM(c)->dead = 1;
    else if (st <= fmi2Warning) {
        SHIM(c)->failed = 0; /* a new slave: error_code is 0 again */
        SHIM(c)->mode = MODE_INSTANTIATED;
        SHIM(c)->stop_time_defined = 0;
    }
    return st;
}

/* Values a setter may not pass on: a Boolean other than fmi2True/fmi2False, a NULL string. */
static fmi2Status check_values_Real(Shim* s, const fmi2ValueReference vr[], size_t n,
                                    const fmi2Real v[])
{
    size_t i;
    /* A parameter's range (finite numbers included) is the slave's to name; an input has
       none but finiteness, and a NaN there would poison the state silently. */
    for (i = 0; i < n; i++) {
        if (strcmp(VARS[vr[i]].causality, "input") == 0 && !isfinite(v[i])) {
            return refuse(s, "fmi2SetReal: %g for input %s is not a finite number", v[i],
                          VARS[vr[i]].name);
        }
    }
    return fmi2OK;
}

static fmi2Status check_values_Integer(Shim* s, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer v[])
{
    (void)s; (void)vr; (void)n; (void)v;
    return fmi2OK;
}

static fmi2Status check_values_Boolean(Shim* s, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Boolean v[])
{
    size_t i;
    for (i = 0; i < n; i++) {
        if (v[i] != fmi2True && v[i] != fmi2False) {
            return refuse(s, "fmi2SetBoolean: %d for %s is neither fmi2True (1) nor fmi2False "
                          "(0)", (int)v[i], VARS[vr[i]].name);
        }
    }
    return fmi2OK;
}

static fmi2Status check_values_String(Shim* s, const fmi2ValueReference vr[], size_t n,
                                      const fmi2String v[])
{
    size_t i;
    for (i = 0; i < n; i++) {
        if (v[i] == NULL) return refuse(s, "fmi2SetString: NULL for %s", VARS[vr[i]].name);
        if (!valid_utf8((const unsigned char*)v[i])) {
            return refuse(s, "fmi2SetString: the value for %s is not UTF-8 text (FMI 2.0 "
                          "strings are UTF-8)", VARS[vr[i]].name);
        }
    }
    return fmi2OK;
}

#define FORWARD_GET(NAME, T, TYPE)                                                        \
    fmi2Status fmi2Get##NAME(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,  \
                             T value[])                                                   \
    {                                                                                     \
        fmi2Status st;                                                                    \
        GUARD(c);                                                                         \
        if (check_refs(SHIM(c), __func__, vr, nvr, TYPE, 0) != fmi2OK) return fmi2Error;  \
        if (nvr > 0 && value == NULL) {                                                   \
            return refuse(SHIM(c), "%s: value is NULL for nvr = %zu", __func__, nvr);     \
        }                                                                                 \
        st = p_Get##NAME(SHIM(c)->inner, vr, nvr, value);                                 \
        if (st == fmi2Fatal) SHIM(c)->dead = 1;                                           \
        return st;                                                                        \
    }

#define FORWARD_SET(NAME, T, TYPE)                                                        \
    fmi2Status fmi2Set##NAME(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,  \
                             const T value[])                                             \
    {                                                                                     \
        GUARD(c);                                                                         \
        if (check_refs(SHIM(c), __func__, vr, nvr, TYPE, 1) != fmi2OK) return fmi2Error;  \
        if (nvr > 0 && value == NULL) {                                                   \
            return refuse(SHIM(c), "%s: value is NULL for nvr = %zu", __func__, nvr);     \
        }                                                                                 \
        if (SHIM(c)->mode == MODE_TERMINATED) {                                           \
            return refuse(SHIM(c), "%s is not allowed now: the instance is %s", __func__, \
                          mode_name(SHIM(c)->mode));                                      \
        }                                                                                 \
        if (check_values_##NAME(SHIM(c), vr, nvr, value) != fmi2OK) return fmi2Error;     \
        return checked(SHIM(c), p_Set##NAME(SHIM(c)->inner, vr, nvr, value));             \
    }

FORWARD_GET(Real, fmi2Real, 'R')
FORWARD_GET(Integer, fmi2Integer, 'I')
FORWARD_GET(Boolean, fmi2Boolean, 'B')
FORWARD_GET(String, fmi2String, 'S')
FORWARD_SET(Real, fmi2Real, 'R')
FORWARD_SET(Integer, fmi2Integer, 'I')
FORWARD_SET(Boolean, fmi2Boolean, 'B')
FORWARD_SET(String, fmi2String, 'S')

#define REQUIRE_STATE(s, state, function)                                                 \
    do {                                                                                  \
        if (!state_known(state)) {                                                        \
            return refuse((s), "%s: %s%p is no FMU state of this FMU (never made by "      \
                          "fmi2GetFMUstate or fmi2DeSerializeFMUstate, or freed)",        \
                          (function), (state) == NULL ? "NULL " : "", (void*)(state));    \
        }                                                                                 \
    } while (0)

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* state)
{
    fmi2Status st;
    void* before;
    GUARD(c);
    if (state == NULL) return refuse(SHIM(c), "%s: FMUstate is NULL", __func__);
    before = *state;
    if (before != NULL) REQUIRE_STATE(SHIM(c), before, __func__); /* an update of a state */
    st = checked_code(SHIM(c), p_GetFMUstate(SHIM(c)->inner, state));
    if (before != NULL && *state != before) remove_state(before);
    if (*state != NULL && !add_state(*state, SHIM(c))) {
        return refuse(SHIM(c), "%s: out of memory for the state list", __func__);
    }
    return st;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    fmi2Status st;
    StateEntry e;
    GUARD(c);
    REQUIRE_STATE(SHIM(c), state, __func__);
    memset(&e, 0, sizeof(e));
    (void)find_state(state, &e);
    st = checked_code(SHIM(c), p_SetFMUstate(SHIM(c)->inner, state));
    if (st <= fmi2Error) { /* restored, possibly a failed state: the machine is the state's */
        SHIM(c)->mode = e.mode;
        SHIM(c)->stop_time_defined = e.stop_time_defined;
        SHIM(c)->stop_time = e.stop_time;
    }
    return st;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* state)
{
    fmi2Status st;
    void* st_ptr;
    GUARD(c);
    if (state == NULL || *state == NULL) return fmi2OK; /* FMI 2.0: nothing to free */
    st_ptr = *state;
    REQUIRE_STATE(SHIM(c), st_ptr, __func__);
    st = forwarded(SHIM(c), p_FreeFMUstate(SHIM(c)->inner, state));
    if (st <= fmi2Warning) {
        remove_state(st_ptr);
        *state = NULL;
    }
    return st;
}

/* Serialisation is not offered (canSerializeFMUstate="false"): pythonfmu's serialised bytes
   are a pickle of the slave's state, so deserialising bytes a host hands in would run whatever
   they hold, and junk bytes end the instance with fmi2Fatal. All three calls are refused. */
#define NO_SERIALIZATION(c)                                                                   \
    refuse(SHIM(c), "%s: this FMU does not serialise its state (canSerializeFMUstate is "     \
           "false); fmi2GetFMUstate and fmi2SetFMUstate keep states in memory", __func__)

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t* size)
{
    (void)state;
    (void)size;
    GUARD(c);
    return NO_SERIALIZATION(c);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[],
                                 size_t size)
{
    (void)state;
    (void)bytes;
    (void)size;
    GUARD(c);
    return NO_SERIALIZATION(c);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate* state)
{
    (void)bytes;
    (void)size;
    (void)state;
    GUARD(c);
    return NO_SERIALIZATION(c);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vU[],
                                        size_t nU, const fmi2ValueReference vK[], size_t nK,
                                        const fmi2Real dvK[], fmi2Real dvU[])
{
    GUARD(c);
    return forwarded(SHIM(c), p_GetDirectionalDerivative(SHIM(c)->inner, vU, nU, vK, nK, dvK,
                                                         dvU));
}

/* Check a derivative call's arguments: value references of `causality` variables whose first
   derivative the model handles, order 1, room for the shifted references. */
static fmi2Status check_derivative_refs(Shim* s, const char* function,
                                        const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], const void* value,
                                        const char* causality)
{
    size_t i;
    if (s->mode == MODE_TERMINATED) {
        return refuse(s, "%s is not allowed now: the instance is %s", function,
                      mode_name(s->mode));
    }
    if (check_refs(s, function, vr, nvr, 'R', 0) != fmi2OK) return fmi2Error;
    if (nvr > 0 && (order == NULL || value == NULL)) {
        return refuse(s, "%s: order or value is NULL for nvr = %zu", function, nvr);
    }
    if (nvr > MAX_DERIVATIVE_REFS) {
        return refuse(s, "%s: %zu value references in one call; at most %d", function, nvr,
                      MAX_DERIVATIVE_REFS);
    }
    for (i = 0; i < nvr; i++) {
        if (strcmp(VARS[vr[i]].causality, causality) != 0 || !VARS[vr[i]].derivative) {
            return refuse(s, "%s: %s (value reference %u) is %s; this FMU gives derivatives "
                          "of its %s%s only", function, VARS[vr[i]].name, (unsigned)vr[i],
                          VARS[vr[i]].causality, causality,
                          strcmp(causality, "input") == 0 ? " road inputs" : "s");
        }
        if (order[i] != 1) {
            return refuse(s, "%s: order %d for %s; only order 1 is honoured", function,
                          (int)order[i], VARS[vr[i]].name);
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[])
{
    fmi2ValueReference shifted[MAX_DERIVATIVE_REFS];
    size_t i;
    GUARD(c);
    if (check_derivative_refs(SHIM(c), __func__, vr, nvr, order, value, "input") != fmi2OK) {
        return fmi2Error;
    }
    for (i = 0; i < nvr; i++) {
        if (!isfinite(value[i])) {
            return refuse(SHIM(c), "%s: %g for the derivative of %s is not a finite number",
                          __func__, value[i], VARS[vr[i]].name);
        }
        shifted[i] = vr[i] + DERIVATIVE_VR_OFFSET;
    }
    if (nvr == 0) return fmi2OK;
    return checked(SHIM(c), p_SetReal(SHIM(c)->inner, shifted, nvr, value));
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[])
{
    fmi2ValueReference shifted[MAX_DERIVATIVE_REFS];
    fmi2Status st;
    size_t i;
    GUARD(c);
    if (check_derivative_refs(SHIM(c), __func__, vr, nvr, order, value, "output") != fmi2OK) {
        return fmi2Error;
    }
    for (i = 0; i < nvr; i++) shifted[i] = vr[i] + DERIVATIVE_VR_OFFSET;
    if (nvr == 0) return fmi2OK;
    st = p_GetReal(SHIM(c)->inner, shifted, nvr, value);
    if (st == fmi2Fatal) SHIM(c)->dead = 1;
    return checked(SHIM(c), st);
}

/* Relative slack of a step's end past a defined stop time (rounding of t + h). */
#define STOP_SLACK 1e-9

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior)
{
    Shim* s;
    GUARD(c);
    s = SHIM(c);
    REQUIRE_MODE(s, MODE_STEP, __func__);
    /* A step size that is no finite number >= 0 is the slave's to name. */
    if (s->stop_time_defined && isfinite(h) && h >= 0.0
        && t + h > s->stop_time + STOP_SLACK * (1.0 + fabs(s->stop_time))) {
        return refuse(s, "%s from t = %.17g s by %.17g s ends past the stop time %.17g s set "
                      "by fmi2SetupExperiment", __func__, t, h, s->stop_time);
    }
    return checked(s, p_DoStep(s->inner, t, h, noSetPrior));
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    GUARD(c);
    return forwarded(SHIM(c), p_CancelStep(SHIM(c)->inner));
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status* value)
{
    GUARD(c);
    return forwarded(SHIM(c), p_GetStatus(SHIM(c)->inner, s, value));
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real* value)
{
    GUARD(c);
    return forwarded(SHIM(c), p_GetRealStatus(SHIM(c)->inner, s, value));
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer* value)
{
    GUARD(c);
    return forwarded(SHIM(c), p_GetIntegerStatus(SHIM(c)->inner, s, value));
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean* value)
{
    GUARD(c);
    return forwarded(SHIM(c), p_GetBooleanStatus(SHIM(c)->inner, s, value));
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String* value)
{
    GUARD(c);
    return forwarded(SHIM(c), p_GetStringStatus(SHIM(c)->inner, s, value));
}
