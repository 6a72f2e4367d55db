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
 * Python API (METH_FASTCALL, no keyword arguments):
 *   step(state, tau1, tau2, constants) -> (q1, q2, qd1, qd2)
 *     state: (q1, q2, qd1, qd2) [rad, rad/s]; tau1, tau2: joint torques held constant [N m];
 *     constants: the tuple built by nnref.core.plant.kernel_constants (order: N_CONSTANTS).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>

enum {
  /* arm (TwoLinkArm.a1, a2, a3, g1, g2, l1, l2) */
  K_A1, K_A2, K_A3, K_G1, K_G2, K_L1, K_L2,
  /* friction (viscous b, Coulomb c, per joint; velocity_scale) */
  K_B1, K_B2, K_C1, K_C2, K_VS,
  /* wall (profile 0 flat / 1 sloped / 2 sinusoidal, position, stiffness, slope, amplitude,
     wavelength) */
  K_PROFILE, K_POSITION, K_STIFFNESS, K_SLOPE, K_AMPLITUDE, K_WAVELENGTH,
  /* integration (sub-step h [s], number of sub-steps) */
  K_H, K_SUBSTEPS,
  N_CONSTANTS
};

typedef struct {
  double a1, a2, a3, g1, g2, l1, l2, neg_l1, neg_l2;
  double b1, b2, c1, c2, vs;
  int profile;
  double position, stiffness, slope, amplitude, wavelength;
} Model;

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
  double j11 = m->neg_l1 * s1 - m->l2 * s12;
  double j12 = m->neg_l2 * s12;
  double j22 = m->l2 * c12;
  double fx, fy;
  if (m->profile == 0) {
    double gap = x - m->position;
    fx = gap > 0.0 ? m->stiffness * gap : 0.0;
    fy = 0.0;
  } else {
    contact_force(m, x, m->l1 * s1 + m->l2 * s12, &fx, &fy);
  }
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

static PyObject *step(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
  (void)module;
  if (nargs != 4) {
    PyErr_SetString(PyExc_TypeError, "step(state, tau1, tau2, constants) takes 4 arguments");
    return NULL;
  }
  double s[4], c[N_CONSTANTS];
  if (read_doubles(args[0], 4, s, "state") < 0 ||
      read_doubles(args[3], N_CONSTANTS, c, "constants") < 0)
  {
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
  Model m = {
    .a1 = c[K_A1], .a2 = c[K_A2], .a3 = c[K_A3], .g1 = c[K_G1], .g2 = c[K_G2],
    .l1 = c[K_L1], .l2 = c[K_L2], .neg_l1 = -c[K_L1], .neg_l2 = -c[K_L2],
    .b1 = c[K_B1], .b2 = c[K_B2], .c1 = c[K_C1], .c2 = c[K_C2], .vs = c[K_VS],
    .profile = (int)c[K_PROFILE], .position = c[K_POSITION], .stiffness = c[K_STIFFNESS],
    .slope = c[K_SLOPE], .amplitude = c[K_AMPLITUDE], .wavelength = c[K_WAVELENGTH],
  };
  const double h = c[K_H];
  const long substeps = (long)c[K_SUBSTEPS];
  const double half = 0.5 * h;
  const double h6 = h / 6.0;
  double q1 = s[0], q2 = s[1], w1 = s[2], w2 = s[3];
  for (long i = 0; i < substeps; i++) {
    /* k1 = (w, a), k2 = (v, b), k3 = (u, c), k4 = (z, d), as in Plant.step */
    double a1, a2, b1, b2, c1, c2, d1, d2;
    accelerations(&m, q1, q2, w1, w2, tau1, tau2, &a1, &a2);
    double v1 = w1 + half * a1, v2 = w2 + half * a2;
    accelerations(&m, q1 + half * w1, q2 + half * w2, v1, v2, tau1, tau2, &b1, &b2);
    double u1 = w1 + half * b1, u2 = w2 + half * b2;
    accelerations(&m, q1 + half * v1, q2 + half * v2, u1, u2, tau1, tau2, &c1, &c2);
    double z1 = w1 + h * c1, z2 = w2 + h * c2;
    accelerations(&m, q1 + h * u1, q2 + h * u2, z1, z2, tau1, tau2, &d1, &d2);
    q1 = q1 + h6 * (w1 + 2.0 * v1 + 2.0 * u1 + z1);
    q2 = q2 + h6 * (w2 + 2.0 * v2 + 2.0 * u2 + z2);
    w1 = w1 + h6 * (a1 + 2.0 * b1 + 2.0 * c1 + d1);
    w2 = w2 + h6 * (a2 + 2.0 * b2 + 2.0 * c2 + d2);
  }
  return Py_BuildValue("(dddd)", q1, q2, w1, w2);
}

static PyMethodDef methods[] = {
  {"step", (PyCFunction)(void (*)(void))step, METH_FASTCALL,
   "step(state, tau1, tau2, constants) -> state after one control period (RK4)."},
  {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module_def = {
  PyModuleDef_HEAD_INIT, "_rk4",
  "Compiled twin of Plant.step (bit for bit the same; see plant.py).", -1, methods,
  NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__rk4(void)
{
  PyObject *module = PyModule_Create(&module_def);
  if (module != NULL && PyModule_AddIntConstant(module, "N_CONSTANTS", N_CONSTANTS) < 0) {
    Py_DECREF(module);
    return NULL;
  }
  return module;
}
