// Part of the compiled search kernel (secmarl/plan/_kernel.cpp, one translation unit).
//
// The node store (issue 25): keys of a fixed number of bytes in one arena of blocks (no
// per-node allocation, no copy when it grows), found through an open-addressing table whose
// slots hold the node id beside a 32-bit fingerprint of the key's hash, so a probe compares
// key bytes only when the fingerprints agree; per-node values (distance, parent, ...) live in
// parallel block arrays indexed by the node id.
#pragma once

#include <Python.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <memory>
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

// An array of elements of `width` T each, in blocks: 2^4, 2^5, ..., 2^15 elements, then blocks
// of 2^16; growing never moves an element (pointers stay valid) and wastes at most one block.
template <class T>
class Blocks {
 public:
  explicit Blocks(size_t width = 1) : w_(width) {}
  void reset(size_t width) {
    w_ = width;
    blocks_.clear();
    n_ = 0;
  }
  size_t size() const { return n_; }
  void clear() { n_ = 0; }  // keeps the blocks for reuse
  void release() {  // empty, its memory returned
    blocks_.clear();
    blocks_.shrink_to_fit();
    n_ = 0;
  }
  T* at(size_t i) {
    size_t b, off;
    locate(i, &b, &off);
    return blocks_[b].get() + off * w_;
  }
  const T* at(size_t i) const {
    size_t b, off;
    locate(i, &b, &off);
    return blocks_[b].get() + off * w_;
  }
  T& operator[](size_t i) { return *at(i); }
  const T& operator[](size_t i) const { return *at(i); }
  T* push() {  // a new element (uninitialized); its pointer
    size_t b, off;
    locate(n_, &b, &off);
    if (b == blocks_.size()) blocks_.emplace_back(new T[block_len(b) * w_]);
    ++n_;
    return blocks_[b].get() + off * w_;
  }
  void push_back(const T& v) { *push() = v; }
  size_t bytes() const {
    size_t out = 0;
    for (size_t b = 0; b < blocks_.size(); ++b) out += block_len(b) * w_ * sizeof(T);
    return out;
  }

 private:
  static constexpr int L0 = 4, LMAX = 16;
  static size_t block_len(size_t b) {
    return (size_t)1 << (b < (size_t)(LMAX - L0) ? L0 + b : LMAX);
  }
  static void locate(size_t i, size_t* b, size_t* off) {
    size_t j = i + ((size_t)1 << L0);
    if (j < ((size_t)1 << LMAX)) {
      int top = 63 - __builtin_clzll((unsigned long long)j);
      *b = (size_t)(top - L0);
      *off = j - ((size_t)1 << top);
    } else {
      *b = (size_t)(LMAX - L0 - 1) + (j >> LMAX);
      *off = j & (((size_t)1 << LMAX) - 1);
    }
  }
  size_t w_;
  size_t n_ = 0;
  std::vector<std::unique_ptr<T[]>> blocks_;
};

// Open-addressing set of keys of `bytes` bytes; ids are dense, in insertion order.  Callers pass
// a key as words (`words()` of them, zero past `bytes`); a slot is fingerprint << 32 | (id + 1)
// (0: empty), the fingerprint the high half of the key's 64-bit hash, the home slot its top
// log2(slots) bits (linear probing); 3/8 to 3/4 of the slots are used (8 B x 4/3 .. 8/3 per
// key).
class Table {
 public:
  explicit Table(int W = 1) { reset_bytes(8 * W); }
  void reset(int W) { reset_bytes(8 * W); }
  void reset_bytes(int bytes) {
    B_ = bytes;
    W_ = (bytes + 7) / 8;
    keys_.reset((size_t)B_);
    std::vector<uint64_t>(16, 0).swap(slots_);
    shift_ = 28;
    n_ = 0;
  }
  // empty, with slots for as many keys as it held (zeroing them costs what filling did)
  void clear() {
    size_t n = 16;
    while (n * 3 < n_ * 4) n *= 2;
    keys_.clear();
    n_ = 0;
    if (n < slots_.size()) {
      std::vector<uint64_t>().swap(slots_);
      slots_.assign(n, 0);
      shift_ = 32 - __builtin_ctzll((unsigned long long)n);
    } else {
      std::fill(slots_.begin(), slots_.end(), 0);
    }
  }
  void release() {  // empty, its memory returned
    keys_.release();
    std::vector<uint64_t>(16, 0).swap(slots_);
    shift_ = 28;
    n_ = 0;
  }
  size_t size() const { return n_; }
  int width() const { return W_; }  // words of a key as callers pass it
  int key_bytes() const { return B_; }
  // the stored key (key_bytes() bytes; when they are a multiple of 8, aligned words)
  const uint8_t* raw(uint32_t id) const { return keys_.at(id); }
  const uint64_t* key(uint32_t id) const { return reinterpret_cast<const uint64_t*>(keys_.at(id)); }
  void key_words(uint32_t id, uint64_t* out) const {  // as words, zero past key_bytes()
    out[W_ - 1] = 0;
    std::memcpy(out, keys_.at(id), (size_t)B_);
  }
  uint64_t hash(const uint64_t* k) const { return hash_words(k, W_); }
  // fetch the home slot of a key of hash h into the cache ahead of find_h
  void prefetch(uint64_t h) const { __builtin_prefetch(&slots_[(size_t)((h >> 32) >> shift_)]); }
  // id of k, or NONE (then *slot is where it would go)
  uint32_t find(const uint64_t* k, size_t* slot) const { return find_h(k, hash(k), slot); }
  uint32_t find_h(const uint64_t* k, uint64_t h, size_t* slot) const {
    uint64_t fp = h >> 32;
    size_t mask = slots_.size() - 1;
    size_t i = (size_t)(fp >> shift_);
    while (true) {
      uint64_t s = slots_[i];
      if (s == 0) {
        *slot = i;
        return NONE;
      }
      if ((s >> 32) == fp) {
        uint32_t id = (uint32_t)s - 1;
        if (std::memcmp(keys_.at(id), k, (size_t)B_) == 0) return id;
      }
      i = (i + 1) & mask;
    }
  }
  // insert k (not present) at the slot find returned
  uint32_t insert(const uint64_t* k, size_t slot) { return insert_h(k, hash(k), slot); }
  uint32_t insert_h(const uint64_t* k, uint64_t h, size_t slot) {
    if ((n_ + 1) * 4 > slots_.size() * 3) {
      grow();
      find_h(k, h, &slot);
    }
    std::memcpy(keys_.push(), k, (size_t)B_);
    slots_[slot] = ((h >> 32) << 32) | (uint64_t)(n_ + 1);
    return (uint32_t)n_++;
  }
  uint32_t intern(const uint64_t* k) {
    size_t slot = 0;
    uint32_t id = find(k, &slot);
    return id != NONE ? id : insert(k, slot);
  }
  size_t bytes() const { return keys_.bytes() + slots_.capacity() * sizeof(uint64_t); }

 private:
  // twice the slots; the home slots are the fingerprints' top bits, so the entries move in
  // order, from the fingerprints alone (no key is read again)
  void grow() { resize(slots_.size() * 2); }
  void resize(size_t n) {
    std::vector<uint64_t> old;
    old.swap(slots_);
    slots_.assign(n, 0);
    shift_ = 32 - __builtin_ctzll((unsigned long long)n);
    size_t mask = n - 1;
    for (uint64_t s : old) {
      if (!s) continue;
      size_t i = (size_t)((s >> 32) >> shift_);
      while (slots_[i]) i = (i + 1) & mask;
      slots_[i] = s;
    }
  }
  int B_ = 8, W_ = 1, shift_ = 28;
  size_t n_ = 0;
  Blocks<uint8_t> keys_;
  std::vector<uint64_t> slots_;
};

// A binary heap of (f, tick, id), popped in the order of f, then of insertion (the Python
// kernel's tie-break; ticks are distinct, so the order is total).  A node's latest entry is its current one (each push lowers its distance):
// callers keep the tick of the latest push per node and skip older entries.
struct Entry {
  double f;
  uint32_t tick;
  uint32_t id;
};
inline bool before(const Entry& a, const Entry& b) {
  return a.f < b.f || (a.f == b.f && a.tick < b.tick);
}
class Heap {
  static bool later(const Entry& a, const Entry& b) { return before(b, a); }

 public:
  bool empty() const { return v_.empty(); }
  void clear() {
    v_.clear();
    tick_ = 0;
  }
  void release() {
    std::vector<Entry>().swap(v_);
    tick_ = 0;
  }
  // push (f, id); last[id] becomes the entry's tick
  template <class Last>
  void push(double f, uint32_t id, Last& last) {
    if (tick_ == 0xFFFFFFFFu) renumber(last);
    last[id] = tick_;
    v_.push_back({f, tick_++, id});
    std::push_heap(v_.begin(), v_.end(), later);
  }
  Entry pop() {
    std::pop_heap(v_.begin(), v_.end(), later);
    Entry e = v_.back();
    v_.pop_back();
    return e;
  }
  size_t bytes() const { return v_.capacity() * sizeof(Entry); }

 private:
  // ticks ran out: number the entries again in the same order (last ticks follow)
  template <class Last>
  void renumber(Last& last) {
    std::sort(v_.begin(), v_.end(), before);
    for (uint32_t k = 0; k < v_.size(); ++k) {
      if (last[v_[k].id] == v_[k].tick) last[v_[k].id] = k;
      v_[k].tick = k;
    }
    tick_ = (uint32_t)v_.size();  // a sorted array is a heap for later
  }
  std::vector<Entry> v_;
  uint32_t tick_ = 0;
};

}  // namespace
