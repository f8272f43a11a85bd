// Part of the compiled search kernel (secmarl/plan/_kernel.cpp, one translation unit).
#pragma once

#include <Python.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <vector>

#include "model.hpp"

namespace {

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

}  // namespace
