/*
 * Compiled twin of nnref.core.network.NeuralNetwork: forward pass and one back-propagation
 * step with momentum (eqs. 23-26 of the paper), on the network's own nested lists of floats.
 *
 * NeuralNetwork.forward / NeuralNetwork.update in network.py are the reference; this file
 * repeats their floating-point operations in the same order, so the weights and outputs are bit
 * for bit the same (tests/core/test_core_network_kernel.py compares the two). The reference sums
 * with Python's built-in sum(), so py_sum() below does what sum() does for floats on the Python
 * it is built for: plain left-to-right addition up to 3.11, compensated (Neumaier) addition
 * from 3.12 on. Build flags: no -ffast-math, -ffp-contract=off (see setup.py).
 *
 * Python API (METH_FASTCALL):
 *   nlms_ev(w2, ub, hb, errors, rates, eps) -> ev
 *     the per-output step sizes of NeuralNetwork.normalized_update (list of floats).
 *   norm(w1, w2) -> float
 *     the Frobenius norm of all weights, as nnref.core.envelope.weight_norm computes it.
 *   forward(w1, w2, u) -> (phi, ub, hb)
 *     w1: hidden lists of inputs + 1 floats; w2: outputs lists of hidden + 1 floats; u: a
 *     sequence of inputs floats. ub = [*u, 1.0], hb = [f(W1 ub)..., 1.0], phi = W2 hb (lists).
 *   update(w1, w2, dw1, dw2, ub, hb, ev, alpha) -> None
 *     ev: eta_j * v_j per output; alpha: momentum. Updates w1, w2, dw1, dw2 in place.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>

#define MAX_UNITS 256

/* sum() of the n terms x[0] + x[1] + ..., as CPython's builtin sum(iterable) with start 0. */
static double py_sum(const double *x, Py_ssize_t n)
{
  if (n == 0) {
    return 0.0;  /* sum([]) is the int 0; only reached for an empty row, which is refused */
  }
  double f = 0.0 + x[0];  /* int 0 + float: the first term is added to 0 (so -0.0 -> 0.0) */
#if PY_VERSION_HEX >= 0x030C0000
  double c = 0.0;
  for (Py_ssize_t i = 1; i < n; i++) {
    double t = f + x[i];
    if (fabs(f) >= fabs(x[i])) {
      c += (f - t) + x[i];
    } else {
      c += (x[i] - t) + f;
    }
    f = t;
  }
  if (c && isfinite(c)) {
    f += c;
  }
#else
  for (Py_ssize_t i = 1; i < n; i++) {
    f += x[i];
  }
#endif
  return f;
}

/* Read a list of exactly n floats into out; -1 with an exception otherwise. */
static int read_row(PyObject *list, Py_ssize_t n, double *out, const char *what)
{
  if (!PyList_Check(list) || PyList_GET_SIZE(list) != n) {
    PyErr_Format(PyExc_ValueError, "%s must be a list of %zd floats", what, n);
    return -1;
  }
  for (Py_ssize_t i = 0; i < n; i++) {
    out[i] = PyFloat_AsDouble(PyList_GET_ITEM(list, i));
    if (out[i] == -1.0 && PyErr_Occurred()) {
      return -1;
    }
  }
  return 0;
}

/* Check a list of rows (a weight matrix) and return its number of rows, or -1. */
static Py_ssize_t rows_of(PyObject *matrix, Py_ssize_t columns, const char *what)
{
  if (!PyList_Check(matrix) || PyList_GET_SIZE(matrix) < 1 ||
      PyList_GET_SIZE(matrix) > MAX_UNITS)
  {
    PyErr_Format(PyExc_ValueError, "%s must be a list of 1 to %d rows", what, MAX_UNITS);
    return -1;
  }
  for (Py_ssize_t j = 0; j < PyList_GET_SIZE(matrix); j++) {
    PyObject *row = PyList_GET_ITEM(matrix, j);
    if (!PyList_Check(row) || PyList_GET_SIZE(row) != columns) {
      PyErr_Format(PyExc_ValueError, "every row of %s must be a list of %zd floats", what,
                   columns);
      return -1;
    }
  }
  return PyList_GET_SIZE(matrix);
}

static PyObject *list_of(const double *x, Py_ssize_t n)
{
  PyObject *list = PyList_New(n);
  if (list == NULL) {
    return NULL;
  }
  for (Py_ssize_t i = 0; i < n; i++) {
    PyObject *item = PyFloat_FromDouble(x[i]);
    if (item == NULL) {
      Py_DECREF(list);
      return NULL;
    }
    PyList_SET_ITEM(list, i, item);
  }
  return list;
}

static PyObject *forward(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
  (void)module;
  if (nargs != 3) {
    PyErr_SetString(PyExc_TypeError, "forward(w1, w2, u) takes 3 arguments");
    return NULL;
  }
  PyObject *u = PySequence_Fast(args[2], "u must be a sequence of floats");
  if (u == NULL) {
    return NULL;
  }
  Py_ssize_t n_in = PySequence_Fast_GET_SIZE(u) + 1;
  double ub[MAX_UNITS], hb[MAX_UNITS], row[MAX_UNITS], terms[MAX_UNITS], phi[MAX_UNITS];
  if (n_in > MAX_UNITS) {
    Py_DECREF(u);
    PyErr_Format(PyExc_ValueError, "at most %d inputs", MAX_UNITS - 1);
    return NULL;
  }
  for (Py_ssize_t k = 0; k + 1 < n_in; k++) {
    ub[k] = PyFloat_AsDouble(PySequence_Fast_GET_ITEM(u, k));
    if (ub[k] == -1.0 && PyErr_Occurred()) {
      Py_DECREF(u);
      return NULL;
    }
  }
  Py_DECREF(u);
  ub[n_in - 1] = 1.0;
  Py_ssize_t n_hidden = rows_of(args[0], n_in, "w1");
  if (n_hidden < 0) {
    return NULL;
  }
  Py_ssize_t n_out = rows_of(args[1], n_hidden + 1, "w2");
  if (n_out < 0) {
    return NULL;
  }
  for (Py_ssize_t i = 0; i < n_hidden; i++) {
    if (read_row(PyList_GET_ITEM(args[0], i), n_in, row, "a row of w1") < 0) {
      return NULL;
    }
    for (Py_ssize_t k = 0; k < n_in; k++) {
      terms[k] = row[k] * ub[k];
    }
    hb[i] = tanh(0.5 * py_sum(terms, n_in));  /* bipolar sigmoid, eq. (26) */
  }
  hb[n_hidden] = 1.0;
  for (Py_ssize_t j = 0; j < n_out; j++) {
    if (read_row(PyList_GET_ITEM(args[1], j), n_hidden + 1, row, "a row of w2") < 0) {
      return NULL;
    }
    for (Py_ssize_t i = 0; i <= n_hidden; i++) {
      terms[i] = row[i] * hb[i];
    }
    phi[j] = py_sum(terms, n_hidden + 1);
  }
  PyObject *phi_list = list_of(phi, n_out);
  PyObject *ub_list = list_of(ub, n_in);
  PyObject *hb_list = list_of(hb, n_hidden + 1);
  if (phi_list == NULL || ub_list == NULL || hb_list == NULL) {
    Py_XDECREF(phi_list);
    Py_XDECREF(ub_list);
    Py_XDECREF(hb_list);
    return NULL;
  }
  return Py_BuildValue("(NNN)", phi_list, ub_list, hb_list);
}

/* w[i] += d[i] with d[i] = e * x[i] + alpha * d[i] (eq. 25), in place on two lists. */
static int momentum_step(PyObject *w, PyObject *dw, double e, const double *x, Py_ssize_t n,
                         double alpha)
{
  double wv[MAX_UNITS], dv[MAX_UNITS];
  if (read_row(w, n, wv, "a weight row") < 0 || read_row(dw, n, dv, "a momentum row") < 0) {
    return -1;
  }
  for (Py_ssize_t i = 0; i < n; i++) {
    double d = e * x[i] + alpha * dv[i];
    PyObject *d_item = PyFloat_FromDouble(d);
    PyObject *w_item = PyFloat_FromDouble(wv[i] + d);
    if (d_item == NULL || w_item == NULL) {
      Py_XDECREF(d_item);
      Py_XDECREF(w_item);
      return -1;
    }
    PyList_SetItem(dw, i, d_item);  /* steals the new item, releases the old one */
    PyList_SetItem(w, i, w_item);
  }
  return 0;
}

static PyObject *update(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
  (void)module;
  if (nargs != 8) {
    PyErr_SetString(PyExc_TypeError,
                    "update(w1, w2, dw1, dw2, ub, hb, ev, alpha) takes 8 arguments");
    return NULL;
  }
  PyObject *w1 = args[0], *w2 = args[1], *dw1 = args[2], *dw2 = args[3];
  if (!PyList_Check(args[4]) || !PyList_Check(args[5]) || !PyList_Check(args[6])) {
    PyErr_SetString(PyExc_TypeError, "ub, hb and ev must be lists of floats");
    return NULL;
  }
  Py_ssize_t n_in = PyList_GET_SIZE(args[4]), n_hb = PyList_GET_SIZE(args[5]);
  Py_ssize_t n_out = PyList_GET_SIZE(args[6]);
  double alpha = PyFloat_AsDouble(args[7]);
  if (alpha == -1.0 && PyErr_Occurred()) {
    return NULL;
  }
  if (n_in < 1 || n_in > MAX_UNITS || n_hb < 2 || n_hb > MAX_UNITS || n_out > MAX_UNITS) {
    PyErr_SetString(PyExc_ValueError, "ub, hb or ev has a wrong length");
    return NULL;
  }
  Py_ssize_t n_hidden = n_hb - 1;
  if (rows_of(w1, n_in, "w1") != n_hidden || rows_of(dw1, n_in, "dw1") != n_hidden ||
      rows_of(w2, n_hb, "w2") != n_out || rows_of(dw2, n_hb, "dw2") != n_out)
  {
    if (!PyErr_Occurred()) {
      PyErr_SetString(PyExc_ValueError, "weight shapes do not match ub, hb and ev");
    }
    return NULL;
  }
  double ub[MAX_UNITS], hb[MAX_UNITS], ev[MAX_UNITS], delta[MAX_UNITS], terms[MAX_UNITS];
  if (read_row(args[4], n_in, ub, "ub") < 0 || read_row(args[5], n_hb, hb, "hb") < 0 ||
      read_row(args[6], n_out, ev, "ev") < 0)
  {
    return NULL;
  }
  /* Back-propagated signal of each hidden unit, with the output weights before the update:
     delta_i = f'(a_i) * sum_j ev_j W2[j][i], f'(a) = (1 - f(a)^2) / 2. */
  for (Py_ssize_t i = 0; i < n_hidden; i++) {
    for (Py_ssize_t j = 0; j < n_out; j++) {
      double w = PyFloat_AsDouble(PyList_GET_ITEM(PyList_GET_ITEM(w2, j), i));
      if (w == -1.0 && PyErr_Occurred()) {
        return NULL;
      }
      terms[j] = ev[j] * w;
    }
    delta[i] = 0.5 * (1.0 - hb[i] * hb[i]) * py_sum(terms, n_out);
  }
  for (Py_ssize_t j = 0; j < n_out; j++) {
    if (momentum_step(PyList_GET_ITEM(w2, j), PyList_GET_ITEM(dw2, j), ev[j], hb, n_hb,
                      alpha) < 0)
    {
      return NULL;
    }
  }
  for (Py_ssize_t i = 0; i < n_hidden; i++) {
    if (momentum_step(PyList_GET_ITEM(w1, i), PyList_GET_ITEM(dw1, i), delta[i], ub, n_in,
                      alpha) < 0)
    {
      return NULL;
    }
  }
  Py_RETURN_NONE;
}

static PyObject *nlms_ev(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
  (void)module;
  if (nargs != 6) {
    PyErr_SetString(PyExc_TypeError, "nlms_ev(w2, ub, hb, errors, rates, eps) takes 6 arguments");
    return NULL;
  }
  if (!PyList_Check(args[1]) || !PyList_Check(args[2])) {
    PyErr_SetString(PyExc_TypeError, "ub and hb must be lists of floats");
    return NULL;
  }
  Py_ssize_t n_in = PyList_GET_SIZE(args[1]), n_hb = PyList_GET_SIZE(args[2]);
  if (n_in < 1 || n_in > MAX_UNITS || n_hb < 2 || n_hb > MAX_UNITS) {
    PyErr_SetString(PyExc_ValueError, "ub or hb has a wrong length");
    return NULL;
  }
  Py_ssize_t n_out = rows_of(args[0], n_hb, "w2");
  if (n_out < 0) {
    return NULL;
  }
  PyObject *errors = PySequence_Fast(args[3], "errors must be a sequence of floats");
  if (errors == NULL) {
    return NULL;
  }
  PyObject *rates = PySequence_Fast(args[4], "rates must be a sequence of floats");
  if (rates == NULL) {
    Py_DECREF(errors);
    return NULL;
  }
  double eps = PyFloat_AsDouble(args[5]);
  double ub[MAX_UNITS], hb[MAX_UNITS], row[MAX_UNITS], terms[MAX_UNITS], slopes[MAX_UNITS];
  double ev[MAX_UNITS];
  Py_ssize_t n = n_out;
  if (PySequence_Fast_GET_SIZE(errors) < n) {
    n = PySequence_Fast_GET_SIZE(errors);
  }
  if (PySequence_Fast_GET_SIZE(rates) < n) {
    n = PySequence_Fast_GET_SIZE(rates);  /* zip() stops at the shortest */
  }
  if ((eps == -1.0 && PyErr_Occurred()) || read_row(args[1], n_in, ub, "ub") < 0 ||
      read_row(args[2], n_hb, hb, "hb") < 0)
  {
    goto fail;
  }
  for (Py_ssize_t k = 0; k < n_in; k++) {
    terms[k] = ub[k] * ub[k];
  }
  double uu = py_sum(terms, n_in);
  for (Py_ssize_t i = 0; i < n_hb; i++) {
    terms[i] = hb[i] * hb[i];
  }
  double hh = py_sum(terms, n_hb);
  for (Py_ssize_t i = 0; i + 1 < n_hb; i++) {
    slopes[i] = 0.5 * (1.0 - hb[i] * hb[i]);  /* f'(a_i) of eq. (26) */
  }
  for (Py_ssize_t j = 0; j < n; j++) {
    if (read_row(PyList_GET_ITEM(args[0], j), n_hb, row, "a row of w2") < 0) {
      goto fail;
    }
    for (Py_ssize_t i = 0; i + 1 < n_hb; i++) {
      double back = row[i] * slopes[i];
      terms[i] = back * back;
    }
    double gain = py_sum(terms, n_hb - 1);
    double rate = PyFloat_AsDouble(PySequence_Fast_GET_ITEM(rates, j));
    double error = PyFloat_AsDouble(PySequence_Fast_GET_ITEM(errors, j));
    if (PyErr_Occurred()) {
      goto fail;
    }
    ev[j] = rate * error / (eps + hh + uu * gain);
  }
  Py_DECREF(errors);
  Py_DECREF(rates);
  return list_of(ev, n);
fail:
  Py_DECREF(errors);
  Py_DECREF(rates);
  return NULL;
}

static PyObject *norm(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
  (void)module;
  if (nargs != 2) {
    PyErr_SetString(PyExc_TypeError, "norm(w1, w2) takes 2 arguments");
    return NULL;
  }
  double row_sums[2 * MAX_UNITS], row[MAX_UNITS], terms[MAX_UNITS];
  Py_ssize_t n_rows = 0;
  for (int m = 0; m < 2; m++) {
    PyObject *matrix = args[m];
    if (!PyList_Check(matrix) || PyList_GET_SIZE(matrix) > MAX_UNITS) {
      PyErr_Format(PyExc_ValueError, "w%d must be a list of at most %d rows", m + 1,
                   MAX_UNITS);
      return NULL;
    }
    for (Py_ssize_t j = 0; j < PyList_GET_SIZE(matrix); j++) {
      PyObject *r = PyList_GET_ITEM(matrix, j);
      if (!PyList_Check(r) || PyList_GET_SIZE(r) < 1 || PyList_GET_SIZE(r) > MAX_UNITS) {
        PyErr_SetString(PyExc_ValueError, "every weight row must be a list of 1 to 256 floats");
        return NULL;
      }
      Py_ssize_t n = PyList_GET_SIZE(r);
      if (read_row(r, n, row, "a weight row") < 0) {
        return NULL;
      }
      for (Py_ssize_t i = 0; i < n; i++) {
        terms[i] = row[i] * row[i];
      }
      row_sums[n_rows++] = py_sum(terms, n);
    }
  }
  return PyFloat_FromDouble(sqrt(n_rows ? py_sum(row_sums, n_rows) : 0.0));
}

static PyMethodDef methods[] = {
  {"nlms_ev", (PyCFunction)(void (*)(void))nlms_ev, METH_FASTCALL,
   "nlms_ev(w2, ub, hb, errors, rates, eps) -> ev of NeuralNetwork.normalized_update."},
  {"norm", (PyCFunction)(void (*)(void))norm, METH_FASTCALL,
   "norm(w1, w2) -> the Frobenius norm of all weights (envelope.weight_norm)."},
  {"forward", (PyCFunction)(void (*)(void))forward, METH_FASTCALL,
   "forward(w1, w2, u) -> (phi, ub, hb): the network's output and activations."},
  {"update", (PyCFunction)(void (*)(void))update, METH_FASTCALL,
   "update(w1, w2, dw1, dw2, ub, hb, ev, alpha): one step of eq. (25), in place."},
  {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module_def = {
  PyModuleDef_HEAD_INIT, "_network",
  "Compiled twin of NeuralNetwork.forward/update (bit for bit the same; see network.py).", -1,
  methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__network(void)
{
  return PyModule_Create(&module_def);
}
