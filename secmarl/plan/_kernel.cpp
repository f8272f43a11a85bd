// Compiled search kernel of the fast planner (secmarl.plan.astar): the same searches as the Python
// reference kernel (kernel_python.search_python and _cycle), over packed nodes.
//
// A node is a fixed number of 64-bit words:
//   word 0: level | NBA state << 8;  word 1: the real global state's code (as in product_model._Model);
//   then, with Type-A, the copy part: in the prefix search the agents' copy masks, packed
//   64 / p to a word; in a cycle search the agents' interned copy relations, two 32-bit ids
//   to a word.
// The node store keeps keys packed bit by bit (kernel/codec.hpp; the cycle search's in
// cycle.hpp) in block arrays, found through an open-addressing table of (fingerprint, id)
// slots; distance, parent, ... are block arrays indexed by the id (kernel/store.hpp).  The heap
// is a binary heap of (f, tick, id) with the Python kernel's tie-break (f, then insertion
// order), so both kernels settle nodes in the same order.  The task automaton is compiled to
// cubes over proposition bit sets (kernel/automaton.hpp); only other automata, the bound
// tables of the cycle searches (once per agent and target) and, for per-agent automata, the
// cycle bound (once per node) are called back in Python.
//
// Entry point: search(spec: dict) -> tuple | None (see kernel_compiled._spec for the fields).
//
// Layout: kernel/py.hpp (Python glue), kernel/store.hpp (node table, block arrays and heap),
// kernel/automaton.hpp (the compiled task automaton), kernel/model.hpp (the tables of the
// product model), kernel/codec.hpp (packed prefix keys), kernel/cycle.hpp (the cycle search);
// this file holds the prefix search, loading the spec, and the module's entry point.

#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <vector>

#include "kernel/automaton.hpp"
#include "kernel/codec.hpp"
#include "kernel/cycle.hpp"
#include "kernel/model.hpp"
#include "kernel/py.hpp"
#include "kernel/store.hpp"

namespace {

PyObject* solve(Kernel& K, PyObject* init) {
  const int W = 2 + (K.type_a ? K.mask_words : 0);
  Codec C;
  C.init(K);
  Table nodes;  // packed keys (codec.hpp)
  nodes.reset_bytes(C.bytes);
  Blocks<double> dist;
  Blocks<uint32_t> parent, last, dom_next;
  Blocks<uint8_t> done;
  Table dom;  // (level, state, code) -> first settled node of that key
  dom.reset_bytes(C.head_bytes);
  std::vector<uint32_t> dom_first;
  Heap heap;
  uint64_t packed[KMAX], hk[KMAX];
  auto add_node = [&](double d, uint32_t par) {
    dist.push_back(d);
    parent.push_back(par);
    last.push_back(0);
    done.push_back(0);
    if (K.type_a) dom_next.push_back(NONE);
  };
  PyObject* seq = PySequence_Fast(init, "init must be a sequence");
  if (!seq) throw PyFail();
  Ref seq_ref(seq);
  for (Py_ssize_t j = 0; j < PySequence_Fast_GET_SIZE(seq); ++j) {
    PyObject* t = PySequence_Fast_GET_ITEM(seq, j);  // (s, code, masks)
    uint64_t key[KMAX];
    std::memset(key, 0, sizeof(key));
    key[0] = head(0, as_u64(PyTuple_GetItem(t, 0)));
    key[1] = as_u64(PyTuple_GetItem(t, 1));
    if (K.type_a) {
      std::vector<uint64_t> masks;
      flatten(PyTuple_GetItem(t, 2), masks, as_u64);
      for (int i = 0; i < K.M; ++i) {
        if (masks[i] & ~K.allowed[(size_t)i * K.p + K.region((long long)key[1], i)]) {
          PyErr_SetString(PyExc_ValueError, "kernel: an initial copy outside the allowed ones");
          throw PyFail();
        }
        set_mask(K, key, i, masks[i]);
      }
    }
    int rs0[64];
    for (int i = 0; i < K.M; ++i) rs0[i] = K.region((long long)key[1], i);
    C.encode(key, rs0, packed);
    size_t slot = 0;
    uint32_t id = nodes.find(packed, &slot);
    if (id == NONE) {
      id = nodes.insert(packed, slot);
      add_node(0.0, NONE);
    }
    double f = K.to_accepting(0, state_of(key), (long long)key[1]);
    if (f < INF) heap.push(f, id, last);
  }
  double best = INF, best_g = 0.0, best_cost = 0.0;
  uint32_t best_a = NONE;
  std::vector<long long> best_codes, codes;
  std::vector<int> best_copy, copy;
  double lb = K.stop_lb < INF ? K.stop_lb : 0.0;
  long long accepting_seen = 0, searches = 0;
  CycleSearch cyc(K);
  std::vector<uint64_t> out;
  std::vector<double> wts;
  std::vector<uint8_t> regs;
  std::vector<uint64_t> packs, hashes;
  auto copy_fn = [&K](int i, const uint64_t* u, int r2, uint64_t* buf) {
    uint64_t x = K.post(i, get_mask(K, u, i), r2);
    if (!x) return false;
    set_mask(K, buf, i, x);
    return true;
  };
  const double beta = K.beta;
  while (!heap.empty()) {
    Entry e = heap.pop();
    K.check_guard("prefix search", nodes.size());
    if (done[e.id] || e.tick != last[e.id]) continue;
    const double g = dist[e.id];
    if (beta * e.f + (1.0 - beta) * lb >= best) break;
    done[e.id] = 1;
    uint64_t u[KMAX];
    int rs[64];
    nodes.key_words(e.id, packed);
    C.decode(packed, u, rs);
    if (K.type_a) {
      C.head_of(packed, hk);
      size_t slot = 0;
      uint32_t d = dom.find(hk, &slot);
      bool dominated = false;
      if (d == NONE) {
        dom.insert(hk, slot);
        dom_first.push_back(e.id);
      } else {  // packed keys of one head compare bitwise like the copy masks (codec.hpp)
        const uint8_t* pu = nodes.raw(e.id);
        for (uint32_t o = dom_first[d]; o != NONE && !dominated; o = dom_next[o]) {
          const uint8_t* po = nodes.raw(o);
          dominated = true;
          for (int b = 0; b < C.bytes && dominated; ++b) dominated = (pu[b] & ~po[b]) == 0;
        }
        if (dominated) continue;
        dom_next[e.id] = dom_first[d];
        dom_first[d] = e.id;
      }
    }
    if (level_of(u) == 0 && K.accepting(state_of(u))) {
      ++accepting_seen;
      double budget = (beta >= 1.0 || best == INF) ? INF : (best - beta * g) / (1.0 - beta);
      if (K.cycle_lower(state_of(u), (long long)u[1]) < budget) {
        ++searches;
        double c;
        if (cyc.run(u, budget, &c, &codes, &copy)) {
          double j = beta * g + (1.0 - beta) * c;
          if (j < best) {
            best = j;
            best_a = e.id;
            best_g = dist[e.id];
            best_cost = c;
            best_codes = codes;
            best_copy = copy;
          }
        }
      }
    }
    successors(K, u, W, rs, copy_fn, out, wts, regs);
    const int mover = level_of(u), r_u = rs[mover];
    const size_t n_out = wts.size(), PW = (size_t)C.words;
    packs.resize(n_out * PW);
    hashes.resize(n_out);
    for (size_t j = 0; j < n_out; ++j) {  // pack and hash all, fetching their slots meanwhile
      rs[mover] = regs[j];
      C.encode(&out[j * W], rs, &packs[j * PW]);
      hashes[j] = nodes.hash(&packs[j * PW]);
      nodes.prefetch(hashes[j]);
    }
    for (size_t j = 0; j < n_out; ++j) {
      const uint64_t* v = &out[j * W];
      const uint64_t* pk = &packs[j * PW];
      double nd = g + wts[j];
      rs[mover] = regs[j];
      size_t slot = 0;
      uint32_t id = nodes.find_h(pk, hashes[j], &slot);
      if (nd < (id == NONE ? INF : dist[id])) {
        double hv = K.to_accepting(level_of(v), state_of(v), rs);
        if (hv == INF) continue;
        if (id == NONE) {
          id = nodes.insert_h(pk, hashes[j], slot);
          add_node(nd, e.id);
        } else {
          dist[id] = nd;
          parent[id] = e.id;
        }
        heap.push(nd + hv, id, last);
      }
    }
    rs[mover] = r_u;
  }
  if (best_a != NONE) best_g = dist[best_a];
  long long states = 0;
  for (size_t id = 0; id < nodes.size(); ++id) {
    nodes.key_words((uint32_t)id, packed);
    states += Codec::level(packed, C.lbits) == 0;
  }
  // result: (best, prefix_cost, prefix level-0 (s, code) list, suffix_cost, cycle codes, copy,
  //          nodes, states, edges, searches, accepting_seen)
  PyObject* pre = Py_None;
  PyObject* cyc_codes = Py_None;
  PyObject* cp = Py_None;
  Py_INCREF(Py_None);
  Py_INCREF(Py_None);
  Py_INCREF(Py_None);
  if (best_a != NONE) {
    std::vector<uint32_t> chain;
    for (uint32_t v = best_a; v != NONE; v = parent[v]) {
      nodes.key_words(v, packed);
      if (Codec::level(packed, C.lbits) == 0) chain.push_back(v);
    }
    std::reverse(chain.begin(), chain.end());
    Py_DECREF(pre);
    pre = PyList_New((Py_ssize_t)chain.size());
    if (!pre) throw PyFail();
    for (size_t j = 0; j < chain.size(); ++j) {
      uint64_t k[KMAX];
      int rk[64];
      nodes.key_words(chain[j], packed);
      C.decode(packed, k, rk);
      PyList_SET_ITEM(pre, j, Py_BuildValue("(KK)", (unsigned long long)state_of(k),
                                            (unsigned long long)k[1]));
    }
    Py_DECREF(cyc_codes);
    cyc_codes = PyList_New((Py_ssize_t)best_codes.size());
    for (size_t j = 0; j < best_codes.size(); ++j)
      PyList_SET_ITEM(cyc_codes, j, PyLong_FromLongLong(best_codes[j]));
    if (K.type_a) {
      Py_DECREF(cp);
      cp = PyTuple_New((Py_ssize_t)best_copy.size());
      for (size_t j = 0; j < best_copy.size(); ++j)
        PyTuple_SET_ITEM(cp, j, PyLong_FromLong(best_copy[j]));
    }
  }
  // the kernel's own memory at its peak (capacities; containers never shrink), in bytes
  size_t per_node = dist.bytes() + parent.bytes() + last.bytes() + done.bytes() + dom_next.bytes();
  size_t dominance = dom.bytes() + dom_first.capacity() * sizeof(uint32_t);
  PyObject* mem = Py_BuildValue(
      "{s:n,s:n,s:n,s:n,s:n,s:n,s:n,s:i,s:i}", "node_table", (Py_ssize_t)nodes.bytes(), "node_arrays",
      (Py_ssize_t)per_node, "heap", (Py_ssize_t)heap.bytes(), "dominance", (Py_ssize_t)dominance,
      "cycle_search", (Py_ssize_t)cyc.max_bytes(), "caches", (Py_ssize_t)K.cache_bytes(), "nodes",
      (Py_ssize_t)nodes.size(), "key_bytes", C.bytes, "relation_id_bits", cyc.rb);
  if (!mem) throw PyFail();
  return Py_BuildValue("(ddNdNNnLKLLN)", best, best_g, pre, best_cost, cyc_codes, cp,
                       (Py_ssize_t)nodes.size(), states, (unsigned long long)K.edges, searches,
                       accepting_seen, mem);
}

void load(Kernel& K, PyObject* spec) {
  K.M = (int)as_ll(item(spec, "M"));
  K.p = (int)as_ll(item(spec, "p"));
  if (K.M < 1 || K.M > 64 || K.p < 1 || K.p > 64) {
    PyErr_SetString(PyExc_ValueError, "kernel: 1 <= agents, regions <= 64");
    throw PyFail();
  }
  K.type_a = PyObject_IsTrue(item(spec, "type_a")) == 1;
  K.type_b = PyObject_IsTrue(item(spec, "type_b")) == 1;
  K.beta = as_double(item(spec, "beta"));
  K.stop_lb = as_double(item(spec, "stop_lb"));
  flatten(item(spec, "stride"), K.stride, as_ll);
  flatten(item(spec, "allowed"), K.allowed, as_u64);
  flatten(item(spec, "csucc"), K.csucc, as_u64);
  flatten(item(spec, "obs"), K.obs, as_ll);
  flatten(item(spec, "label_class"), K.lclass, as_ll);
  flatten(item(spec, "class_radix"), K.cradix, as_ll);
  std::vector<long long> sec;
  flatten(item(spec, "secret"), sec, as_ll);
  K.secret.assign(sec.begin(), sec.end());
  flatten(item(spec, "dist"), K.dist, as_double);
  // succ: [agent][region] -> flat (target, weight) pairs
  PyObject* succ = item(spec, "succ");
  K.succ.assign(K.M, std::vector<std::vector<std::pair<int, double>>>(K.p));
  for (int i = 0; i < K.M; ++i)
    for (int r = 0; r < K.p; ++r) {
      PyObject* row = PySequence_GetItem(succ, i);
      if (!row) throw PyFail();
      Ref rr(row);
      PyObject* moves = PySequence_GetItem(row, r);
      if (!moves) throw PyFail();
      Ref mr(moves);
      std::vector<double> flat;
      flatten(moves, flat, as_double);
      for (size_t j = 0; j + 1 < flat.size(); j += 2)
        K.succ[i][r].emplace_back((int)flat[j], flat[j + 1]);
    }
  PyObject* b = item(spec, "bound");  // (product, radix, nst, [(V, U), ...], layered)
  K.bound.product = PyObject_IsTrue(PyTuple_GetItem(b, 0)) == 1;
  K.bound.layered = PyObject_IsTrue(PyTuple_GetItem(b, 4)) == 1;
  flatten(PyTuple_GetItem(b, 1), K.bound.radix, as_ll);
  flatten(PyTuple_GetItem(b, 2), K.bound.nst, as_ll);
  PyObject* tabs = PyTuple_GetItem(b, 3);
  if (!tabs) throw PyFail();
  K.bound.n_parts = (int)PySequence_Size(tabs);
  for (int j = 0; j < K.bound.n_parts; ++j) {
    Ref t(PySequence_GetItem(tabs, j));
    K.bound.V.emplace_back();
    K.bound.U.emplace_back();
    flatten(PyTuple_GetItem(t.o, 0), K.bound.V.back(), as_double);
    flatten(PyTuple_GetItem(t.o, 1), K.bound.U.back(), as_double);
    size_t want = (size_t)K.M * (K.bound.layered ? 2 : 1) * (size_t)K.bound.nst[j] * K.p;
    if (K.bound.nst.size() != (size_t)K.bound.n_parts || K.bound.V.back().size() != want ||
        K.bound.U.back().size() != want) {
      PyErr_SetString(PyExc_ValueError, "kernel: bound tables of the wrong size");
      throw PyFail();
    }
  }
  PyObject* sync = PyTuple_GetItem(b, 5);  // (horizon, classes, E, U) or None
  if (!sync) throw PyFail();
  if (sync != Py_None) {
    K.bound.sync_h = (int)as_ll(PyTuple_GetItem(sync, 0));
    std::vector<long long> cls;
    flatten(PyTuple_GetItem(sync, 1), cls, as_ll);
    K.bound.sync_class.assign(cls.begin(), cls.end());
    PyObject* se = PyTuple_GetItem(sync, 2);
    PyObject* su = PyTuple_GetItem(sync, 3);
    if (!K.bound.layered || K.bound.sync_h < 0 || (int)cls.size() != K.M) {
      PyErr_SetString(PyExc_ValueError, "kernel: synchronous bound without its layers");
      throw PyFail();
    }
    for (int i = 0; i < K.M; ++i) {
      int j = K.bound.sync_class[i];
      if (j < 0 || j >= K.bound.n_parts) {
        PyErr_SetString(PyExc_ValueError, "kernel: synchronous bound class out of range");
        throw PyFail();
      }
      Ref e(PySequence_GetItem(se, i));
      Ref u(PySequence_GetItem(su, i));
      K.bound.SE.emplace_back();
      K.bound.SU.emplace_back();
      flatten(e.o, K.bound.SE.back(), as_double);
      flatten(u.o, K.bound.SU.back(), as_double);
      size_t want = (size_t)(K.bound.sync_h + 1) * 2 * (size_t)K.bound.nst[j] * K.p;
      if (K.bound.SE.back().size() != want || K.bound.SU.back().size() != want) {
        PyErr_SetString(PyExc_ValueError, "kernel: synchronous bound tables of the wrong size");
        throw PyFail();
      }
    }
  }
  PyObject* terms = item(spec, "terms");  // [(a, b or -1, G or None, GW or None), ...]
  Py_ssize_t n_terms = PySequence_Size(terms);
  if (n_terms < 0) throw PyFail();
  for (Py_ssize_t t = 0; t < n_terms; ++t) {
    Ref term(PySequence_GetItem(terms, t));
    if (!term.o) throw PyFail();
    int a = (int)as_ll(PyTuple_GetItem(term.o, 0)), b = (int)as_ll(PyTuple_GetItem(term.o, 1));
    K.bound.ta.push_back(a);
    K.bound.tb.push_back(b);
    K.bound.G.emplace_back();
    K.bound.GW.emplace_back();
    PyObject* g = PyTuple_GetItem(term.o, 2);
    PyObject* gw = PyTuple_GetItem(term.o, 3);
    if (b >= 0) {
      K.bound.pairs = true;
      size_t N = (size_t)K.bound.nst[0] * K.p * K.p;
      flatten(g, K.bound.G.back(), as_double);
      if (gw != Py_None) flatten(gw, K.bound.GW.back(), as_double);
      if (a < 0 || a >= K.M || b >= K.M || K.bound.product || K.bound.G.back().size() != 3 * N ||
          (!K.bound.GW.back().empty() && K.bound.GW.back().size() != N)) {
        PyErr_SetString(PyExc_ValueError, "kernel: pair bound tables of the wrong size");
        throw PyFail();
      }
    }
  }
  K.letter_cb = item(spec, "letter");
  K.delta_cb = item(spec, "delta");
  K.accepting_cb = item(spec, "accepting");
  PyObject* a = item(spec, "automaton");  // None: the callbacks above
  if (a != Py_None) {
    load_automaton(K.aut, a);
    K.compiled = true;
    K.aw = K.aut.parts[0].aw;
    K.class_stride = (int)as_ll(item(spec, "n_classes"));
    flatten(item(spec, "ap_bits"), K.ap_bits, as_u64);
    if (K.ap_bits.size() != (size_t)K.M * K.class_stride * K.aw) {
      PyErr_SetString(PyExc_ValueError, "kernel: ap_bits of the wrong size");
      throw PyFail();
    }
  }
  PyObject* cl = item(spec, "cycle_lower");  // a callable, or (min_cycle, walks or None)
  if (PyTuple_Check(cl)) {
    K.own_cycle_lower = true;
    flatten(PyTuple_GetItem(cl, 0), K.min_cycle, as_double);
    PyObject* w = PyTuple_GetItem(cl, 1);
    K.have_walks = w != Py_None;
    if (K.have_walks) flatten(w, K.walks, as_double);
    if (K.min_cycle.size() != (size_t)K.M * K.p ||
        (K.have_walks && K.walks.size() != (size_t)K.M * as_ll(item(spec, "n_states")) * K.p)) {
      PyErr_SetString(PyExc_ValueError, "kernel: cycle_lower tables of the wrong size");
      throw PyFail();
    }
  } else {
    K.cycle_lower_cb = cl;
  }
  K.first_relation_bits = (int)as_ll(item(spec, "relation_id_bits"));
  if (K.first_relation_bits != 1 && K.first_relation_bits != 2 && K.first_relation_bits != 4 &&
      K.first_relation_bits != 8 && K.first_relation_bits != 16 && K.first_relation_bits != 32) {
    PyErr_SetString(PyExc_ValueError, "kernel: relation_id_bits must be 1, 2, 4, 8, 16 or 32");
    throw PyFail();
  }
  PyObject* ct = item(spec, "cycle_table");
  K.cycle_table_cb = ct == Py_None ? nullptr : ct;
  PyObject* lt = item(spec, "layered_table");  // per-agent automata: (class, agent, s, r)
  K.layered_cb = lt == Py_None ? nullptr : lt;
  PyObject* ls = item(spec, "layered_sync");  // (horizon, classes, fn(agent, s, r)) or None
  if (ls != Py_None) {
    K.cyc_h = (int)as_ll(PyTuple_GetItem(ls, 0));
    std::vector<long long> cls;
    flatten(PyTuple_GetItem(ls, 1), cls, as_ll);
    K.cyc_class.assign(cls.begin(), cls.end());
    K.cyc_sync_cb = PyTuple_GetItem(ls, 2);
    bool ok = K.cyc_h >= 0 && (int)cls.size() == K.M && K.bound.product;
    for (long long j : cls) ok = ok && j >= 0 && j < K.bound.n_parts;
    if (!ok) {
      PyErr_SetString(PyExc_ValueError, "kernel: layered_sync of the wrong shape");
      throw PyFail();
    }
  }
  K.n_states = as_ll(item(spec, "n_states"));
  PyObject* g = item(spec, "guard");
  K.guard = g == Py_None ? nullptr : g;
  PyObject* ms = item(spec, "max_states");
  K.max_states = ms == Py_None ? -1 : as_ll(ms);
  K.per_word = 64 / K.p;
  K.mask_words = (K.M + K.per_word - 1) / K.per_word;
}

PyObject* py_search(PyObject*, PyObject* spec) {
  if (!PyDict_Check(spec)) {
    PyErr_SetString(PyExc_TypeError, "search(spec): spec must be a dict");
    return nullptr;
  }
  try {
    Kernel K;
    load(K, spec);
    return solve(K, item(spec, "init"));
  } catch (PyFail&) {
    return nullptr;
  } catch (std::bad_alloc&) {
    PyErr_NoMemory();
    return nullptr;
  }
}

PyMethodDef methods[] = {
    {"search", py_search, METH_O,
     "search(spec) -> (J, prefix_cost, prefix, suffix_cost, cycle, copy, nodes, states, edges, "
     "cycle_searches, accepting_seen): the fast planner's search (see secmarl.plan.kernel_python)."},
    {nullptr, nullptr, 0, nullptr}};

PyModuleDef module = {PyModuleDef_HEAD_INIT, "_kernel",
                      "Compiled search kernel of secmarl's fast planner.", -1, methods};

}  // namespace

// Bump with every change of search()'s spec or result (secmarl/plan/kernel_compiled.py checks it).
constexpr int ABI = 5;

PyMODINIT_FUNC PyInit__kernel(void) {
  PyObject* m = PyModule_Create(&module);
  if (m && PyModule_AddIntConstant(m, "ABI", ABI) < 0) {
    Py_DECREF(m);
    return nullptr;
  }
  return m;
}
