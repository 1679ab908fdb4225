/*
 * FMI 2.0 co-simulation layer for pythonfmu slaves (the Python-side API of
 * pythonfmu.Fmi2Slave), replacing pythonfmu's own binary.
 *
 * - Uses the process's Python if it has one (fmpy, libcosimpy, ...); otherwise
 *   loads the libpython recorded in resources/python.cfg at build time (or named
 *   by LEAFSPRING_FMU_PYTHON) and starts it, so that C/C++ hosts need no
 *   LD_PRELOAD, PYTHONHOME or PYTHONPATH.
 * - Links no libpython: every C-API function is resolved at run time into the
 *   table `py`, from the process (Python hosts) or from the loaded libpython.
 *   Python.h is included for the types and the PyConfig layout only.
 * - Never finalizes an interpreter: not the host's, and not one it started (the
 *   process is exiting; finalizing with numpy/numba loaded is fragile and gains
 *   nothing). It only flushes Python's stdout/stderr at exit.
 * - Every call takes the GIL (instances may be called from any thread); a Python
 *   exception becomes fmi2Error with its traceback sent to the FMI logger.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <dlfcn.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ------------------------------------------------------------------ FMI 2.0 types */

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;
#define fmi2True 1
#define fmi2False 0

typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;

typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String,
                                   fmi2String, ...);
typedef struct {
    fmi2CallbackLogger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

#define FMI2_EXPORT __attribute__((visibility("default")))

/* ------------------------------------------------------------------ the C-API table */

#define PY_API(X)                                                                        \
    X(int, Py_IsInitialized, (void))                                                     \
    X(const char *, Py_GetVersion, (void))                                               \
    X(PyGILState_STATE, PyGILState_Ensure, (void))                                       \
    X(void, PyGILState_Release, (PyGILState_STATE))                                      \
    X(PyThreadState *, PyEval_SaveThread, (void))                                        \
    X(void, Py_IncRef, (PyObject *))                                                     \
    X(void, Py_DecRef, (PyObject *))                                                     \
    X(PyObject *, PyObject_GetAttrString, (PyObject *, const char *))                    \
    X(PyObject *, PyObject_CallFunctionObjArgs, (PyObject *, ...))                       \
    X(PyObject *, PyObject_Call, (PyObject *, PyObject *, PyObject *))                   \
    X(int, PyObject_IsTrue, (PyObject *))                                                \
    X(PyObject *, PyFloat_FromDouble, (double))                                          \
    X(double, PyFloat_AsDouble, (PyObject *))                                            \
    X(PyObject *, PyLong_FromLong, (long))                                               \
    X(PyObject *, PyLong_FromUnsignedLong, (unsigned long))                              \
    X(long, PyLong_AsLong, (PyObject *))                                                 \
    X(PyObject *, PyBool_FromLong, (long))                                               \
    X(PyObject *, PyUnicode_FromString, (const char *))                                  \
    X(const char *, PyUnicode_AsUTF8, (PyObject *))                                      \
    X(PyObject *, PyList_New, (Py_ssize_t))                                              \
    X(int, PyList_SetItem, (PyObject *, Py_ssize_t, PyObject *))                         \
    X(Py_ssize_t, PyList_Size, (PyObject *))                                             \
    X(Py_ssize_t, PySequence_Size, (PyObject *))                                         \
    X(PyObject *, PySequence_GetItem, (PyObject *, Py_ssize_t))                          \
    X(PyObject *, PyTuple_New, (Py_ssize_t))                                             \
    X(PyObject *, PyDict_New, (void))                                                    \
    X(int, PyDict_SetItemString, (PyObject *, const char *, PyObject *))                 \
    X(PyObject *, PyDict_GetItemString, (PyObject *, const char *))                      \
    X(PyObject *, PyBytes_FromStringAndSize, (const char *, Py_ssize_t))                 \
    X(int, PyBytes_AsStringAndSize, (PyObject *, char **, Py_ssize_t *))                 \
    X(PyObject *, PyErr_Occurred, (void))                                                \
    X(void, PyErr_Fetch, (PyObject **, PyObject **, PyObject **))                        \
    X(void, PyErr_NormalizeException, (PyObject **, PyObject **, PyObject **))           \
    X(void, PyErr_Clear, (void))                                                         \
    X(PyObject *, PyEval_GetBuiltins, (void))                                            \
    X(PyObject *, PyRun_StringFlags, (const char *, int, PyObject *, PyObject *,          \
                                      PyCompilerFlags *))                                \
    X(void, PyConfig_InitPythonConfig, (PyConfig *))                                     \
    X(PyStatus, PyConfig_SetBytesString, (PyConfig *, wchar_t **, const char *))         \
    X(void, PyConfig_Clear, (PyConfig *))                                                \
    X(int, PyStatus_Exception, (PyStatus))                                               \
    X(PyStatus, Py_InitializeFromConfig, (const PyConfig *))

#define PY_API_FIELD(ret, name, args) ret(*name) args;
static struct { PY_API(PY_API_FIELD) int (*is_finalizing)(void); } py;

static pthread_mutex_t python_lock = PTHREAD_MUTEX_INITIALIZER;
static int python_ready;        /* py resolved, interpreter running, helpers loaded */
static int python_started_here; /* this layer initialized the interpreter */
static PyObject *helpers;       /* namespace of HELPERS (below) */
static PyObject *none_object;   /* Py_None, taken from the helpers */

/* Python helpers, run once per process: what is simpler to say in Python. */
static const char HELPERS[] =
    "import importlib, sys, traceback\n"
    "def slave_class(resources, module_name):\n"
    "    if resources not in sys.path:\n"
    "        sys.path.insert(0, resources)\n"
    "    module = importlib.import_module(module_name)\n"   /* once: sys.modules keeps it */
    "    from pythonfmu import Fmi2Slave\n"
    "    found = [c for c in vars(module).values()\n"
    "             if isinstance(c, type) and issubclass(c, Fmi2Slave) and c is not Fmi2Slave]\n"
    "    if not found:\n"
    "        raise LookupError(f'module {module_name!r} ({module.__file__}): '\n"
    "                          'no subclass of pythonfmu.Fmi2Slave')\n"
    "    return max(found, key=lambda c: len(c.__mro__))\n"   /* the most derived, as pythonfmu */
    "def format_exception(kind, value, tb):\n"
    "    return ''.join(traceback.format_exception(kind, value, tb))\n"
    "def setup_experiment(slave, start, stop, tolerance, stop_defined, tolerance_defined):\n"
    "    return slave.setup_experiment(start, stop if stop_defined else None,\n"
    "                                  tolerance if tolerance_defined else None)\n"
    "def take_messages(queue):\n"
    "    taken = [(int(m.status), m.category, str(m.msg)) for m in queue]\n"
    "    del queue[:len(taken)]\n"
    "    return taken\n"
    "def add_site_dirs(paths):\n"
    "    import site\n"
    "    for p in paths:\n"
    "        site.addsitedir(p)\n"
    "def flush_standard_streams():\n"
    "    for stream in (sys.stdout, sys.stderr):\n"
    "        if stream is None or stream.closed:\n"
    "            continue\n"
    "        try:\n"
    "            stream.flush()\n"
    "        except OSError:\n"          /* the reader of a pipe has gone: nothing to tell */
    "            pass\n"
    "NONE = None\n";

/* ------------------------------------------------------------------ instances */

typedef struct {
    char *name;
    char *resources;
    fmi2CallbackFunctions callbacks;
    int visible;
    int logging_on;
    size_t n_categories;
    char **categories;
    PyObject *slave_class;
    PyObject *slave;
    PyObject *log_queue;
    PyObject *do_step, *get_real, *set_real; /* bound methods of the hot path */
    PyObject *string_values;                 /* keeps fmi2GetString's answers alive */
    PyObject *serialized_state, *serialized_bytes; /* size, then serialize: encode once */
    double last_successful_time;
} Instance;

static void log_raw(const Instance *inst, fmi2Status status, const char *category, const char *text)
{
    if (!inst || !inst->callbacks.logger)
        return;
    /* FMI's message is a printf format: '%' doubled, so that a host which formats it
     * cannot misread the text (one that prints it as is shows "%%"); no varargs, which
     * Python callbacks (fmpy's) cannot read */
    size_t n = 0;
    for (const char *p = text; *p; p++)
        n += *p == '%' ? 2 : 1;
    char *escaped = malloc(n + 1), *out = escaped;
    if (!escaped)
        return;
    for (const char *p = text; *p; p++) {
        *out++ = *p;
        if (*p == '%') *out++ = '%';
    }
    *out = '\0';
    inst->callbacks.logger(inst->callbacks.componentEnvironment, inst->name, status, category,
                           escaped);
    free(escaped);
}

static void log_error(const Instance *inst, fmi2Status status, const char *format, ...)
{
    char text[2048];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    static const char *const categories[] = {"logAll", "logStatusWarning", "logStatusDiscard",
                                             "logStatusError", "logStatusFatal", "logAll"};
    log_raw(inst, status, categories[status <= fmi2Pending ? status : fmi2Error], text);
}

static int category_enabled(const Instance *inst, const char *category)
{
    if (!inst->logging_on)
        return 0;
    if (inst->n_categories == 0)
        return 1;
    for (size_t i = 0; i < inst->n_categories; i++)
        if (category && strcmp(inst->categories[i], category) == 0)
            return 1;
    return 0;
}

static PyObject *helper(const char *name)
{
    return py.PyDict_GetItemString(helpers, name);   /* borrowed */
}

/* Log the pending Python exception (with its traceback) and clear it. GIL held. */
static fmi2Status python_failed(const Instance *inst, const char *what)
{
    PyObject *kind = NULL, *value = NULL, *tb = NULL, *text = NULL;
    py.PyErr_Fetch(&kind, &value, &tb);
    py.PyErr_NormalizeException(&kind, &value, &tb);
    if (kind)
        text = py.PyObject_CallFunctionObjArgs(helper("format_exception"), kind,
                                               value ? value : none_object,
                                               tb ? tb : none_object, NULL);
    const char *message = text ? py.PyUnicode_AsUTF8(text) : NULL;
    if (!message)
        py.PyErr_Clear();
    log_error(inst, fmi2Error, "%s failed:\n%s", what,
              message ? message : (kind ? "(the traceback could not be formatted)"
                                        : "no Python exception was set (NULL result)"));
    if (text) py.Py_DecRef(text);
    if (kind) py.Py_DecRef(kind);
    if (value) py.Py_DecRef(value);
    if (tb) py.Py_DecRef(tb);
    return fmi2Error;
}

/* Forward the slave's queued log messages as pythonfmu does (only with logging on,
 * filtered by category). GIL held. */
static void forward_log(const Instance *inst)
{
    if (!inst->log_queue)
        return;
    Py_ssize_t n = py.PyList_Size(inst->log_queue);
    if (n <= 0) {
        if (n < 0) py.PyErr_Clear();
        return;
    }
    PyObject *taken = py.PyObject_CallFunctionObjArgs(helper("take_messages"), inst->log_queue, NULL);
    if (!taken) {
        python_failed(inst, "reading the slave's log queue");
        return;
    }
    Py_ssize_t count = py.PySequence_Size(taken);
    for (Py_ssize_t i = 0; i < count; i++) {
        PyObject *item = py.PySequence_GetItem(taken, i);
        PyObject *status = item ? py.PySequence_GetItem(item, 0) : NULL;
        PyObject *category = item ? py.PySequence_GetItem(item, 1) : NULL;
        PyObject *msg = item ? py.PySequence_GetItem(item, 2) : NULL;
        if (status && category && msg) {
            long s = py.PyLong_AsLong(status);
            const char *c = category == none_object ? NULL : py.PyUnicode_AsUTF8(category);
            const char *m = py.PyUnicode_AsUTF8(msg);
            if (m && category_enabled(inst, c))
                log_raw(inst, (fmi2Status)(s >= fmi2OK && s <= fmi2Pending ? s : fmi2Error), c, m);
        }
        if (py.PyErr_Occurred()) py.PyErr_Clear();
        if (msg) py.Py_DecRef(msg);
        if (category) py.Py_DecRef(category);
        if (status) py.Py_DecRef(status);
        if (item) py.Py_DecRef(item);
    }
    py.Py_DecRef(taken);
}

/* ------------------------------------------------------------------ finding Python */

typedef struct {
    char version[32];
    char libpython[4096];
    char home[4096];
    char executable[4096];
    char sites[8][4096];
    int n_sites;
} PythonConfig;

/* The script that describes a Python in PythonConfig's key=value lines; also run
 * with a python named by LEAFSPRING_FMU_PYTHON (native_binary.py writes the same). */
static const char DESCRIBE_PYTHON[] =
    "import os, sys, sysconfig\n"
    "v = sysconfig.get_config_var\n"
    "print('version=%d.%d' % sys.version_info[:2])\n"
    "print('libpython=' + os.path.join(v('LIBDIR') or '', v('INSTSONAME') or v('LDLIBRARY') or ''))\n"
    "print('home=' + (sys.base_prefix if sys.base_prefix == sys.base_exec_prefix\n"
    "                 else sys.base_prefix + os.pathsep + sys.base_exec_prefix))\n"
    "print('executable=' + sys.executable)\n"
    "paths = sysconfig.get_paths()\n"
    "for p in dict.fromkeys([paths['purelib'], paths['platlib']]):\n"
    "    print('site=' + p)\n";

static void parse_config_line(PythonConfig *cfg, char *line)
{
    line[strcspn(line, "\r\n")] = '\0';
    char *value = strchr(line, '=');
    if (!value)
        return;
    *value++ = '\0';
    if (strcmp(line, "version") == 0)
        snprintf(cfg->version, sizeof cfg->version, "%s", value);
    else if (strcmp(line, "libpython") == 0)
        snprintf(cfg->libpython, sizeof cfg->libpython, "%s", value);
    else if (strcmp(line, "home") == 0)
        snprintf(cfg->home, sizeof cfg->home, "%s", value);
    else if (strcmp(line, "executable") == 0)
        snprintf(cfg->executable, sizeof cfg->executable, "%s", value);
    else if (strcmp(line, "site") == 0 && cfg->n_sites < 8)
        snprintf(cfg->sites[cfg->n_sites++], sizeof cfg->sites[0], "%s", value);
}

static void read_config(PythonConfig *cfg, FILE *in)
{
    char line[4200];
    while (fgets(line, sizeof line, in))
        parse_config_line(cfg, line);
}

static int ends_with(const char *s, const char *tail)
{
    size_t n = strlen(s), m = strlen(tail);
    return n >= m && strcmp(s + n - m, tail) == 0;
}

/* The Python to start: LEAFSPRING_FMU_PYTHON (a python executable, or a libpython),
 * else resources/python.cfg. 0, or -1 with `why` filled. */
static int python_config(const char *resources, PythonConfig *cfg, char *why, size_t why_size)
{
    memset(cfg, 0, sizeof *cfg);
    const char *chosen = getenv("LEAFSPRING_FMU_PYTHON");
    if (chosen && *chosen) {
        if (strstr(chosen, ".so")) {   /* a libpython: its prefix is two folders up */
            snprintf(cfg->libpython, sizeof cfg->libpython, "%s", chosen);
            snprintf(cfg->home, sizeof cfg->home, "%s", chosen);
            for (int up = 0; up < 2; up++) {
                char *slash = strrchr(cfg->home, '/');
                if (slash) *slash = '\0';
            }
            return 0;
        }
        char command[4400];
        snprintf(command, sizeof command, "'%s' -I -c \"$LEAFSPRING_FMU_DESCRIBE\"", chosen);
        setenv("LEAFSPRING_FMU_DESCRIBE", DESCRIBE_PYTHON, 1);
        FILE *out = popen(command, "r");
        if (out) {
            read_config(cfg, out);
            pclose(out);
        }
        unsetenv("LEAFSPRING_FMU_DESCRIBE");
        if (!cfg->libpython[0] || ends_with(cfg->libpython, "/")) {
            snprintf(why, why_size, "LEAFSPRING_FMU_PYTHON = '%s': not a python executable "
                     "with a shared libpython (nor a libpython*.so)", chosen);
            return -1;
        }
        return 0;
    }
    char path[4200];
    snprintf(path, sizeof path, "%s/python.cfg", resources);
    FILE *in = fopen(path, "r");
    if (!in) {
        snprintf(why, why_size, "%s: cannot be read, and LEAFSPRING_FMU_PYTHON is not set "
                 "(`leafspring host-env FMU` tells what to set)", path);
        return -1;
    }
    read_config(cfg, in);
    fclose(in);
    if (!cfg->libpython[0]) {
        snprintf(why, why_size, "%s: no libpython= line", path);
        return -1;
    }
    return 0;
}

static int resolve_api(void *library, char *why, size_t why_size)
{
#define PY_API_RESOLVE(ret, name, args)                                                  \
    if (!(*(void **)&py.name = dlsym(library, #name))) {                                 \
        snprintf(why, why_size, "the Python C-API function %s was not found", #name);    \
        return -1;                                                                       \
    }
    PY_API(PY_API_RESOLVE)
#undef PY_API_RESOLVE
    /* public from 3.13, private before: either tells that the interpreter is going */
    *(void **)&py.is_finalizing = dlsym(library, "Py_IsFinalizing");
    if (!py.is_finalizing)
        *(void **)&py.is_finalizing = dlsym(library, "_Py_IsFinalizing");
    return 0;
}

static int status_failed(PyStatus status, const char *what, char *why, size_t why_size)
{
    if (!py.PyStatus_Exception(status))
        return 0;
    snprintf(why, why_size, "%s: %s", what, status.err_msg ? status.err_msg : "failed");
    return -1;
}

/* Start the interpreter of `cfg` (its libpython is loaded, `py` resolved). */
static int start_python(const PythonConfig *cfg, char *why, size_t why_size)
{
    char compiled[16];
    snprintf(compiled, sizeof compiled, "%d.%d.", PY_MAJOR_VERSION, PY_MINOR_VERSION);
    if (strncmp(py.Py_GetVersion(), compiled, strlen(compiled)) != 0) {
        /* PyConfig's layout is that of the headers this layer was compiled with */
        snprintf(why, why_size, "%s is Python %.8s: this FMU's layer was built for Python %d.%d",
                 cfg->libpython, py.Py_GetVersion(), PY_MAJOR_VERSION, PY_MINOR_VERSION);
        return -1;
    }
    PyConfig config;
    py.PyConfig_InitPythonConfig(&config);
    config.install_signal_handlers = 0;   /* the host's signals stay the host's */
    config.parse_argv = 0;
    int failed = 0;
    if (cfg->home[0])
        failed = status_failed(py.PyConfig_SetBytesString(&config, &config.home, cfg->home),
                               "PyConfig home", why, why_size);
    /* a real executable keeps getpath and site from taking whatever python is on PATH */
    if (!failed && cfg->executable[0])
        failed = status_failed(py.PyConfig_SetBytesString(&config, &config.executable, cfg->executable),
                               "PyConfig executable", why, why_size);
    if (!failed)
        failed = status_failed(py.Py_InitializeFromConfig(&config), "Py_InitializeFromConfig", why, why_size);
    py.PyConfig_Clear(&config);
    return failed ? -1 : 0;
}

static void flush_python_at_exit(void)
{
    /* the interpreter is never finalized: at least what the slave printed gets out */
    if (!python_ready || !py.Py_IsInitialized() || (py.is_finalizing && py.is_finalizing()))
        return;
    PyGILState_STATE gil = py.PyGILState_Ensure();
    PyObject *r = py.PyObject_CallFunctionObjArgs(helper("flush_standard_streams"), NULL);
    if (r) py.Py_DecRef(r); else py.PyErr_Clear();
    py.PyGILState_Release(gil);
}

/* Load the helpers; with `cfg`, also add its site folders. GIL held. */
static int load_helpers(const PythonConfig *cfg, char *why, size_t why_size)
{
    PyObject *ns = py.PyDict_New();
    if (!ns || py.PyDict_SetItemString(ns, "__builtins__", py.PyEval_GetBuiltins()) != 0)
        goto failed;
    PyObject *r = py.PyRun_StringFlags(HELPERS, Py_file_input, ns, ns, NULL);
    if (!r)
        goto failed;
    py.Py_DecRef(r);
    helpers = ns;
    none_object = py.PyDict_GetItemString(ns, "NONE");
    if (cfg && cfg->n_sites > 0) {
        PyObject *paths = py.PyList_New(cfg->n_sites);
        for (int i = 0; paths && i < cfg->n_sites; i++)
            py.PyList_SetItem(paths, i, py.PyUnicode_FromString(cfg->sites[i]));
        r = paths ? py.PyObject_CallFunctionObjArgs(helper("add_site_dirs"), paths, NULL) : NULL;
        if (paths) py.Py_DecRef(paths);
        if (!r)
            goto failed;
        py.Py_DecRef(r);
    }
    return 0;
failed:
    py.PyErr_Clear();
    snprintf(why, why_size, "the layer's Python helpers could not be loaded");
    return -1;
}

/* Make sure an interpreter runs and `py` is resolved: the process's, else ours. */
static int ensure_python(const char *resources, char *why, size_t why_size)
{
    pthread_mutex_lock(&python_lock);
    int result = 0;
    if (python_ready)
        goto done;
    PythonConfig cfg;
    const PythonConfig *site_config = NULL;
    int (*is_initialized)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    if (is_initialized && is_initialized()) {
        result = resolve_api(RTLD_DEFAULT, why, why_size);   /* the host's Python */
    } else {
        if ((result = python_config(resources, &cfg, why, why_size)) != 0)
            goto done;
        /* RTLD_GLOBAL: numpy's and every other extension module resolve against it */
        void *library = dlopen(cfg.libpython, RTLD_NOW | RTLD_GLOBAL);
        if (!library) {
            snprintf(why, why_size, "libpython '%s' could not be loaded: %s "
                     "(`leafspring host-env FMU` tells what to set)", cfg.libpython, dlerror());
            result = -1;
            goto done;
        }
        if ((result = resolve_api(library, why, why_size)) != 0)
            goto done;
        if (!py.Py_IsInitialized()) {
            if ((result = start_python(&cfg, why, why_size)) != 0)
                goto done;
            python_started_here = 1;
            site_config = &cfg;
            py.PyEval_SaveThread();   /* the GIL is taken per call, from any thread */
        }
    }
    if (result == 0) {
        PyGILState_STATE gil = py.PyGILState_Ensure();
        result = load_helpers(site_config, why, why_size);
        py.PyGILState_Release(gil);
    }
    if (result == 0) {
        python_ready = 1;
        if (python_started_here)
            atexit(flush_python_at_exit);
    }
done:
    pthread_mutex_unlock(&python_lock);
    return result;
}

/* The interpreter can still be called (a Python host may have finalized it). */
static int python_alive(void)
{
    return python_ready && py.Py_IsInitialized() && !(py.is_finalizing && py.is_finalizing());
}

/* ------------------------------------------------------------------ helpers of calls */

static char *copy_string(const char *s)
{
    size_t n = strlen(s ? s : "") + 1;
    char *copy = malloc(n);
    if (copy) memcpy(copy, s ? s : "", n);
    return copy;
}

/* file:///a%20b/resources -> /a b/resources */
static char *resource_path(const char *uri)
{
    const char *p = uri ? uri : "";
    if (strncmp(p, "file://", 7) == 0) {
        p += 7;
        if (strncmp(p, "localhost/", 10) == 0) p += 9;
    } else if (strncmp(p, "file:", 5) == 0) {
        p += 5;
    }
    char *path = malloc(strlen(p) + 1), *out = path;
    if (!path) return NULL;
    for (; *p; p++) {
        unsigned hex;
        if (p[0] == '%' && p[1] && p[2] && sscanf(p + 1, "%2x", &hex) == 1) {
            *out++ = (char)hex;
            p += 2;
        } else {
            *out++ = *p;
        }
    }
    *out = '\0';
    size_t n = strlen(path);
    while (n > 1 && path[n - 1] == '/') path[--n] = '\0';
    return path;
}

static PyObject *vr_list(const fmi2ValueReference vr[], size_t nvr)
{
    PyObject *list = py.PyList_New((Py_ssize_t)nvr);
    for (size_t i = 0; list && i < nvr; i++) {
        PyObject *item = py.PyLong_FromUnsignedLong(vr[i]);
        if (!item) { py.Py_DecRef(list); return NULL; }
        py.PyList_SetItem(list, (Py_ssize_t)i, item);
    }
    return list;
}

static void drop(PyObject **object)
{
    if (*object) { py.Py_DecRef(*object); *object = NULL; }
}

static void drop_slave(Instance *inst)
{
    drop(&inst->do_step);
    drop(&inst->get_real);
    drop(&inst->set_real);
    drop(&inst->log_queue);
    drop(&inst->string_values);
    drop(&inst->serialized_state);
    drop(&inst->serialized_bytes);
    drop(&inst->slave);
}

/* A new slave object, as pythonfmu makes it. GIL held. */
static fmi2Status new_slave(Instance *inst)
{
    PyObject *args = py.PyTuple_New(0), *kwargs = py.PyDict_New();
    PyObject *name = py.PyUnicode_FromString(inst->name);
    PyObject *resources = py.PyUnicode_FromString(inst->resources);
    PyObject *visible = py.PyBool_FromLong(inst->visible);
    PyObject *slave = NULL;
    if (args && kwargs && name && resources && visible
        && py.PyDict_SetItemString(kwargs, "instance_name", name) == 0
        && py.PyDict_SetItemString(kwargs, "resources", resources) == 0
        && py.PyDict_SetItemString(kwargs, "visible", visible) == 0
        && py.PyDict_SetItemString(kwargs, "logger", none_object) == 0)
        slave = py.PyObject_Call(inst->slave_class, args, kwargs);
    PyObject *made[] = {args, kwargs, name, resources, visible};
    for (size_t i = 0; i < sizeof made / sizeof made[0]; i++)
        if (made[i]) py.Py_DecRef(made[i]);
    if (!slave)
        return python_failed(inst, "creating the slave");
    drop_slave(inst);
    inst->slave = slave;
    PyObject *queue_getter = py.PyObject_GetAttrString(slave, "_get_log_queue");
    inst->log_queue = queue_getter ? py.PyObject_CallFunctionObjArgs(queue_getter, NULL) : NULL;
    if (queue_getter) py.Py_DecRef(queue_getter);
    inst->do_step = py.PyObject_GetAttrString(slave, "do_step");
    inst->get_real = inst->do_step ? py.PyObject_GetAttrString(slave, "get_real") : NULL;
    inst->set_real = inst->get_real ? py.PyObject_GetAttrString(slave, "set_real") : NULL;
    if (!inst->log_queue || !inst->set_real)
        return python_failed(inst, "reading the slave's methods");
    forward_log(inst);
    return fmi2OK;
}

/* Every call but instantiation: the GIL, or fmi2Error if Python is gone. */
#define ENTER(inst, what)                                                                \
    if (!(inst)) return fmi2Error;                                                       \
    if (!python_alive()) {                                                               \
        log_error(inst, fmi2Error, "%s: the Python interpreter has been finalized", what); \
        return fmi2Error;                                                                \
    }                                                                                    \
    PyGILState_STATE gil_ = py.PyGILState_Ensure()
#define LEAVE(inst, status)                                                              \
    do {                                                                                 \
        fmi2Status status_ = (status);   /* evaluated with the GIL held */              \
        forward_log(inst);                                                               \
        py.PyGILState_Release(gil_);                                                     \
        return status_;                                                                  \
    } while (0)

/* Call a slave method by name with the given arguments (new refs, consumed). */
static fmi2Status call_method(Instance *inst, const char *method, PyObject *a, PyObject *b)
{
    PyObject *bound = py.PyObject_GetAttrString(inst->slave, method);
    PyObject *r = bound ? py.PyObject_CallFunctionObjArgs(bound, a, b, NULL) : NULL;
    if (bound) py.Py_DecRef(bound);
    if (a) py.Py_DecRef(a);
    if (b) py.Py_DecRef(b);
    if (!r)
        return python_failed(inst, method);
    py.Py_DecRef(r);
    return fmi2OK;
}

/* ------------------------------------------------------------------ FMI 2.0 functions */

FMI2_EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
FMI2_EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

FMI2_EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType,
                                          fmi2String fmuGUID, fmi2String fmuResourceLocation,
                                          const fmi2CallbackFunctions *functions,
                                          fmi2Boolean visible, fmi2Boolean loggingOn)
{
    (void)fmuGUID;
    if (!functions)
        return NULL;
    Instance *inst = calloc(1, sizeof *inst);
    if (!inst)
        return NULL;
    inst->callbacks = *functions;
    inst->name = copy_string(instanceName);
    inst->resources = resource_path(fmuResourceLocation);
    inst->visible = visible == fmi2True;
    inst->logging_on = loggingOn == fmi2True;
    inst->last_successful_time = 0.0;
    char why[4400];
    if (!inst->name || !inst->resources) {
        free(inst->name); free(inst->resources); free(inst);
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        log_error(inst, fmi2Error, "fmuType = %d: this FMU is co-simulation only (fmi2CoSimulation = 1)",
                  (int)fmuType);
        goto failed;
    }
    if (ensure_python(inst->resources, why, sizeof why) != 0) {
        log_error(inst, fmi2Fatal, "no Python for this FMU: %s", why);
        goto failed;
    }
    char module[512] = "", path[4200];
    snprintf(path, sizeof path, "%s/slavemodule.txt", inst->resources);
    FILE *in = fopen(path, "r");
    if (in) {
        if (fgets(module, sizeof module, in)) module[strcspn(module, "\r\n")] = '\0';
        fclose(in);
    }
    if (!module[0]) {
        log_error(inst, fmi2Fatal, "%s: cannot be read or is empty (it names the slave's module)", path);
        goto failed;
    }
    if (!python_alive()) {
        log_error(inst, fmi2Fatal, "the Python interpreter has been finalized");
        goto failed;
    }
    PyGILState_STATE gil = py.PyGILState_Ensure();
    PyObject *resources = py.PyUnicode_FromString(inst->resources);
    PyObject *name = py.PyUnicode_FromString(module);
    inst->slave_class = resources && name
        ? py.PyObject_CallFunctionObjArgs(helper("slave_class"), resources, name, NULL) : NULL;
    if (resources) py.Py_DecRef(resources);
    if (name) py.Py_DecRef(name);
    fmi2Status status = inst->slave_class ? new_slave(inst) : python_failed(inst, "finding the slave class");
    if (status != fmi2OK) {
        drop_slave(inst);
        drop(&inst->slave_class);
    }
    py.PyGILState_Release(gil);
    if (status == fmi2OK)
        return inst;
failed:
    free(inst->name);
    free(inst->resources);
    free(inst);
    return NULL;
}

static void free_categories(Instance *inst)
{
    for (size_t i = 0; i < inst->n_categories; i++)
        free(inst->categories[i]);
    free(inst->categories);
    inst->categories = NULL;
    inst->n_categories = 0;
}

FMI2_EXPORT void fmi2FreeInstance(fmi2Component c)
{
    Instance *inst = c;
    if (!inst)
        return;
    if (python_alive()) {   /* else the interpreter's objects are gone with it */
        PyGILState_STATE gil = py.PyGILState_Ensure();
        drop_slave(inst);
        drop(&inst->slave_class);
        py.PyGILState_Release(gil);
    }
    free_categories(inst);
    free(inst->name);
    free(inst->resources);
    free(inst);
}

FMI2_EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn,
                                           size_t nCategories, const fmi2String categories[])
{
    Instance *inst = c;
    if (!inst)
        return fmi2Error;
    free_categories(inst);
    inst->logging_on = loggingOn == fmi2True;
    if (nCategories > 0 && categories) {
        inst->categories = calloc(nCategories, sizeof(char *));
        if (!inst->categories)
            return fmi2Error;
        for (size_t i = 0; i < nCategories; i++)
            inst->categories[inst->n_categories++] = copy_string(categories[i]);
    }
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                                           fmi2Real tolerance, fmi2Real startTime,
                                           fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance *inst = c;
    ENTER(inst, "fmi2SetupExperiment");
    PyObject *args[] = {py.PyFloat_FromDouble(startTime), py.PyFloat_FromDouble(stopTime),
                        py.PyFloat_FromDouble(tolerance), py.PyBool_FromLong(stopTimeDefined),
                        py.PyBool_FromLong(toleranceDefined)};
    PyObject *r = args[0] && args[1] && args[2] && args[3] && args[4]
        ? py.PyObject_CallFunctionObjArgs(helper("setup_experiment"), inst->slave, args[0],
                                          args[1], args[2], args[3], args[4], NULL)
        : NULL;
    for (size_t i = 0; i < sizeof args / sizeof args[0]; i++)
        if (args[i]) py.Py_DecRef(args[i]);
    fmi2Status status = r ? fmi2OK : python_failed(inst, "setup_experiment");
    if (r) py.Py_DecRef(r);
    inst->last_successful_time = startTime;
    LEAVE(inst, status);
}

FMI2_EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    Instance *inst = c;
    ENTER(inst, "fmi2EnterInitializationMode");
    LEAVE(inst, call_method(inst, "enter_initialization_mode", NULL, NULL));
}

FMI2_EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    Instance *inst = c;
    ENTER(inst, "fmi2ExitInitializationMode");
    LEAVE(inst, call_method(inst, "exit_initialization_mode", NULL, NULL));
}

FMI2_EXPORT fmi2Status fmi2Terminate(fmi2Component c)
{
    Instance *inst = c;
    ENTER(inst, "fmi2Terminate");
    LEAVE(inst, call_method(inst, "terminate", NULL, NULL));
}

FMI2_EXPORT fmi2Status fmi2Reset(fmi2Component c)
{
    Instance *inst = c;
    ENTER(inst, "fmi2Reset");
    inst->last_successful_time = 0.0;
    LEAVE(inst, new_slave(inst));   /* a fresh slave object, as pythonfmu does */
}

/* get_<kind>(vrs) -> sequence of nvr values, each converted by `store`. */
typedef int (*StoreValue)(PyObject *value, void *values, size_t i);

static int store_real(PyObject *v, void *values, size_t i)
{
    double x = py.PyFloat_AsDouble(v);
    ((fmi2Real *)values)[i] = x;
    return x == -1.0 && py.PyErr_Occurred() ? -1 : 0;
}

static int store_integer(PyObject *v, void *values, size_t i)
{
    long x = py.PyLong_AsLong(v);
    ((fmi2Integer *)values)[i] = (fmi2Integer)x;
    return x == -1 && py.PyErr_Occurred() ? -1 : 0;
}

static int store_boolean(PyObject *v, void *values, size_t i)
{
    int x = py.PyObject_IsTrue(v);
    ((fmi2Boolean *)values)[i] = x > 0 ? fmi2True : fmi2False;
    return x < 0 ? -1 : 0;
}

static int store_string(PyObject *v, void *values, size_t i)
{
    const char *x = py.PyUnicode_AsUTF8(v);   /* alive while string_values holds v */
    ((fmi2String *)values)[i] = x;
    return x ? 0 : -1;
}

static fmi2Status get_values(Instance *inst, PyObject *getter, const char *method,
                             const fmi2ValueReference vr[], size_t nvr, void *values,
                             StoreValue store)
{
    if (nvr == 0)
        return fmi2OK;
    PyObject *vrs = vr_list(vr, nvr);
    PyObject *bound = getter ? getter : py.PyObject_GetAttrString(inst->slave, method);
    PyObject *got = vrs && bound ? py.PyObject_CallFunctionObjArgs(bound, vrs, NULL) : NULL;
    if (bound && !getter) py.Py_DecRef(bound);
    if (vrs) py.Py_DecRef(vrs);
    if (!got)
        return python_failed(inst, method);
    fmi2Status status = fmi2OK;
    Py_ssize_t n = py.PySequence_Size(got);
    if (n != (Py_ssize_t)nvr) {
        if (n < 0) py.PyErr_Clear();
        log_error(inst, fmi2Error, "%s returned %zd values for %zu value references", method, n, nvr);
        status = fmi2Error;
    }
    for (size_t i = 0; status == fmi2OK && i < nvr; i++) {
        PyObject *item = py.PySequence_GetItem(got, (Py_ssize_t)i);
        if (!item || store(item, values, i) != 0)
            status = python_failed(inst, method);
        if (item) py.Py_DecRef(item);
    }
    if (store == store_string && status == fmi2OK) {
        drop(&inst->string_values);
        inst->string_values = got;   /* the strings handed out stay valid until the next call */
    } else {
        py.Py_DecRef(got);
    }
    return status;
}

typedef PyObject *(*MakeValue)(const void *values, size_t i);

static PyObject *make_real(const void *values, size_t i)
{
    return py.PyFloat_FromDouble(((const fmi2Real *)values)[i]);
}

static PyObject *make_integer(const void *values, size_t i)
{
    return py.PyLong_FromLong(((const fmi2Integer *)values)[i]);
}

static PyObject *make_boolean(const void *values, size_t i)
{
    return py.PyBool_FromLong(((const fmi2Boolean *)values)[i]);
}

static PyObject *make_string(const void *values, size_t i)
{
    const char *s = ((const fmi2String *)values)[i];
    return py.PyUnicode_FromString(s ? s : "");
}

static fmi2Status set_values(Instance *inst, PyObject *setter, const char *method,
                             const fmi2ValueReference vr[], size_t nvr, const void *values,
                             MakeValue make)
{
    if (nvr == 0)
        return fmi2OK;
    PyObject *vrs = vr_list(vr, nvr);
    PyObject *list = py.PyList_New((Py_ssize_t)nvr);
    for (size_t i = 0; list && i < nvr; i++) {
        PyObject *item = make(values, i);
        if (!item) { py.Py_DecRef(list); list = NULL; break; }
        py.PyList_SetItem(list, (Py_ssize_t)i, item);
    }
    PyObject *bound = setter ? setter : py.PyObject_GetAttrString(inst->slave, method);
    PyObject *r = vrs && list && bound ? py.PyObject_CallFunctionObjArgs(bound, vrs, list, NULL) : NULL;
    if (bound && !setter) py.Py_DecRef(bound);
    if (vrs) py.Py_DecRef(vrs);
    if (list) py.Py_DecRef(list);
    if (!r)
        return python_failed(inst, method);
    py.Py_DecRef(r);
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    Instance *inst = c;
    ENTER(inst, "fmi2GetReal");
    LEAVE(inst, get_values(inst, inst->get_real, "get_real", vr, nvr, value, store_real));
}

FMI2_EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    Instance *inst = c;
    ENTER(inst, "fmi2GetInteger");
    LEAVE(inst, get_values(inst, NULL, "get_integer", vr, nvr, value, store_integer));
}

FMI2_EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    Instance *inst = c;
    ENTER(inst, "fmi2GetBoolean");
    LEAVE(inst, get_values(inst, NULL, "get_boolean", vr, nvr, value, store_boolean));
}

FMI2_EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    Instance *inst = c;
    ENTER(inst, "fmi2GetString");
    LEAVE(inst, get_values(inst, NULL, "get_string", vr, nvr, (void *)value, store_string));
}

FMI2_EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    Instance *inst = c;
    ENTER(inst, "fmi2SetReal");
    LEAVE(inst, set_values(inst, inst->set_real, "set_real", vr, nvr, value, make_real));
}

FMI2_EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    Instance *inst = c;
    ENTER(inst, "fmi2SetInteger");
    LEAVE(inst, set_values(inst, NULL, "set_integer", vr, nvr, value, make_integer));
}

FMI2_EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    Instance *inst = c;
    ENTER(inst, "fmi2SetBoolean");
    LEAVE(inst, set_values(inst, NULL, "set_boolean", vr, nvr, value, make_boolean));
}

FMI2_EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    Instance *inst = c;
    ENTER(inst, "fmi2SetString");
    LEAVE(inst, set_values(inst, NULL, "set_string", vr, nvr, value, make_string));
}

FMI2_EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                                  fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    Instance *inst = c;
    ENTER(inst, "fmi2DoStep");
    PyObject *t = py.PyFloat_FromDouble(currentCommunicationPoint);
    PyObject *h = py.PyFloat_FromDouble(communicationStepSize);
    PyObject *r = t && h ? py.PyObject_CallFunctionObjArgs(inst->do_step, t, h, NULL) : NULL;
    if (t) py.Py_DecRef(t);
    if (h) py.Py_DecRef(h);
    fmi2Status status;
    if (!r) {
        status = python_failed(inst, "do_step");
    } else {
        int ok = py.PyObject_IsTrue(r);   /* True: done; False: discarded (pythonfmu's contract) */
        py.Py_DecRef(r);
        status = ok > 0 ? fmi2OK : ok == 0 ? fmi2Discard : python_failed(inst, "do_step's result");
    }
    inst->last_successful_time = currentCommunicationPoint + (status == fmi2OK ? communicationStepSize : 0.0);
    LEAVE(inst, status);
}

FMI2_EXPORT fmi2Status fmi2CancelStep(fmi2Component c)
{
    log_error(c, fmi2Error, "fmi2CancelStep: not supported (doStep is synchronous)");
    return fmi2Error;
}

FMI2_EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)value;
    log_error(c, fmi2Discard, "fmi2GetStatus(%d): not supported (doStep is synchronous)", (int)s);
    return fmi2Discard;
}

FMI2_EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    Instance *inst = c;
    if (!inst || !value)
        return fmi2Error;
    if (s != fmi2LastSuccessfulTime) {
        log_error(inst, fmi2Discard, "fmi2GetRealStatus(%d): allowed only fmi2LastSuccessfulTime (2)", (int)s);
        return fmi2Discard;
    }
    *value = inst->last_successful_time;
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)value;
    log_error(c, fmi2Discard, "fmi2GetIntegerStatus(%d): no integer status", (int)s);
    return fmi2Discard;
}

FMI2_EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    if (!c || !value)
        return fmi2Error;
    if (s != fmi2Terminated) {
        log_error(c, fmi2Discard, "fmi2GetBooleanStatus(%d): allowed only fmi2Terminated (3)", (int)s);
        return fmi2Discard;
    }
    *value = fmi2False;   /* a pythonfmu slave has no way to ask for the end */
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)value;
    log_error(c, fmi2Discard, "fmi2GetStringStatus(%d): no string status", (int)s);
    return fmi2Discard;
}

FMI2_EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                   const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    log_error(c, fmi2Error, "fmi2SetRealInputDerivatives: not supported (canInterpolateInputs is false)");
    return fmi2Error;
}

FMI2_EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                    const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    log_error(c, fmi2Error, "fmi2GetRealOutputDerivatives: not supported (maxOutputDerivativeOrder is 0)");
    return fmi2Error;
}

FMI2_EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[], size_t nUnknown,
                                                    const fmi2ValueReference vKnown[], size_t nKnown,
                                                    const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown; (void)nUnknown; (void)vKnown; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    log_error(c, fmi2Error, "fmi2GetDirectionalDerivative: not supported (providesDirectionalDerivative is false)");
    return fmi2Error;
}

/* ------------------------------------------------------------------ FMU state */

FMI2_EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    Instance *inst = c;
    if (!state) return fmi2Error;
    ENTER(inst, "fmi2GetFMUstate");
    PyObject *method = py.PyObject_GetAttrString(inst->slave, "_get_fmu_state");
    PyObject *got = method ? py.PyObject_CallFunctionObjArgs(method, NULL) : NULL;
    if (method) py.Py_DecRef(method);
    if (!got)
        LEAVE(inst, python_failed(inst, "_get_fmu_state"));
    if (*state) {   /* a state handed out before: the spec lets the FMU reuse it */
        if (*state == inst->serialized_state) {
            drop(&inst->serialized_state);
            drop(&inst->serialized_bytes);
        }
        py.Py_DecRef(*state);
    }
    *state = got;
    LEAVE(inst, fmi2OK);
}

FMI2_EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    Instance *inst = c;
    if (!state) {
        log_error(inst, fmi2Error, "fmi2SetFMUstate: state = NULL (allowed: a state from fmi2GetFMUstate)");
        return fmi2Error;
    }
    ENTER(inst, "fmi2SetFMUstate");
    /* the slave answers False for a state it refuses (and has logged why): fmi2Error;
       None (pythonfmu's Fmi2Slave) or True: taken */
    PyObject *bound = py.PyObject_GetAttrString(inst->slave, "_set_fmu_state");
    PyObject *r = bound ? py.PyObject_CallFunctionObjArgs(bound, (PyObject *)state, NULL) : NULL;
    if (bound) py.Py_DecRef(bound);
    if (!r)
        LEAVE(inst, python_failed(inst, "_set_fmu_state"));
    int refused = r != none_object && py.PyObject_IsTrue(r) == 0;
    py.Py_DecRef(r);
    LEAVE(inst, refused ? fmi2Error : fmi2OK);
}

FMI2_EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    Instance *inst = c;
    if (!state || !*state) return fmi2OK;
    ENTER(inst, "fmi2FreeFMUstate");
    if (*state == inst->serialized_state) {
        drop(&inst->serialized_state);
        drop(&inst->serialized_bytes);
    }
    py.Py_DecRef(*state);
    *state = NULL;
    LEAVE(inst, fmi2OK);
}

/* The bytes of `state` (class method _fmu_state_to_bytes), made once for the
 * size and the copy that follows. GIL held. */
static fmi2Status serialized(Instance *inst, PyObject *state, char **bytes, Py_ssize_t *size)
{
    if (state != inst->serialized_state) {
        PyObject *method = py.PyObject_GetAttrString(inst->slave_class, "_fmu_state_to_bytes");
        PyObject *got = method ? py.PyObject_CallFunctionObjArgs(method, state, NULL) : NULL;
        if (method) py.Py_DecRef(method);
        if (!got)
            return python_failed(inst, "_fmu_state_to_bytes");
        drop(&inst->serialized_state);
        drop(&inst->serialized_bytes);
        py.Py_IncRef(state);
        inst->serialized_state = state;
        inst->serialized_bytes = got;
    }
    if (py.PyBytes_AsStringAndSize(inst->serialized_bytes, bytes, size) != 0) {
        drop(&inst->serialized_state);
        drop(&inst->serialized_bytes);
        return python_failed(inst, "_fmu_state_to_bytes (the result must be bytes)");
    }
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    Instance *inst = c;
    if (!state || !size) return fmi2Error;
    ENTER(inst, "fmi2SerializedFMUstateSize");
    char *bytes;
    Py_ssize_t n;
    fmi2Status status = serialized(inst, state, &bytes, &n);
    if (status == fmi2OK) *size = (size_t)n;
    LEAVE(inst, status);
}

FMI2_EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte out[], size_t size)
{
    Instance *inst = c;
    if (!state || (!out && size > 0)) return fmi2Error;
    ENTER(inst, "fmi2SerializeFMUstate");
    char *bytes;
    Py_ssize_t n;
    fmi2Status status = serialized(inst, state, &bytes, &n);
    if (status == fmi2OK && (size_t)n > size) {
        log_error(inst, fmi2Error, "fmi2SerializeFMUstate: size = %zu, the state needs %zd bytes "
                  "(fmi2SerializedFMUstateSize)", size, n);
        status = fmi2Error;
    }
    if (status == fmi2OK)
        memcpy(out, bytes, (size_t)n);
    drop(&inst->serialized_state);
    drop(&inst->serialized_bytes);
    LEAVE(inst, status);
}

FMI2_EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                               fmi2FMUstate *state)
{
    Instance *inst = c;
    if (!state || (!serializedState && size > 0)) return fmi2Error;
    ENTER(inst, "fmi2DeSerializeFMUstate");
    PyObject *data = py.PyBytes_FromStringAndSize(serializedState, (Py_ssize_t)size);
    PyObject *method = py.PyObject_GetAttrString(inst->slave_class, "_fmu_state_from_bytes");
    PyObject *got = data && method ? py.PyObject_CallFunctionObjArgs(method, data, NULL) : NULL;
    if (method) py.Py_DecRef(method);
    if (data) py.Py_DecRef(data);
    if (!got)
        LEAVE(inst, python_failed(inst, "_fmu_state_from_bytes"));
    *state = got;
    LEAVE(inst, fmi2OK);
}
