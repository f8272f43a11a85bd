// Part of the compiled search kernel (secmarl/plan/_kernel.cpp, one translation unit).
#pragma once

#include <Python.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <vector>

#include "codec.hpp"
#include "model.hpp"

namespace {

// A cycle search's nodes are stored packed like the prefix search's (codec.hpp): level,
// automaton state, code, then per agent its copy relation's id in rb bits.  rb starts at 8 (the
// spec's relation_id_bits) and
// a search whose relations outgrow it runs again with 16, then 32 (the same search: only the
// edge counter is rolled back), and later searches keep the wider ids.
struct CycleSearch {
  Kernel& K;
  int W;
  int lbits = 0, sbits = 0, cbits = 0, rb = 8;
  bool overflow = false;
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
  std::vector<uint8_t> regs;

  explicit CycleSearch(Kernel& k)
      : K(k), W(2 + (k.type_a ? (k.M + 1) / 2 : 0)), rels(k.M), rpost_tab(k.M), rpost_val(k.M),
        starts(k.M) {
    Codec c;
    c.init(k);
    rb = k.first_relation_bits;
    lbits = c.lbits;
    sbits = c.sbits;
    cbits = c.cbits;
    nodes.reset_bytes(key_bytes());
  }

  // a search that stored more nodes than this gives its memory back (the next large search
  // would reuse it, but the prefix search grows meanwhile: the peak is their sum)
  static constexpr size_t RELEASE = (size_t)1 << 16;
  size_t peak_bytes = 0;
  void release() {
    peak_bytes = std::max(peak_bytes, bytes());
    nodes.release();
    heap.release();
    std::vector<double>().swap(dist);
    std::vector<uint32_t>().swap(parent);
    std::vector<uint32_t>().swap(last);
  }

  int key_bytes() const {
    return std::max(1, (lbits + sbits + cbits + (K.type_a ? K.M * rb : 0) + 7) / 8);
  }
  void pack(const uint64_t* wide, uint64_t* out) const {
    for (int w = 0; w < nodes.width(); ++w) out[w] = 0;
    int pos = 0;
    put_bits(out, pos, (uint64_t)level_of(wide), lbits);
    put_bits(out, pos, state_of(wide), sbits);
    put_bits(out, pos, wide[1], cbits);
    if (K.type_a)
      for (int i = 0; i < K.M; ++i) put_bits(out, pos, get_rel(wide, i), rb);
  }
  void unpack(uint32_t id, uint64_t* wide) const {
    uint64_t packed[KMAX];
    nodes.key_words(id, packed);
    int pos = 0;
    uint64_t lvl = get_bits(packed, pos, lbits);
    uint64_t s = get_bits(packed, pos, sbits);
    std::memset(wide, 0, sizeof(uint64_t) * W);
    wide[0] = head((int)lvl, s);
    wide[1] = get_bits(packed, pos, cbits);
    if (K.type_a)
      for (int i = 0; i < K.M; ++i) set_rel(wide, i, (uint32_t)get_bits(packed, pos, rb));
  }

  size_t max_bytes() const { return std::max(peak_bytes, bytes()); }  // at any time
  size_t bytes() const {
    size_t out = nodes.bytes() + heap.bytes() + (out_cap() + dist.capacity()) * 8 +
                 (parent.capacity() + last.capacity()) * 4;
    for (int i = 0; i < K.M; ++i) out += rels[i].bytes() + rpost_tab[i].bytes() + rpost_val[i].capacity() * 4;
    return out;
  }
  size_t out_cap() const { return out.capacity() + wts.capacity(); }

  bool tables = false;
  std::vector<const double*> tD, tU;  // per agent: bound tables back to the target
  bool layered = false;               // per-agent automata: layered tables per class
  std::vector<const double*> tL;      // [agent * n_parts + class]: D then U rows
  std::vector<const double*> tS;      // per agent: synchronous E then U rows (or none)

  // the bound at node v of a per-agent product automaton (kernel_python._cycle): per agent
  // the largest class value in the layer ProductAutomaton.cycle_layers names, summed
  double h_layered(const uint64_t* v, const int* rs) const {
    const int n = K.bound.n_parts;
    const int lvl = level_of(v);
    const uint64_t s = state_of(v);
    long long k = (long long)(s % (uint64_t)(n + 1));
    uint64_t rest = s / (uint64_t)(n + 1);
    long long comps[64];
    int layer[64];
    for (int j = 0; j < n; ++j) {
      comps[j] = (long long)((rest / K.bound.radix[j]) % K.bound.nst[j]);
      layer[j] = k == n ? (lvl == 0 ? 1 : 0) : (j < k ? 1 : 0);
    }
    double out = 0.0;
    for (int i = 0; i < K.M; ++i) {
      double best = 0.0;
      for (int j = 0; j < n; ++j) {
        size_t per = (size_t)K.bound.nst[j] * (size_t)K.p;  // one layer
        const double* t = tL[(size_t)i * n + j] + (i < lvl ? 2 * per : 0);
        double x = t[(size_t)layer[j] * per + (size_t)comps[j] * K.p + rs[i]];
        if (x > best) best = x;
      }
      out += best;
    }
    if (tS.empty()) return out;
    double least = INF;
    for (int c = 0; c <= K.cyc_h; ++c) {
      double sum = 0.0;
      for (int i = 0; i < K.M; ++i) {
        int j = K.cyc_class[i];
        size_t per = 2 * (size_t)K.bound.nst[j] * (size_t)K.p;  // one step
        const double* t = tS[i] + (i < lvl ? (size_t)(K.cyc_h + 1) * per : 0);
        sum += t[(size_t)c * per + ((size_t)layer[j] * K.bound.nst[j] + comps[j]) * K.p + rs[i]];
      }
      if (sum < least) least = sum;
    }
    return out >= least ? out : least;
  }

  // the bound at node v, whose code has the regions rs
  double h(const uint64_t* v, const int* rs, const int* target) const {
    double out = 0.0;
    if (layered) return h_layered(v, rs);
    if (!tables) {
      for (int i = 0; i < K.M; ++i)
        out += K.dist[((size_t)i * K.p + rs[i]) * K.p + target[i]];
      return out;
    }
    int lvl = level_of(v);
    size_t at = (size_t)state_of(v) * (size_t)K.p;
    for (int i = 0; i < K.M; ++i) out += (i < lvl ? tU[i] : tD[i])[at + rs[i]];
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
    const uint64_t edges0 = K.edges;
    while (true) {
      overflow = false;
      bool found = attempt(a, budget, cost, codes, copy);
      if (nodes.size() > RELEASE) release();
      if (!overflow) return found;
      K.edges = edges0;
      rb *= 2;
      nodes.reset_bytes(key_bytes());
    }
  }

  bool attempt(const uint64_t* a, double budget, double* cost, std::vector<long long>* codes,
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
    tD.resize(K.M);
    tU.resize(K.M);
    tables = true;
    for (int i = 0; i < K.M && tables; ++i)
      tables = K.cycle_table(i, state_of(a), target[i], &tD[i], &tU[i]);
    layered = false;
    if (!tables && K.bound.product && K.layered_cb != nullptr) {
      const int n = K.bound.n_parts;
      uint64_t rest = state_of(a) / (uint64_t)(n + 1);
      tL.resize((size_t)K.M * n);
      layered = true;
      for (int i = 0; i < K.M; ++i)
        for (int j = 0; j < n; ++j) {
          long long sj = (long long)((rest / K.bound.radix[j]) % K.bound.nst[j]);
          K.layered_table(j, i, sj, target[i], &tL[(size_t)i * n + j]);
        }
      tS.clear();
      if (K.cyc_sync_cb != nullptr)
        for (int i = 0; i < K.M; ++i) {
          int j = K.cyc_class[i];
          long long sj = (long long)((rest / K.bound.radix[j]) % K.bound.nst[j]);
          tS.push_back(K.sync_table(i, sj, target[i]));
        }
    }
    const uint32_t id_limit = rb >= 32 ? NONE : (1u << rb);
    auto move_copy = [this, id_limit](int i, const uint64_t* u, int r2, uint64_t* buf) {
      uint32_t y = rpost(i, get_rel(u, i), r2);
      if (y == NONE) return false;
      if (y >= id_limit) overflow = true;
      set_rel(buf, i, y);
      return true;
    };
    int rs[64];
    for (int i = 0; i < K.M; ++i) rs[i] = target[i];
    successors(K, start, W, rs, move_copy, out, wts, regs);
    if (overflow) return false;
    uint64_t packed[KMAX];
    {
      std::vector<uint64_t> first(out);
      std::vector<double> fw(wts);
      for (size_t e = 0; e < fw.size(); ++e) {
        const uint64_t* v = &first[e * W];
        double w = fw[e];
        rs[level_of(start)] = regs[e];
        double f = w + h(v, rs, target);
        rs[level_of(start)] = target[level_of(start)];
        pack(v, packed);
        size_t slot = 0;
        uint32_t id = nodes.find(packed, &slot);
        if (f < budget && w < (id == NONE ? INF : dist[id])) {
          if (id == NONE) {
            id = nodes.insert(packed, slot);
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
      uint64_t u[KMAX], wv[KMAX];
      unpack(e.id, u);
      if (closes(u, start)) {
        std::vector<uint32_t> chain{e.id};
        uint32_t v = parent[e.id];
        while (v != START) {
          unpack(v, wv);
          if (std::memcmp(wv, start, sizeof(uint64_t) * W) == 0) break;
          chain.push_back(v);
          v = parent[v];
        }
        // chain: u ... (back to after start); the cycle's level-0 nodes are start + chain[1:]
        codes->clear();
        codes->push_back(tcode);
        for (size_t j = chain.size(); j-- > 1;) {
          unpack(chain[j], wv);
          if (level_of(wv) == 0) codes->push_back((long long)wv[1]);
        }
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
      for (int i = 0; i < K.M; ++i) rs[i] = K.region((long long)u[1], i);
      successors(K, u, W, rs, move_copy, out, wts, regs);
      if (overflow) return false;
      const int mover = level_of(u);
      for (size_t j = 0; j < wts.size(); ++j) {
        const uint64_t* v = &out[j * W];
        double nd = g + wts[j];
        pack(v, packed);
        size_t slot = 0;
        uint32_t id = nodes.find(packed, &slot);
        if (nd < (id == NONE ? INF : dist[id])) {
          rs[mover] = regs[j];
          double f2 = nd + h(v, rs, target);
          if (f2 < budget) {
            if (id == NONE) {
              id = nodes.insert(packed, slot);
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

}  // namespace
