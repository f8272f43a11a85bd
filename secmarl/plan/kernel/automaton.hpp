// Part of the compiled search kernel (secmarl/plan/_kernel.cpp, one translation unit).
//
// The task automaton inside the kernel (issue 25): guards compiled once to cubes over bit sets
// of atomic propositions, so a letter (the set of true propositions, one bit each) is tested
// against a cube with a few AND / compare instructions.  Either one Büchi automaton
// (secmarl.ltl.BuchiAutomaton) or the degeneralized product of per-class automata
// (secmarl.plan.task_automaton.ProductAutomaton), with the same successor sets, in the same
// order, as their Python `successors`.
#pragma once

#include <Python.h>

#include <algorithm>
#include <cstdint>
#include <vector>

#include "py.hpp"

namespace {

// One Büchi automaton: out-edges of state s are edges out_off[s] .. out_off[s + 1] - 1; edge e
// holds on a letter if one of its cubes cube_off[e] .. cube_off[e + 1] - 1 does: every bit of
// pos set, no bit of neg set (aw words per bit set).
struct Nba {
  uint64_t n = 0;
  int aw = 1;
  std::vector<uint8_t> acc;
  std::vector<uint32_t> out_off, target, cube_off;
  std::vector<uint64_t> pos, neg;

  bool cube_holds(size_t c, const uint64_t* letter) const {
    const uint64_t* p = &pos[c * aw];
    const uint64_t* q = &neg[c * aw];
    for (int w = 0; w < aw; ++w)
      if ((letter[w] & p[w]) != p[w] || (letter[w] & q[w]) != 0) return false;
    return true;
  }
  // sorted, distinct targets of s on letter, appended to out
  void successors(uint64_t s, const uint64_t* letter, std::vector<uint64_t>& out) const {
    size_t first = out.size();
    for (uint32_t e = out_off[s]; e < out_off[s + 1]; ++e)
      for (uint32_t c = cube_off[e]; c < cube_off[e + 1]; ++c)
        if (cube_holds(c, letter)) {
          out.push_back(target[e]);
          break;
        }
    std::sort(out.begin() + first, out.end());
    out.erase(std::unique(out.begin() + first, out.end()), out.end());
  }
};

struct Automaton {
  bool product = false;  // the counter-degeneralized product of parts (else parts[0] alone)
  std::vector<Nba> parts;
  std::vector<uint64_t> radix;  // per part (product)
  std::vector<uint64_t> tmp;
  std::vector<std::vector<uint64_t>> per;

  bool accepting(uint64_t s) const {
    if (!product) return parts[0].acc[s];
    uint64_t n = parts.size();
    return s % (n + 1) == n;
  }

  // successors of s on letter, sorted and distinct (ProductAutomaton.successors)
  void successors(uint64_t s, const uint64_t* letter, std::vector<uint64_t>& out) {
    out.clear();
    if (!product) {
      parts[0].successors(s, letter, out);
      return;
    }
    const size_t n = parts.size();
    uint64_t k = s % (n + 1), rest = s / (n + 1);
    per.resize(n);
    for (size_t j = 0; j < n; ++j) {
      per[j].clear();
      parts[j].successors((rest / radix[j]) % parts[j].n, letter, per[j]);
      if (per[j].empty()) return;
    }
    if (k == n) k = 0;
    std::vector<size_t> at(n, 0);
    while (true) {
      uint64_t code = 0, kk = k;
      while (kk < n && parts[kk].acc[per[kk][at[kk]]]) ++kk;
      for (size_t j = 0; j < n; ++j) code += per[j][at[j]] * radix[j];
      out.push_back(kk + (n + 1) * code);
      size_t j = n;
      while (j-- > 0) {  // next combination (last part fastest)
        if (++at[j] < per[j].size()) break;
        at[j] = 0;
      }
      if (j == (size_t)-1) break;
    }
    std::sort(out.begin(), out.end());
    out.erase(std::unique(out.begin(), out.end()), out.end());
  }
};

// spec["automaton"] = (product, radix, aw, parts) with each part
// (n, accepting flags, out_off, target, cube_off, pos words, neg words)
inline void load_automaton(Automaton& A, PyObject* spec) {
  A.product = PyObject_IsTrue(PyTuple_GetItem(spec, 0)) == 1;
  flatten(PyTuple_GetItem(spec, 1), A.radix, as_u64);
  int aw = (int)as_ll(PyTuple_GetItem(spec, 2));
  PyObject* parts = PyTuple_GetItem(spec, 3);
  if (!parts) throw PyFail();
  Py_ssize_t np = PySequence_Size(parts);
  if (np < 1 || (!A.product && np != 1) || (A.product && (size_t)np != A.radix.size())) {
    PyErr_SetString(PyExc_ValueError, "kernel: automaton spec with a wrong number of parts");
    throw PyFail();
  }
  for (Py_ssize_t j = 0; j < np; ++j) {
    Ref t(PySequence_GetItem(parts, j));
    Nba a;
    a.aw = aw;
    a.n = as_u64(PyTuple_GetItem(t.o, 0));
    std::vector<long long> acc;
    flatten(PyTuple_GetItem(t.o, 1), acc, as_ll);
    a.acc.assign(acc.begin(), acc.end());
    std::vector<long long> v;
    flatten(PyTuple_GetItem(t.o, 2), v, as_ll);
    a.out_off.assign(v.begin(), v.end());
    v.clear();
    flatten(PyTuple_GetItem(t.o, 3), v, as_ll);
    a.target.assign(v.begin(), v.end());
    v.clear();
    flatten(PyTuple_GetItem(t.o, 4), v, as_ll);
    a.cube_off.assign(v.begin(), v.end());
    flatten(PyTuple_GetItem(t.o, 5), a.pos, as_u64);
    flatten(PyTuple_GetItem(t.o, 6), a.neg, as_u64);
    bool ok = a.acc.size() == a.n && a.out_off.size() == a.n + 1 &&
              a.cube_off.size() == a.target.size() + 1 && a.out_off.back() == a.target.size() &&
              a.pos.size() == (size_t)a.cube_off.back() * aw && a.neg.size() == a.pos.size();
    for (uint32_t t2 : a.target) ok = ok && t2 < a.n;
    if (!ok) {
      PyErr_SetString(PyExc_ValueError, "kernel: inconsistent automaton tables");
      throw PyFail();
    }
    A.parts.push_back(std::move(a));
  }
}

}  // namespace
