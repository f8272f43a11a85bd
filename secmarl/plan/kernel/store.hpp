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

}  // namespace
