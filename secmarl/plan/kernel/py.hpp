// Part of the compiled search kernel (secmarl/plan/_kernel.cpp, one translation unit).
#pragma once

#include <Python.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <vector>

namespace {

struct PyFail {};  // a Python exception is set: unwind to the entry point

PyObject* item(PyObject* d, const char* name) {
  PyObject* v = PyDict_GetItemString(d, name);  // borrowed
  if (!v) {
    PyErr_Format(PyExc_KeyError, "kernel spec has no field %s", name);
    throw PyFail();
  }
  return v;
}
long long as_ll(PyObject* o) {
  long long v = PyLong_AsLongLong(o);
  if (v == -1 && PyErr_Occurred()) throw PyFail();
  return v;
}
uint64_t as_u64(PyObject* o) {
  unsigned long long v = PyLong_AsUnsignedLongLong(o);
  if (v == (unsigned long long)-1 && PyErr_Occurred()) throw PyFail();
  return v;
}
double as_double(PyObject* o) {
  double v = PyFloat_AsDouble(o);
  if (v == -1.0 && PyErr_Occurred()) throw PyFail();
  return v;
}
// a flat list of numbers from nested sequences (row-major)
template <class T, class F>
void flatten(PyObject* o, std::vector<T>& out, F conv) {
  if (PyLong_Check(o) || PyFloat_Check(o)) {
    out.push_back(conv(o));
    return;
  }
  PyObject* seq = PySequence_Fast(o, "kernel spec: expected a sequence");
  if (!seq) throw PyFail();
  Py_ssize_t n = PySequence_Fast_GET_SIZE(seq);
  for (Py_ssize_t i = 0; i < n; ++i) {
    try {
      flatten(PySequence_Fast_GET_ITEM(seq, i), out, conv);
    } catch (PyFail&) {
      Py_DECREF(seq);
      throw;
    }
  }
  Py_DECREF(seq);
}
struct Ref {  // owned reference
  PyObject* o;
  explicit Ref(PyObject* x) : o(x) {
    if (!o) throw PyFail();
  }
  ~Ref() { Py_XDECREF(o); }
  Ref(const Ref&) = delete;
  Ref& operator=(const Ref&) = delete;
};

}  // namespace
