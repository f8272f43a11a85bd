// Part of the compiled search kernel (secmarl/plan/_kernel.cpp, one translation unit).
#pragma once

#include <Python.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <vector>

#include "automaton.hpp"
#include "py.hpp"
#include "store.hpp"

namespace {

struct Bound {  // the prefix search's A* bound (_Model.to_accepting)
  bool product = false;
  int n_parts = 1;
  std::vector<long long> radix, nst;           // per class
  std::vector<std::vector<double>> V, U;       // per class: [agent][state][region]
  // per-agent product with terminal costs (ProductAutomaton.terminal_bound): V, U per class
  // are [agent][layer][state][region], the layer of class j by ProductAutomaton.cycle_layers
  bool layered = false;
  // its synchronous part (layered only): per agent the class sync_class[i] and the tables
  // SE[i], SU[i] = [step][layer][state][region] for steps 0..sync_h (empty: none)
  int sync_h = -1;
  std::vector<int> sync_class;
  std::vector<std::vector<double>> SE, SU;
  // monolithic automata with coupled pairs (bounds.GroupRelaxation, _Model.terms): the terms
  // of the sum in order; term t is agent ta[t] alone (tb[t] < 0: its V/U rows) or the pair
  // (ta[t], tb[t]) with G[t] = [phase][state][region of ta][region of tb] and, when the pair's
  // closed walks were computed, GW[t] = [state][region of ta][region of tb] (else empty)
  bool pairs = false;
  std::vector<int> ta, tb;
  std::vector<std::vector<double>> G, GW;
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
  PyObject *cycle_lower_cb = nullptr, *cycle_table_cb = nullptr, *guard = nullptr;
  long long n_states = 0;  // automaton states (rows of the cycle tables)
  long long max_states = -1;
  int first_relation_bits = 8;  // the cycle searches' first width of a relation id
  uint64_t edges = 0;
  long long guard_calls = 0;

  // the automaton: compiled (automaton.hpp) or, for other automata, Python callbacks
  bool compiled = false;
  Automaton aut;
  int aw = 1;                     // words of a letter's proposition bits
  std::vector<uint64_t> ap_bits;  // [(agent * n_classes_max + class) * aw]: its propositions
  int class_stride = 0;           // n_classes_max
  Table letter_tab{1};            // label-class key -> letter id
  std::vector<int32_t> letter_val;
  std::vector<uint64_t> letter_bits;  // [letter id * aw] (compiled)
  Table delta_tab{2};
  std::vector<std::pair<uint32_t, uint32_t>> delta_val;  // (offset, count) into delta_states
  std::vector<uint64_t> delta_states, succ_buf;
  Table acc_tab{1};
  std::vector<uint8_t> acc_val;
  // the cycle searches' bounds: min_cycle [agent][region], walks [agent][state * p + region]
  // (compiled cycle_lower of a monolithic automaton), else a Python callback cached per node
  bool own_cycle_lower = false, have_walks = false;
  std::vector<double> min_cycle, walks;
  Table lower_tab{2};
  std::vector<double> lower_val;
  Table ctab_tab{2};  // (state, agent * p + region) -> its (D, U) rows
  std::vector<std::vector<double>> ctab_rows;
  // per-agent automata (bound.product): the cycle searches' layered tables
  // (ProductAutomaton.cycle_tables), per (class, agent, class state, region) the rows
  // D[layer][state][region] then U[layer][state][region], fetched once each
  PyObject* layered_cb = nullptr;
  Table ltab_tab{2};
  std::vector<std::vector<double>> ltab_rows;
  // and by the number of letters left (ProductAutomaton.cycle_tables' sync): per agent its
  // class cyc_class[i], per (agent, class state, region) E[step][layer][state][region] then
  // U, steps 0..cyc_h (cyc_h < 0: none)
  PyObject* cyc_sync_cb = nullptr;
  int cyc_h = -1;
  std::vector<int> cyc_class;
  Table stab_tab{2};
  std::vector<std::vector<double>> stab_rows;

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

  bool type_b_ok(const int* rs) const {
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

  // letter id of the real state with regions rs, or -1 if it violates Type-B
  int32_t letter(const int* rs) {
    if (type_b && !type_b_ok(rs)) return -1;
    uint64_t lkey = 0;
    for (int i = 0; i < M; ++i) lkey += (uint64_t)lclass[(size_t)i * p + rs[i]] * cradix[i];
    size_t ls;
    uint32_t lidx = letter_tab.find(&lkey, &ls);
    if (lidx != NONE) return letter_val[lidx];
    int32_t lid;
    if (compiled) {
      lid = (int32_t)letter_val.size();
      size_t at = letter_bits.size();
      letter_bits.resize(at + aw, 0);
      for (int i = 0; i < M; ++i) {
        const uint64_t* b =
            &ap_bits[((size_t)i * class_stride + lclass[(size_t)i * p + rs[i]]) * aw];
        for (int w = 0; w < aw; ++w) letter_bits[at + w] |= b[w];
      }
    } else {
      Ref classes(PyTuple_New(M));
      for (int i = 0; i < M; ++i) {
        PyObject* v = PyLong_FromLongLong(lclass[(size_t)i * p + rs[i]]);
        if (!v) throw PyFail();
        PyTuple_SET_ITEM(classes.o, i, v);
      }
      Ref res(PyObject_CallOneArg(letter_cb, classes.o));
      lid = (int32_t)as_ll(res.o);
    }
    letter_tab.insert(&lkey, ls);
    letter_val.push_back(lid);
    return lid;
  }

  std::pair<uint32_t, uint32_t> delta(uint64_t s, int32_t lid) {
    uint64_t key[2] = {s, (uint64_t)lid};
    size_t slot = 0;
    uint32_t id = delta_tab.find(key, &slot);
    if (id != NONE) return delta_val[id];
    if (compiled) {
      aut.successors(s, &letter_bits[(size_t)lid * aw], succ_buf);
    } else {
      Ref res(PyObject_CallFunction(delta_cb, "Ki", (unsigned long long)s, (int)lid));
      succ_buf.clear();
      flatten(res.o, succ_buf, as_u64);
    }
    std::pair<uint32_t, uint32_t> v((uint32_t)delta_states.size(), (uint32_t)succ_buf.size());
    delta_states.insert(delta_states.end(), succ_buf.begin(), succ_buf.end());
    delta_tab.insert(key, slot);
    delta_val.push_back(v);
    return v;
  }

  bool accepting(uint64_t s) {
    if (compiled) return aut.accepting(s);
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
    int rs[64];
    for (int i = 0; i < M; ++i) rs[i] = region(code, i);
    return to_accepting(lvl, s, rs);
  }
  // the same from the regions rs of the node's code
  double to_accepting(int lvl, uint64_t s, const int* rs) const {
    if (!bound.product) {
      const std::vector<double>& Vt = bound.V[0];
      const std::vector<double>& Ut = bound.U[0];
      size_t n = (size_t)bound.nst[0];
      double out = 0.0;
      if (bound.pairs) {
        size_t N = n * (size_t)p * (size_t)p;
        for (size_t t = 0; t < bound.ta.size(); ++t) {
          int i = bound.ta[t], j = bound.tb[t];
          if (j < 0) {
            size_t at = ((size_t)i * n + s) * p + rs[i];
            out += i < lvl ? Ut[at] : Vt[at];
          } else {
            size_t ph = (size_t)(i < lvl) + (size_t)(j < lvl);
            out += bound.G[t][ph * N + ((size_t)s * p + rs[i]) * p + rs[j]];
          }
        }
        return out;
      }
      for (int i = 0; i < M; ++i) {
        size_t at = ((size_t)i * n + s) * p + rs[i];
        out += i < lvl ? Ut[at] : Vt[at];
      }
      return out;
    }
    const int n = bound.n_parts;
    long long k = (long long)(s % (uint64_t)(n + 1));
    uint64_t rest = s / (uint64_t)(n + 1);
    if (bound.layered) {
      long long comps[64];
      size_t off[64];  // start of the layer this node reads, per class
      for (int j = 0; j < n; ++j) {
        comps[j] = (long long)((rest / bound.radix[j]) % bound.nst[j]);
        int layer = k == n ? (lvl == 0 ? 1 : 0) : (j < k ? 1 : 0);
        off[j] = ((size_t)layer * bound.nst[j] + comps[j]) * p;
      }
      double total = 0.0;
      for (int i = 0; i < M; ++i) {
        double best = 0.0;
        for (int j = 0; j < n; ++j) {
          size_t at = (size_t)i * 2 * bound.nst[j] * p + off[j] + rs[i];
          double v = i < lvl ? bound.U[j][at] : bound.V[j][at];
          if (v > best) best = v;
        }
        total += best;
      }
      if (bound.sync_h >= 0) {
        double least = INF;
        for (int c = 0; c <= bound.sync_h; ++c) {
          double sum = 0.0;
          for (int i = 0; i < M; ++i) {
            int j = bound.sync_class[i];
            size_t per = 2 * (size_t)bound.nst[j] * p;  // one step
            const std::vector<double>& t = i < lvl ? bound.SU[i] : bound.SE[i];
            sum += t[(size_t)c * per + off[j] + rs[i]];
          }
          if (sum < least) least = sum;
        }
        return total >= least ? total : least;
      }
      return total;
    }
    if (k == n) {
      if (lvl == 0) return 0.0;
      k = 0;
    }
    long long comps[64];
    for (int j = 0; j < n; ++j) comps[j] = (long long)((rest / bound.radix[j]) % bound.nst[j]);
    double total = 0.0;
    for (int i = 0; i < M; ++i) {
      int r = rs[i];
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

  size_t cache_bytes() const {
    size_t out = letter_tab.bytes() + delta_tab.bytes() + acc_tab.bytes() + lower_tab.bytes() +
                 ctab_tab.bytes() + (letter_bits.capacity() + delta_states.capacity()) * 8 +
                 (letter_val.capacity() + acc_val.capacity()) * 4 + lower_val.capacity() * 8 +
                 delta_val.capacity() * 8;
    for (const auto& r : ctab_rows) out += r.capacity() * sizeof(double);
    out += ltab_tab.bytes() + stab_tab.bytes();
    for (const auto& r : ltab_rows) out += r.capacity() * sizeof(double);
    for (const auto& r : stab_rows) out += r.capacity() * sizeof(double);
    return out;
  }

  // agent i's cycle-search bound tables back to (s, region r): (D, U) rows of n_states * p
  // values each, fetched once per (i, s, r); false if there are none (per-agent automata)
  bool cycle_table(int i, uint64_t s, int r, const double** D, const double** U) {
    if (cycle_table_cb == nullptr) return false;
    uint64_t key[2] = {s, (uint64_t)i * (uint64_t)p + (uint64_t)r};
    size_t slot = 0;
    uint32_t id = ctab_tab.find(key, &slot);
    if (id == NONE) {
      Ref res(PyObject_CallFunction(cycle_table_cb, "iKi", i, (unsigned long long)s, r));
      std::vector<double> rows;
      flatten(PyTuple_GetItem(res.o, 0), rows, as_double);
      flatten(PyTuple_GetItem(res.o, 1), rows, as_double);
      if (rows.size() != 2 * (size_t)n_states * (size_t)p) {
        PyErr_SetString(PyExc_ValueError, "kernel: cycle tables of the wrong size");
        throw PyFail();
      }
      id = ctab_tab.insert(key, slot);
      ctab_rows.push_back(std::move(rows));  // its buffer never moves: pointers stay valid
    }
    *D = ctab_rows[id].data();
    *U = *D + (size_t)n_states * (size_t)p;
    return true;
  }

  // class j's layered tables for agent i back to (class state s, region r): D rows of
  // 2 * nst[j] * p values, then as many U rows; false without them (monolithic automata)
  bool layered_table(int j, int i, long long s, int r, const double** D) {
    if (layered_cb == nullptr) return false;
    uint64_t key[2] = {(uint64_t)j * (uint64_t)M + (uint64_t)i,
                       (uint64_t)s * (uint64_t)p + (uint64_t)r};
    size_t slot = 0;
    uint32_t id = ltab_tab.find(key, &slot);
    if (id == NONE) {
      Ref res(PyObject_CallFunction(layered_cb, "iiLi", j, i, s, r));
      std::vector<double> rows;
      flatten(PyTuple_GetItem(res.o, 0), rows, as_double);
      flatten(PyTuple_GetItem(res.o, 1), rows, as_double);
      if (rows.size() != 4 * (size_t)bound.nst[j] * (size_t)p) {
        PyErr_SetString(PyExc_ValueError, "kernel: layered cycle tables of the wrong size");
        throw PyFail();
      }
      id = ltab_tab.insert(key, slot);
      ltab_rows.push_back(std::move(rows));  // its buffer never moves: pointers stay valid
    }
    *D = ltab_rows[id].data();
    return true;
  }

  // agent i's synchronous cycle tables back to (state s of its class cyc_class[i], region r)
  const double* sync_table(int i, long long s, int r) {
    uint64_t key[2] = {(uint64_t)i, (uint64_t)s * (uint64_t)p + (uint64_t)r};
    size_t slot = 0;
    uint32_t id = stab_tab.find(key, &slot);
    if (id == NONE) {
      Ref res(PyObject_CallFunction(cyc_sync_cb, "iLi", i, s, r));
      std::vector<double> rows;
      flatten(PyTuple_GetItem(res.o, 0), rows, as_double);
      flatten(PyTuple_GetItem(res.o, 1), rows, as_double);
      if (rows.size() != 4 * (size_t)(cyc_h + 1) * (size_t)bound.nst[cyc_class[i]] * p) {
        PyErr_SetString(PyExc_ValueError, "kernel: synchronous cycle tables of the wrong size");
        throw PyFail();
      }
      id = stab_tab.insert(key, slot);
      stab_rows.push_back(std::move(rows));
    }
    return stab_rows[id].data();
  }

  // lower bound on the cost of a cycle through the accepting level-0 node (s, code)
  // (_Model.cycle_lower)
  double cycle_lower(uint64_t s, long long code) {
    if (own_cycle_lower) {
      double out = 0.0, w = 0.0;
      int rs[64];
      for (int i = 0; i < M; ++i) {
        int r = rs[i] = region(code, i);
        out += min_cycle[(size_t)i * p + r];
        if (have_walks && !bound.pairs) w += walks[((size_t)i * n_states + s) * p + r];
      }
      if (have_walks && bound.pairs) {
        for (size_t t = 0; t < bound.ta.size(); ++t) {
          int i = bound.ta[t], j = bound.tb[t];
          if (j >= 0 && !bound.GW[t].empty()) {
            w += bound.GW[t][((size_t)s * p + rs[i]) * p + rs[j]];
            continue;
          }
          w += walks[((size_t)i * n_states + s) * p + rs[i]];
          if (j >= 0) w += walks[((size_t)j * n_states + s) * p + rs[j]];
        }
      }
      return have_walks && w > out ? w : out;
    }
    uint64_t key[2] = {s, (uint64_t)code};
    size_t slot = 0;
    uint32_t id = lower_tab.find(key, &slot);
    if (id != NONE) return lower_val[id];
    Ref res(PyObject_CallFunction(cycle_lower_cb, "KL", (unsigned long long)s, code));
    double v = as_double(res.o);
    lower_tab.insert(key, slot);
    lower_val.push_back(v);
    return v;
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
// i's copy part into out (false: no copy survives).  rs: the regions of u (unchanged on
// return); regs[j]: the region the moving agent enters in successor j.
template <class Copy>
void successors(Kernel& K, const uint64_t* u, int W, int* rs, Copy copy,
                std::vector<uint64_t>& out, std::vector<double>& wts,
                std::vector<uint8_t>& regs) {
  out.clear();
  wts.clear();
  regs.clear();
  int lvl = level_of(u);
  uint64_t s = state_of(u);
  long long code = (long long)u[1];
  long long stride = K.stride[lvl];
  int r = rs[lvl];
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
      regs.push_back((uint8_t)r2);
      continue;
    }
    rs[lvl] = r2;
    int32_t lid = K.letter(rs);
    rs[lvl] = r;
    if (lid < 0) continue;
    auto [off, cnt] = K.delta(s, lid);
    for (uint32_t j = 0; j < cnt; ++j) {
      buf[0] = head(0, K.delta_states[off + j]);
      out.insert(out.end(), buf, buf + W);
      wts.push_back(w);
      regs.push_back((uint8_t)r2);
    }
  }
  K.edges += wts.size();
}

}  // namespace
