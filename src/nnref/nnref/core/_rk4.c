/*
 * Compiled twin of nnref.core.plant: one control period of the plant, eqs. (1)-(2) of the
 * paper, integrated with classical RK4 sub-steps at constant torque.
 *
 * The Python functions in plant.py (Plant.step, _dynamics) and wall.py (Wall.contact_force)
 * are the reference; this file repeats their floating-point operations one for one, in the
 * same order, with the same libm functions (sin, cos, tanh), so the result is bit for bit the
 * same (tests/core/test_core_plant_kernel.py compares the two). Build flags keep it that way:
 * no -ffast-math, -ffp-contract=off (no fused multiply-add), -fno-builtin-sin/cos (no merging
 * of sin and cos into sincos).
 *
 * The contact law is written once here (contact_force, every profile), as it is once in
 * Python (Wall.contact_force).
 *
 * Python API (METH_FASTCALL, no keyword arguments):
 *   model(constants) -> model
 *     constants: {name: value}, the dict built by nnref.core.plant.kernel_constants; every
 *     name of FIELDS below, no other (the profile by its name, e.g. 'flat').
 *   step(state, tau1, tau2, model) -> (q1, q2, qd1, qd2)
 *     state: (q1, q2, qd1, qd2) [rad, rad/s]; tau1, tau2: joint torques held constant [N m].
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stddef.h>
#include <string.h>

typedef struct {
  double a1, a2, a3, g1, g2, l1, l2;
  double b1, b2, c1, c2, vs;
  int profile;
  double position, stiffness, slope, amplitude, wavelength;
  double h;
  long substeps;
} Model;

/* The constants of a Model by name: the keys of nnref.core.plant.kernel_constants. */
typedef enum { REAL, COUNT, PROFILE } Kind;
static const struct {
  const char *name;
  size_t offset;
  Kind kind;
} FIELDS[] = {
  /* arm (TwoLinkArm.a1, a2, a3, g1, g2, l1, l2) */
  {"a1", offsetof(Model, a1), REAL}, {"a2", offsetof(Model, a2), REAL},
  {"a3", offsetof(Model, a3), REAL}, {"g1", offsetof(Model, g1), REAL},
  {"g2", offsetof(Model, g2), REAL}, {"l1", offsetof(Model, l1), REAL},
  {"l2", offsetof(Model, l2), REAL},
  /* friction (JointFriction: viscous b, Coulomb c per joint, velocity_scale) */
  {"viscous1", offsetof(Model, b1), REAL}, {"viscous2", offsetof(Model, b2), REAL},
  {"coulomb1", offsetof(Model, c1), REAL}, {"coulomb2", offsetof(Model, c2), REAL},
  {"velocity_scale", offsetof(Model, vs), REAL},
  /* wall (Wall: profile by name, position, stiffness, slope, amplitude, wavelength) */
  {"profile", offsetof(Model, profile), PROFILE},
  {"position", offsetof(Model, position), REAL},
  {"stiffness", offsetof(Model, stiffness), REAL}, {"slope", offsetof(Model, slope), REAL},
  {"amplitude", offsetof(Model, amplitude), REAL},
  {"wavelength", offsetof(Model, wavelength), REAL},
  /* integration (sub-step h [s], number of sub-steps) */
  {"h", offsetof(Model, h), REAL}, {"substeps", offsetof(Model, substeps), COUNT},
};
#define N_FIELDS (sizeof(FIELDS) / sizeof(FIELDS[0]))
/* nnref.core.wall.PROFILES, in the order of the branches of contact_force */
static const char *const PROFILES[] = {"flat", "sloped", "sinusoidal"};
#define N_PROFILES (sizeof(PROFILES) / sizeof(PROFILES[0]))

/* Wall.contact_force(x, y) with Wall.surface(y): F_e the tool exerts on the wall [N]. */
static void contact_force(const Model *m, double x, double y, double *fx, double *fy)
{
  double s, ds;
  if (m->profile == 0) {
    s = m->position;
    ds = 0.0;
  } else if (m->profile == 1) {
    s = m->position + m->slope * y;
    ds = m->slope;
  } else {
    double k = 2.0 * M_PI / m->wavelength;
    s = m->position + m->amplitude * sin(k * y);
    ds = m->amplitude * k * cos(k * y);
  }
  double gap = x - s;
  if (gap <= 0.0) {
    *fx = 0.0;
    *fy = 0.0;
    return;
  }
  if (ds == 0.0) {
    *fx = m->stiffness * gap;
    *fy = 0.0;
    return;
  }
  double inv_norm2 = 1.0 / (1.0 + ds * ds);
  double magnitude = m->stiffness * gap * inv_norm2;
  *fx = magnitude;
  *fy = -magnitude * ds;
}

/* _dynamics(...).accelerations: qdd = D(q)^-1 (tau - C qd - G - tau_f - J^T F_e). */
static void accelerations(const Model *m, double q1, double q2, double qd1, double qd2,
                          double tau1, double tau2, double *qdd1, double *qdd2)
{
  double a2c = m->a2 * cos(q2);
  double d11 = m->a1 + 2.0 * a2c;
  double d12 = m->a3 + a2c;
  double a2s = m->a2 * sin(q2);
  double q12 = q1 + q2;
  double s1 = sin(q1), cq1 = cos(q1);
  double s12 = sin(q12), c12 = cos(q12);
  double x = m->l1 * cq1 + m->l2 * c12;  /* also J21 */
  double j11 = -m->l1 * s1 - m->l2 * s12;
  double j12 = -m->l2 * s12;
  double j22 = m->l2 * c12;
  double fx, fy;
  contact_force(m, x, m->l1 * s1 + m->l2 * s12, &fx, &fy);
  double r1 = (tau1 - (-a2s * (2.0 * qd1 * qd2 + qd2 * qd2) + m->g1 * cq1 + m->g2 * c12)
               - (m->b1 * qd1 + m->c1 * tanh(qd1 / m->vs)) - (j11 * fx + x * fy));
  double r2 = (tau2 - (a2s * qd1 * qd1 + m->g2 * c12)
               - (m->b2 * qd2 + m->c2 * tanh(qd2 / m->vs)) - (j12 * fx + j22 * fy));
  double det = d11 * m->a3 - d12 * d12;
  *qdd1 = (m->a3 * r1 - d12 * r2) / det;
  *qdd2 = (d11 * r2 - d12 * r1) / det;
}

static int read_doubles(PyObject *tuple, Py_ssize_t n, double *out, const char *what)
{
  if (!PyTuple_Check(tuple) || PyTuple_GET_SIZE(tuple) != n) {
    PyErr_Format(PyExc_TypeError, "%s must be a tuple of %zd floats", what, n);
    return -1;
  }
  for (Py_ssize_t i = 0; i < n; i++) {
    PyObject *item = PyTuple_GET_ITEM(tuple, i);
    out[i] = PyFloat_CheckExact(item) ? PyFloat_AS_DOUBLE(item) : PyFloat_AsDouble(item);
    if (out[i] == -1.0 && PyErr_Occurred()) {
      return -1;
    }
  }
  return 0;
}

/* Read one named constant into the model; -1 with an exception set when it is bad. */
static int read_field(Model *m, size_t i, PyObject *value)
{
  char *slot = (char *)m + FIELDS[i].offset;
  if (FIELDS[i].kind == PROFILE) {
    const char *name = PyUnicode_Check(value) ? PyUnicode_AsUTF8(value) : NULL;
    for (size_t p = 0; name != NULL && p < N_PROFILES; p++) {
      if (strcmp(name, PROFILES[p]) == 0) {
        *(int *)slot = (int)p;
        return 0;
      }
    }
    PyErr_Format(PyExc_ValueError, "constant 'profile' must be one of 'flat', 'sloped', "
                 "'sinusoidal', not %R", value);
    return -1;
  }
  if (FIELDS[i].kind == COUNT) {
    long n = PyLong_Check(value) ? PyLong_AsLong(value) : -1;
    if (n < 1) {
      if (!PyErr_Occurred()) {
        PyErr_Format(PyExc_ValueError, "constant 'substeps' must be an integer >= 1, not %R",
                     value);
      }
      return -1;
    }
    *(long *)slot = n;
    return 0;
  }
  double v = PyFloat_AsDouble(value);
  if (v == -1.0 && PyErr_Occurred()) {
    PyErr_Format(PyExc_TypeError, "constant '%s' must be a float, not %R", FIELDS[i].name,
                 value);
    return -1;
  }
  *(double *)slot = v;
  return 0;
}

static void free_model(PyObject *capsule)
{
  PyMem_Free(PyCapsule_GetPointer(capsule, "nnref.core._rk4.Model"));
}

static PyObject *model(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
  (void)module;
  if (nargs != 1 || !PyDict_Check(args[0])) {
    PyErr_SetString(PyExc_TypeError, "model(constants) takes one dict {name: value}");
    return NULL;
  }
  PyObject *constants = args[0];
  if (PyDict_GET_SIZE(constants) != (Py_ssize_t)N_FIELDS) {
    PyObject *key, *value;
    Py_ssize_t pos = 0;
    while (PyDict_Next(constants, &pos, &key, &value)) {
      const char *name = PyUnicode_Check(key) ? PyUnicode_AsUTF8(key) : NULL;
      size_t i = 0;
      while (name != NULL && i < N_FIELDS && strcmp(name, FIELDS[i].name) != 0) {
        i++;
      }
      if (name == NULL || i == N_FIELDS) {
        PyErr_Format(PyExc_KeyError, "unknown constant %R", key);
        return NULL;
      }
    }
  }
  Model *m = PyMem_Calloc(1, sizeof(Model));
  if (m == NULL) {
    return PyErr_NoMemory();
  }
  for (size_t i = 0; i < N_FIELDS; i++) {
    PyObject *value = PyDict_GetItemString(constants, FIELDS[i].name);
    if (value == NULL) {
      PyErr_Format(PyExc_KeyError, "constant '%s' is missing", FIELDS[i].name);
    }
    if (value == NULL || read_field(m, i, value) < 0) {
      PyMem_Free(m);
      return NULL;
    }
  }
  PyObject *capsule = PyCapsule_New(m, "nnref.core._rk4.Model", free_model);
  if (capsule == NULL) {
    PyMem_Free(m);
  }
  return capsule;
}

static PyObject *step(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
  (void)module;
  if (nargs != 4) {
    PyErr_SetString(PyExc_TypeError, "step(state, tau1, tau2, model) takes 4 arguments");
    return NULL;
  }
  double s[4];
  if (read_doubles(args[0], 4, s, "state") < 0) {
    return NULL;
  }
  const Model *m = PyCapsule_GetPointer(args[3], "nnref.core._rk4.Model");
  if (m == NULL) {
    PyErr_Clear();
    PyErr_SetString(PyExc_TypeError, "model must be what _rk4.model() returned");
    return NULL;
  }
  double tau1 = PyFloat_AsDouble(args[1]);
  if (tau1 == -1.0 && PyErr_Occurred()) {
    return NULL;
  }
  double tau2 = PyFloat_AsDouble(args[2]);
  if (tau2 == -1.0 && PyErr_Occurred()) {
    return NULL;
  }
  const double h = m->h;
  const double half = 0.5 * h;
  const double h6 = h / 6.0;
  double q1 = s[0], q2 = s[1], w1 = s[2], w2 = s[3];
  for (long i = 0; i < m->substeps; i++) {
    /* k1 = (w, a), k2 = (v, b), k3 = (u, c), k4 = (z, d), as in Plant.step */
    double a1, a2, b1, b2, c1, c2, d1, d2;
    accelerations(m, q1, q2, w1, w2, tau1, tau2, &a1, &a2);
    double v1 = w1 + half * a1, v2 = w2 + half * a2;
    accelerations(m, q1 + half * w1, q2 + half * w2, v1, v2, tau1, tau2, &b1, &b2);
    double u1 = w1 + half * b1, u2 = w2 + half * b2;
    accelerations(m, q1 + half * v1, q2 + half * v2, u1, u2, tau1, tau2, &c1, &c2);
    double z1 = w1 + h * c1, z2 = w2 + h * c2;
    accelerations(m, q1 + h * u1, q2 + h * u2, z1, z2, tau1, tau2, &d1, &d2);
    q1 = q1 + h6 * (w1 + 2.0 * v1 + 2.0 * u1 + z1);
    q2 = q2 + h6 * (w2 + 2.0 * v2 + 2.0 * u2 + z2);
    w1 = w1 + h6 * (a1 + 2.0 * b1 + 2.0 * c1 + d1);
    w2 = w2 + h6 * (a2 + 2.0 * b2 + 2.0 * c2 + d2);
  }
  return Py_BuildValue("(dddd)", q1, q2, w1, w2);
}

static PyMethodDef methods[] = {
  {"model", (PyCFunction)(void (*)(void))model, METH_FASTCALL,
   "model(constants) -> the plant model of step(), from {name: value} (kernel_constants)."},
  {"step", (PyCFunction)(void (*)(void))step, METH_FASTCALL,
   "step(state, tau1, tau2, model) -> state after one control period (RK4)."},
  {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module_def = {
  PyModuleDef_HEAD_INIT, "_rk4",
  "Compiled twin of Plant.step (bit for bit the same; see plant.py).", -1, methods,
  NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__rk4(void)
{
  return PyModule_Create(&module_def);
}
