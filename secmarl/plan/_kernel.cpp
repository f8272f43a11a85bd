// Compiled search kernel of the fast planner (secmarl._fast): the same searches as the Python
// reference kernel (_fast._solve's prefix A* and _fast._cycle), over packed nodes.
//
// A node is a fixed number of 64-bit words:
//   word 0: level | NBA state << 8;  word 1: the real global state's code (as in _Model);
//   then, with Type-A, the copy part: in the prefix search the agents' copy masks, packed
//   64 / p to a word; in a cycle search the agents' interned copy relations, two 32-bit ids
//   to a word.
// Nodes live in flat arrays indexed by a node id (keys, distance, parent), found through an
// open-addressing table of ids; the heap is a binary heap of (f, tick, id) with the Python
// kernel's tie-break (f, then insertion order), so both kernels settle nodes in the same order.
// Letters, automaton successors, acceptance and the per-state cycle bound come from Python
// callbacks, each called once per distinct argument and cached here.
//
// Entry point: search(spec: dict) -> tuple | None (see _fast._search_compiled for the fields).

#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <vector>

namespace {

struct PyFail {};  // a Python exception is set: unwind to the entry point

constexpr uint32_t NONE = 0xFFFFFFFFu;
constexpr uint32_t START = 0xFFFFFFFEu;  // parent of the first nodes of a cycle search
constexpr double INF = std::numeric_limits<double>::infinity();
constexpr int KMAX = 80;  // words of a node key (the Python side checks the width)

inline uint64_t mix(uint64_t h) {
  h ^= h >> 33;
  h *= 0xff51afd7ed558ccdULL;
  h ^= h >> 33;
  h *= 0xc4ceb9fe1a85ec53ULL;
  h ^= h >> 33;
  return h;
}

inline uint64_t hash_words(const uint64_t* k, int W) {
  uint64_t h = 0x9E3779B97F4A7C15ULL;
  for (int j = 0; j < W; ++j) h = mix(h ^ k[j]) + 0x9E3779B97F4A7C15ULL * (j + 1);
  return h;
}

// Open-addressing set of fixed-width keys; ids are dense, in insertion order.
class Table {
 public:
  explicit Table(int W = 1) : W_(W) { slots_.assign(16, 0); }
  void reset(int W) {
    W_ = W;
    clear();
  }
  void clear() {
    keys_.clear();
    n_ = 0;
    if (slots_.size() > (1u << 20) && used_ < slots_.size() / 16) slots_.assign(1u << 20, 0);
    else std::fill(slots_.begin(), slots_.end(), 0);
    used_ = 0;
  }
  size_t size() const { return n_; }
  int width() const { return W_; }
  const uint64_t* key(uint32_t id) const { return keys_.data() + (size_t)id * W_; }
  // id of k, or NONE (then *slot is where it would go)
  uint32_t find(const uint64_t* k, size_t* slot) const {
    size_t mask = slots_.size() - 1;
    size_t i = hash_words(k, W_) & mask;
    while (true) {
      uint32_t s = slots_[i];
      if (s == 0) {
        *slot = i;
        return NONE;
      }
      if (std::memcmp(key(s - 1), k, sizeof(uint64_t) * W_) == 0) return s - 1;
      i = (i + 1) & mask;
    }
  }
  uint32_t insert(const uint64_t* k, size_t slot) {
    if ((n_ + 1) * 2 > slots_.size()) {
      grow();
      find(k, &slot);
    }
    keys_.insert(keys_.end(), k, k + W_);
    slots_[slot] = (uint32_t)(n_ + 1);
    ++used_;
    return (uint32_t)n_++;
  }
  uint32_t intern(const uint64_t* k) {
    size_t slot = 0;
    uint32_t id = find(k, &slot);
    return id != NONE ? id : insert(k, slot);
  }

 private:
  void grow() {
    std::vector<uint32_t> old;
    old.swap(slots_);
    slots_.assign(old.size() * 2, 0);
    size_t mask = slots_.size() - 1;
    for (uint32_t s : old) {
      if (!s) continue;
      size_t i = hash_words(key(s - 1), W_) & mask;
      while (slots_[i]) i = (i + 1) & mask;
      slots_[i] = s;
    }
  }
  int W_;
  size_t n_ = 0, used_ = 0;
  std::vector<uint64_t> keys_;
  std::vector<uint32_t> slots_;
};

// A binary heap of (f, tick, id), popped in the order of f, then of insertion (the Python
// kernel's tie-break).  A node's latest entry is its current one (each push lowers its
// distance): callers keep the tick of the latest push per node and skip older entries.
struct Entry {
  double f;
  uint32_t tick;
  uint32_t id;
};
struct Later {
  bool operator()(const Entry& a, const Entry& b) const {
    return a.f > b.f || (a.f == b.f && a.tick > b.tick);
  }
};
class Heap {
 public:
  bool empty() const { return v_.empty(); }
  void clear() {
    v_.clear();
    tick_ = 0;
  }
  // push (f, id); last[id] becomes the entry's tick
  void push(double f, uint32_t id, std::vector<uint32_t>& last) {
    if (tick_ == 0xFFFFFFFFu) renumber(last);
    last[id] = tick_;
    v_.push_back({f, tick_++, id});
    std::push_heap(v_.begin(), v_.end(), Later());
  }
  Entry pop() {
    std::pop_heap(v_.begin(), v_.end(), Later());
    Entry e = v_.back();
    v_.pop_back();
    return e;
  }

 private:
  // ticks ran out: number the entries again in the same order (last ticks follow)
  void renumber(std::vector<uint32_t>& last) {
    std::sort(v_.begin(), v_.end(), [](const Entry& a, const Entry& b) {
      return a.f < b.f || (a.f == b.f && a.tick < b.tick);
    });
    for (uint32_t k = 0; k < v_.size(); ++k) {
      if (last[v_[k].id] == v_[k].tick) last[v_[k].id] = k;
      v_[k].tick = k;
    }
    tick_ = (uint32_t)v_.size();  // a sorted array is a heap for Later
    std::make_heap(v_.begin(), v_.end(), Later());
  }
  std::vector<Entry> v_;
  uint32_t tick_ = 0;
};

// Python helpers -----------------------------------------------------------------------------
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

// The model ----------------------------------------------------------------------------------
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

// Cycle searches -----------------------------------------------------------------------------
struct CycleSearch {
  Kernel& K;
  int W;
  Table nodes;
  std::vector<double> dist;
  std::vector<uint32_t> parent, last;
  Heap heap;
  std::vector<Table> rels;  // per agent: interned relations (rows per start copy)
  std::vector<Table> rpost_tab;
  std::vector<std::vector<uint32_t>> rpost_val;
  std::vector<std::vector<int>> starts;
  std::vector<uint64_t> out;
  std::vector<double> wts;

  explicit CycleSearch(Kernel& k)
      : K(k), W(2 + (k.type_a ? (k.M + 1) / 2 : 0)), nodes(W), rels(k.M), rpost_tab(k.M),
        rpost_val(k.M), starts(k.M) {}

  bool tables = false;
  std::vector<double> tD, tU;  // per-target bound tables (Kernel::cycle_tables)

  double h(const uint64_t* v, const int* target) const {
    long long code = (long long)v[1];
    double out = 0.0;
    if (!tables) {
      for (int i = 0; i < K.M; ++i)
        out += K.dist[((size_t)i * K.p + K.region(code, i)) * K.p + target[i]];
      return out;
    }
    int lvl = level_of(v);
    size_t s = (size_t)state_of(v), n = (size_t)K.n_states, p = (size_t)K.p;
    for (int i = 0; i < K.M; ++i) {
      size_t at = ((size_t)i * n + s) * p + K.region(code, i);
      out += i < lvl ? tU[at] : tD[at];
    }
    return out;
  }

  uint32_t rpost(int i, uint32_t rel, int r2) {
    uint64_t key = (uint64_t)rel * (uint64_t)K.p + (uint64_t)r2;
    size_t slot = 0;
    uint32_t id = rpost_tab[i].find(&key, &slot);
    if (id != NONE) return rpost_val[i][id];
    const Table& t = rels[i];
    int n = t.width();
    uint64_t rows[64];
    const uint64_t* src = t.key(rel);
    bool any = false;
    for (int k = 0; k < n; ++k) {
      rows[k] = src[k] ? K.post(i, src[k], r2) : 0;
      any = any || rows[k];
    }
    uint32_t res = any ? rels[i].intern(rows) : NONE;
    rpost_tab[i].insert(&key, slot);
    rpost_val[i].push_back(res);
    return res;
  }

  bool closes(const uint64_t* u, const uint64_t* a) const {
    if (level_of(u) != 0 || u[0] != a[0] || u[1] != a[1]) return false;
    if (!K.type_a) return true;
    for (int i = 0; i < K.M; ++i) {
      const uint64_t* rows = rels[i].key(get_rel(u, i));
      bool back = false;
      for (size_t k = 0; k < starts[i].size() && !back; ++k) back = (rows[k] >> starts[i][k]) & 1;
      if (!back) return false;
    }
    return true;
  }

  // Cheapest cycle from the accepting prefix node a (prefix-key layout) back to it with cost
  // below budget: fills cost, the cycle's level-0 codes and the copy it closes on.
  bool run(const uint64_t* a, double budget, double* cost, std::vector<long long>* codes,
           std::vector<int>* copy) {
    nodes.clear();
    dist.clear();
    parent.clear();
    last.clear();
    heap.clear();
    uint64_t start[KMAX];
    std::memset(start, 0, sizeof(start));
    start[0] = a[0];
    start[1] = a[1];
    if (K.type_a) {
      for (int i = 0; i < K.M; ++i) {
        starts[i].clear();
        uint64_t m = get_mask(K, a, i);
        uint64_t rows[64];
        int n = 0;
        while (m) {
          int c = __builtin_ctzll(m);
          starts[i].push_back(c);
          rows[n++] = 1ULL << c;
          m &= m - 1;
        }
        rels[i].reset(n);
        rpost_tab[i].reset(1);
        rpost_val[i].clear();
        set_rel(start, i, rels[i].intern(rows));
      }
    }
    int target[64];
    long long tcode = (long long)a[1];
    for (int i = 0; i < K.M; ++i) target[i] = K.region(tcode, i);
    tables = K.cycle_tables(state_of(a), tcode, tD, tU);
    auto move_copy = [this](int i, const uint64_t* u, int r2, uint64_t* buf) {
      uint32_t y = rpost(i, get_rel(u, i), r2);
      if (y == NONE) return false;
      set_rel(buf, i, y);
      return true;
    };
    successors(K, start, W, move_copy, out, wts);
    {
      std::vector<uint64_t> first(out);
      std::vector<double> fw(wts);
      for (size_t e = 0; e < fw.size(); ++e) {
        const uint64_t* v = &first[e * W];
        double w = fw[e];
        double f = w + h(v, target);
        size_t slot = 0;
        uint32_t id = nodes.find(v, &slot);
        if (f < budget && w < (id == NONE ? INF : dist[id])) {
          if (id == NONE) {
            id = nodes.insert(v, slot);
            dist.push_back(w);
            parent.push_back(START);
            last.push_back(0);
          } else {
            dist[id] = w;
            parent[id] = START;
          }
          heap.push(f, id, last);
        }
      }
    }
    while (!heap.empty()) {
      Entry e = heap.pop();
      K.check_guard("suffix search", nodes.size());
      if (e.f >= budget) return false;
      if (e.tick != last[e.id]) continue;  // stale: the node was pushed again, cheaper
      const double g = dist[e.id];
      const uint64_t* u = nodes.key(e.id);
      if (closes(u, start)) {
        std::vector<uint32_t> chain{e.id};
        uint32_t v = parent[e.id];
        while (v != START && std::memcmp(nodes.key(v), start, sizeof(uint64_t) * W) != 0) {
          chain.push_back(v);
          v = parent[v];
        }
        // chain: u ... (back to after start); the cycle's level-0 nodes are start + chain[1:]
        codes->clear();
        codes->push_back(tcode);
        for (size_t j = chain.size(); j-- > 1;)
          if (level_of(nodes.key(chain[j])) == 0) codes->push_back((long long)nodes.key(chain[j])[1]);
        copy->clear();
        if (K.type_a) {
          for (int i = 0; i < K.M; ++i) {
            const uint64_t* rows = rels[i].key(get_rel(u, i));
            for (size_t k = 0; k < starts[i].size(); ++k)
              if ((rows[k] >> starts[i][k]) & 1) {
                copy->push_back(starts[i][k]);
                break;
              }
          }
        }
        *cost = g;
        return true;
      }
      uint64_t ukey[KMAX];
      std::memcpy(ukey, u, sizeof(uint64_t) * W);  // the table may move while inserting
      successors(K, ukey, W, move_copy, out, wts);
      for (size_t j = 0; j < wts.size(); ++j) {
        const uint64_t* v = &out[j * W];
        double nd = g + wts[j];
        size_t slot = 0;
        uint32_t id = nodes.find(v, &slot);
        if (nd < (id == NONE ? INF : dist[id])) {
          double f2 = nd + h(v, target);
          if (f2 < budget) {
            if (id == NONE) {
              id = nodes.insert(v, slot);
              dist.push_back(nd);
              parent.push_back(e.id);
              last.push_back(0);
            } else {
              dist[id] = nd;
              parent[id] = e.id;
            }
            heap.push(f2, id, last);
          }
        }
      }
    }
    return false;
  }
};

// The prefix search (_fast._solve's loop) ------------------------------------------------------
PyObject* solve(Kernel& K, PyObject* init) {
  const int W = 2 + (K.type_a ? K.mask_words : 0);
  Table nodes(W);
  std::vector<double> dist;
  std::vector<uint32_t> parent, last;
  std::vector<uint8_t> done;
  Table dom(2);  // (head, code) -> first settled node of that key
  std::vector<uint32_t> dom_first, dom_next;
  Heap heap;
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
      for (int i = 0; i < K.M; ++i) set_mask(K, key, i, masks[i]);
    }
    size_t slot = 0;
    uint32_t id = nodes.find(key, &slot);
    if (id == NONE) {
      id = nodes.insert(key, slot);
      dist.push_back(0.0);
      parent.push_back(NONE);
      last.push_back(0);
      done.push_back(0);
      dom_next.push_back(NONE);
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
    std::memcpy(u, nodes.key(e.id), sizeof(uint64_t) * W);
    if (K.type_a) {
      size_t slot = 0;
      uint32_t d = dom.find(u, &slot);
      bool dominated = false;
      if (d == NONE) {
        dom.insert(u, slot);
        dom_first.push_back(e.id);
      } else {
        for (uint32_t o = dom_first[d]; o != NONE && !dominated; o = dom_next[o]) {
          const uint64_t* ok = nodes.key(o);
          dominated = true;
          for (int w = 2; w < W && dominated; ++w) dominated = (u[w] & ~ok[w]) == 0;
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
    successors(K, u, W, copy_fn, out, wts);
    for (size_t j = 0; j < wts.size(); ++j) {
      const uint64_t* v = &out[j * W];
      double nd = g + wts[j];
      size_t slot = 0;
      uint32_t id = nodes.find(v, &slot);
      if (nd < (id == NONE ? INF : dist[id])) {
        double hv = K.to_accepting(level_of(v), state_of(v), (long long)v[1]);
        if (hv == INF) continue;
        if (id == NONE) {
          id = nodes.insert(v, slot);
          dist.push_back(nd);
          parent.push_back(e.id);
          last.push_back(0);
          done.push_back(0);
          dom_next.push_back(NONE);
        } else {
          dist[id] = nd;
          parent[id] = e.id;
        }
        heap.push(nd + hv, id, last);
      }
    }
  }
  if (best_a != NONE) best_g = dist[best_a];
  long long states = 0;
  for (size_t id = 0; id < nodes.size(); ++id) states += level_of(nodes.key((uint32_t)id)) == 0;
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
    for (uint32_t v = best_a; v != NONE; v = parent[v])
      if (level_of(nodes.key(v)) == 0) chain.push_back(v);
    std::reverse(chain.begin(), chain.end());
    Py_DECREF(pre);
    pre = PyList_New((Py_ssize_t)chain.size());
    if (!pre) throw PyFail();
    for (size_t j = 0; j < chain.size(); ++j) {
      const uint64_t* k = nodes.key(chain[j]);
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
  return Py_BuildValue("(ddNdNNnLKLL)", best, best_g, pre, best_cost, cyc_codes, cp,
                       (Py_ssize_t)nodes.size(), states, (unsigned long long)K.edges, searches,
                       accepting_seen);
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
  PyObject* b = item(spec, "bound");  // (product, radix, nst, [(V, U), ...])
  K.bound.product = PyObject_IsTrue(PyTuple_GetItem(b, 0)) == 1;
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
  }
  K.letter_cb = item(spec, "letter");
  K.delta_cb = item(spec, "delta");
  K.accepting_cb = item(spec, "accepting");
  K.cycle_lower_cb = item(spec, "cycle_lower");
  K.cycle_tables_cb = item(spec, "cycle_tables");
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
     "cycle_searches, accepting_seen): the fast planner's search (see secmarl._fast)."},
    {nullptr, nullptr, 0, nullptr}};

PyModuleDef module = {PyModuleDef_HEAD_INIT, "_kernel",
                      "Compiled search kernel of secmarl's fast planner.", -1, methods};

}  // namespace

// Bump with every change of search()'s spec or result (secmarl/_compiled.py checks it).
constexpr int ABI = 2;

PyMODINIT_FUNC PyInit__kernel(void) {
  PyObject* m = PyModule_Create(&module);
  if (m && PyModule_AddIntConstant(m, "ABI", ABI) < 0) {
    Py_DECREF(m);
    return nullptr;
  }
  return m;
}
