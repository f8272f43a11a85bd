// Part of the compiled search kernel (secmarl/plan/_kernel.cpp, one translation unit).
#pragma once

#include <Python.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <vector>

#include "py.hpp"
#include "store.hpp"

namespace {

struct Bound {  // the prefix search's A* bound (_Model.to_accepting)
  bool product = false;
  int n_parts = 1;
  std::vector<long long> radix, nst;           // per class
  std::vector<std::vector<double>> V, U;       // per class: [agent][state][region]
};

struct Kernel {
  int M = 0, p = 0;
  bool type_a = false, type_b = false;
  std::vector<long long> stride;
  std::vector<std::vector<std::vector<std::pair<int, double>>>> succ;  // [agent][region]
  std::vector<uint64_t> allowed, csucc;                               // [agent * p + region]
  std::vector<long long> obs, lclass, cradix;                         // obs, label class
  std::vector<uint8_t> secret;
  std::vector<double> dist;  // [agent][from][to]: shortest distances (cycle bound)
  Bound bound;
  double beta = 1.0, stop_lb = 0.0;
  PyObject *letter_cb = nullptr, *delta_cb = nullptr, *accepting_cb = nullptr;
  PyObject *cycle_lower_cb = nullptr, *cycle_tables_cb = nullptr, *guard = nullptr;
  long long n_states = 0;  // automaton states (rows of the cycle tables)
  long long max_states = -1;
  uint64_t edges = 0;
  long long guard_calls = 0;

  // caches of the callbacks
  Table full_tab{1};
  std::vector<int32_t> full_val;  // letter id of a code (-1: Type-B fails)
  Table letter_tab{1};
  std::vector<int32_t> letter_val;
  Table delta_tab{2};
  std::vector<std::pair<uint32_t, uint32_t>> delta_val;  // (offset, count) into delta_states
  std::vector<uint64_t> delta_states;
  Table acc_tab{1};
  std::vector<uint8_t> acc_val;

  // packing of the prefix search's copy masks
  int per_word = 1, mask_words = 0, rel_words = 0;

  int region(long long code, int i) const { return (int)((code / stride[i]) % p); }

  void check_guard(const char* stage, size_t size) {
    if (!guard) return;
    bool over = max_states >= 0 && (long long)size > max_states;
    if (over || (++guard_calls & 1023) == 0) {
      Ref r(PyObject_CallMethod(guard, over ? "check" : "check_time", "sn", stage,
                                (Py_ssize_t)size));
    }
  }

  uint64_t post(int i, uint64_t mask, int r) const {
    uint64_t img = 0;
    const uint64_t* cs = &csucc[(size_t)i * p];
    while (mask) {
      int c = __builtin_ctzll(mask);
      img |= cs[c];
      mask &= mask - 1;
    }
    return img & allowed[(size_t)i * p + r];
  }

  bool type_b_ok(long long code) const {
    int rs[64];
    for (int i = 0; i < M; ++i) rs[i] = region(code, i);
    for (int i = 0; i < M; ++i) {
      if (!secret[(size_t)i * p + rs[i]]) continue;
      long long o = obs[(size_t)i * p + rs[i]];
      bool shown = false;
      for (int k = 0; k < M && !shown; ++k)
        shown = k != i && obs[(size_t)k * p + rs[k]] == o;
      if (!shown) return false;
    }
    return true;
  }

  int32_t full_info(long long code) {
    uint64_t key = (uint64_t)code;
    size_t slot = 0;
    uint32_t id = full_tab.find(&key, &slot);
    if (id != NONE) return full_val[id];
    int32_t lid;
    if (type_b && !type_b_ok(code)) {
      lid = -1;
    } else {
      uint64_t lkey = 0;
      for (int i = 0; i < M; ++i) lkey += (uint64_t)lclass[(size_t)i * p + region(code, i)] * cradix[i];
      size_t ls;
      uint32_t lidx = letter_tab.find(&lkey, &ls);
      if (lidx != NONE) {
        lid = letter_val[lidx];
      } else {
        Ref classes(PyTuple_New(M));
        for (int i = 0; i < M; ++i) {
          PyObject* v = PyLong_FromLongLong(lclass[(size_t)i * p + region(code, i)]);
          if (!v) throw PyFail();
          PyTuple_SET_ITEM(classes.o, i, v);
        }
        Ref res(PyObject_CallOneArg(letter_cb, classes.o));
        lid = (int32_t)as_ll(res.o);
        letter_tab.insert(&lkey, ls);
        letter_val.push_back(lid);
      }
    }
    full_tab.insert(&key, slot);
    full_val.push_back(lid);
    return lid;
  }

  std::pair<uint32_t, uint32_t> delta(uint64_t s, int32_t lid) {
    uint64_t key[2] = {s, (uint64_t)lid};
    size_t slot = 0;
    uint32_t id = delta_tab.find(key, &slot);
    if (id != NONE) return delta_val[id];
    Ref res(PyObject_CallFunction(delta_cb, "Ki", (unsigned long long)s, (int)lid));
    std::vector<uint64_t> out;
    flatten(res.o, out, as_u64);
    std::pair<uint32_t, uint32_t> v((uint32_t)delta_states.size(), (uint32_t)out.size());
    delta_states.insert(delta_states.end(), out.begin(), out.end());
    delta_tab.insert(key, slot);
    delta_val.push_back(v);
    return v;
  }

  bool accepting(uint64_t s) {
    size_t slot = 0;
    uint32_t id = acc_tab.find(&s, &slot);
    if (id != NONE) return acc_val[id];
    Ref res(PyObject_CallOneArg(accepting_cb, Ref(PyLong_FromUnsignedLongLong(s)).o));
    int t = PyObject_IsTrue(res.o);
    if (t < 0) throw PyFail();
    acc_tab.insert(&s, slot);
    acc_val.push_back((uint8_t)t);
    return t;
  }

  double to_accepting(int lvl, uint64_t s, long long code) const {
    if (!bound.product) {
      const std::vector<double>& Vt = bound.V[0];
      const std::vector<double>& Ut = bound.U[0];
      size_t n = (size_t)bound.nst[0];
      double out = 0.0;
      for (int i = 0; i < M; ++i) {
        size_t at = ((size_t)i * n + s) * p + region(code, i);
        out += i < lvl ? Ut[at] : Vt[at];
      }
      return out;
    }
    const int n = bound.n_parts;
    long long k = (long long)(s % (uint64_t)(n + 1));
    uint64_t rest = s / (uint64_t)(n + 1);
    if (k == n) {
      if (lvl == 0) return 0.0;
      k = 0;
    }
    long long comps[64];
    for (int j = 0; j < n; ++j) comps[j] = (long long)((rest / bound.radix[j]) % bound.nst[j]);
    double total = 0.0;
    for (int i = 0; i < M; ++i) {
      int r = region(code, i);
      double best = 0.0;
      for (int j = (int)k; j < n; ++j) {
        size_t at = ((size_t)i * bound.nst[j] + comps[j]) * p + r;
        double v = i < lvl ? bound.U[j][at] : bound.V[j][at];
        if (v > best) best = v;
      }
      if (best == INF) return INF;
      total += best;
    }
    return total;
  }

  // the cycle search's bound tables back to (s, code): false if there are none
  bool cycle_tables(uint64_t s, long long code, std::vector<double>& D, std::vector<double>& U) {
    Ref res(PyObject_CallFunction(cycle_tables_cb, "KL", (unsigned long long)s, code));
    if (res.o == Py_None) return false;
    D.clear();
    U.clear();
    flatten(PyTuple_GetItem(res.o, 0), D, as_double);
    flatten(PyTuple_GetItem(res.o, 1), U, as_double);
    size_t want = (size_t)M * (size_t)n_states * (size_t)p;
    if (D.size() != want || U.size() != want) {
      PyErr_SetString(PyExc_ValueError, "kernel: cycle tables of the wrong size");
      throw PyFail();
    }
    return true;
  }

  double cycle_lower(uint64_t s, long long code) {
    Ref res(PyObject_CallFunction(cycle_lower_cb, "KL", (unsigned long long)s, code));
    return as_double(res.o);
  }
};

// Keys ---------------------------------------------------------------------------------------
inline uint64_t head(int lvl, uint64_t s) { return (uint64_t)lvl | (s << 8); }
inline int level_of(const uint64_t* k) { return (int)(k[0] & 0xFF); }
inline uint64_t state_of(const uint64_t* k) { return k[0] >> 8; }

inline uint64_t get_mask(const Kernel& K, const uint64_t* k, int i) {
  int w = i / K.per_word, b = (i % K.per_word) * K.p;
  uint64_t x = k[2 + w] >> b;
  return K.p == 64 ? x : (x & ((1ULL << K.p) - 1));
}
inline void set_mask(const Kernel& K, uint64_t* k, int i, uint64_t m) {
  int w = i / K.per_word, b = (i % K.per_word) * K.p;
  uint64_t full = K.p == 64 ? ~0ULL : ((1ULL << K.p) - 1);
  k[2 + w] = (k[2 + w] & ~(full << b)) | (m << b);
}
inline uint32_t get_rel(const uint64_t* k, int i) {
  return (uint32_t)(k[2 + i / 2] >> (32 * (i % 2)));
}
inline void set_rel(uint64_t* k, int i, uint32_t r) {
  int sh = 32 * (i % 2);
  k[2 + i / 2] = (k[2 + i / 2] & ~(0xFFFFFFFFULL << sh)) | ((uint64_t)r << sh);
}

// Successors: the micro-move graph (_Model.successors).  `copy(i, key, r2, out)` moves agent
// i's copy part into out (false: no copy survives).
template <class Copy>
void successors(Kernel& K, const uint64_t* u, int W, Copy copy, std::vector<uint64_t>& out,
                std::vector<double>& wts) {
  out.clear();
  wts.clear();
  int lvl = level_of(u);
  uint64_t s = state_of(u);
  long long code = (long long)u[1];
  long long stride = K.stride[lvl];
  int r = K.region(code, lvl);
  bool last = lvl == K.M - 1;
  uint64_t buf[KMAX];
  for (const auto& [r2, w] : K.succ[lvl][r]) {
    std::memcpy(buf, u, sizeof(uint64_t) * W);
    if (K.type_a && !copy(lvl, u, r2, buf)) continue;
    long long code2 = code + stride * (r2 - r);
    buf[1] = (uint64_t)code2;
    if (!last) {
      buf[0] = head(lvl + 1, s);
      out.insert(out.end(), buf, buf + W);
      wts.push_back(w);
      continue;
    }
    int32_t lid = K.full_info(code2);
    if (lid < 0) continue;
    auto [off, cnt] = K.delta(s, lid);
    for (uint32_t j = 0; j < cnt; ++j) {
      buf[0] = head(0, K.delta_states[off + j]);
      out.insert(out.end(), buf, buf + W);
      wts.push_back(w);
    }
  }
  K.edges += wts.size();
}

}  // namespace
