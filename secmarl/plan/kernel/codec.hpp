// Part of the compiled search kernel (secmarl/plan/_kernel.cpp, one translation unit).
//
// The prefix search's packed node keys (issue 25).  The search works on wide keys (model.hpp:
// head word, code word, copy masks 64 / p to a word); the node store holds them packed, bit by
// bit: the level (bits of M - 1), the automaton state (bits of n_states - 1), the code (bits of
// p^M - 1), then per agent its copy mask as a sub-mask of the copies its region admits
// (allowed[i][r], the copies every mask of agent i in region r lies in: pext / pdep against
// it), in max_r |allowed[i][r]| bits.  Packed keys of one (level, state, code) compare
// bitwise like the wide ones (the same allowed masks), so the dominance test reads them as
// they are.
#pragma once

#include <Python.h>

#include <cstdint>
#include <cstring>
#include <vector>

#include "model.hpp"

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define SECMARL_X86 1
#endif

namespace {

inline int bits_for(uint64_t max_value) {  // bits to write 0 .. max_value
  return max_value == 0 ? 0 : 64 - __builtin_clzll(max_value);
}

inline void put_bits(uint64_t* w, int& pos, uint64_t v, int n) {
  if (n == 0) return;
  int i = pos >> 6, o = pos & 63;
  w[i] |= v << o;
  if (o + n > 64) w[i + 1] |= v >> (64 - o);
  pos += n;
}

inline uint64_t get_bits(const uint64_t* w, int& pos, int n) {
  if (n == 0) return 0;
  int i = pos >> 6, o = pos & 63;
  uint64_t v = w[i] >> o;
  if (o + n > 64) v |= w[i + 1] << (64 - o);
  pos += n;
  return n == 64 ? v : v & ((1ULL << n) - 1);
}

inline uint64_t pext_sw(uint64_t x, uint64_t m) {
  uint64_t out = 0;
  for (uint64_t bit = 1; m; m &= m - 1, bit <<= 1)
    if (x & m & (~m + 1)) out |= bit;
  return out;
}

inline uint64_t pdep_sw(uint64_t x, uint64_t m) {
  uint64_t out = 0;
  for (uint64_t bit = 1; m; m &= m - 1, bit <<= 1)
    if (x & bit) out |= m & (~m + 1);
  return out;
}

struct Codec;
void encode_sw(const Codec& C, const uint64_t* wide, const int* rs, uint64_t* out);
void decode_sw(const Codec& C, const uint64_t* packed, uint64_t* wide, int* rs);
#ifdef SECMARL_X86
void encode_hw(const Codec& C, const uint64_t* wide, const int* rs, uint64_t* out);
void decode_hw(const Codec& C, const uint64_t* packed, uint64_t* wide, int* rs);
#endif

struct Codec {
  const Kernel* K = nullptr;
  int lbits = 0, sbits = 0, cbits = 0, head_bits = 0, bits = 0, bytes = 8, words = 1;
  int head_words = 1, head_bytes = 8;
  std::vector<int> mbits;  // per agent
  bool hw = false;

  void init(const Kernel& k) {
    K = &k;
    lbits = bits_for((uint64_t)(k.M - 1));
    sbits = bits_for((uint64_t)(k.n_states > 0 ? k.n_states - 1 : 0));
    uint64_t top = 1;
    for (int i = 0; i < k.M; ++i) top *= (uint64_t)k.p;  // p^M < 2^63 (kernel_compiled)
    cbits = bits_for(top - 1);
    head_bits = lbits + sbits + cbits;
    bits = head_bits;
    mbits.assign(k.M, 0);
    if (k.type_a)
      for (int i = 0; i < k.M; ++i) {
        for (int r = 0; r < k.p; ++r)
          mbits[i] = std::max(mbits[i], __builtin_popcountll(k.allowed[(size_t)i * k.p + r]));
        bits += mbits[i];
      }
    bytes = std::max(1, (bits + 7) / 8);
    words = (bytes + 7) / 8;
    head_bytes = std::max(1, (head_bits + 7) / 8);
    head_words = (head_bytes + 7) / 8;
#ifdef SECMARL_X86
    __builtin_cpu_init();
    hw = __builtin_cpu_supports("bmi2");
#endif
  }
  // wide key (model.hpp layout) with the regions rs of its code -> packed (words() words, zero
  // past bytes)
  void encode(const uint64_t* wide, const int* rs, uint64_t* out) const {
#ifdef SECMARL_X86
    if (hw) return encode_hw(*this, wide, rs, out);
#endif
    encode_sw(*this, wide, rs, out);
  }
  // packed -> wide key and the regions of its code
  void decode(const uint64_t* packed, uint64_t* wide, int* rs) const {
#ifdef SECMARL_X86
    if (hw) return decode_hw(*this, packed, wide, rs);
#endif
    decode_sw(*this, packed, wide, rs);
  }
  // the (level, state, code) part of a packed key, for the dominance lists
  void head_of(const uint64_t* packed, uint64_t* out) const {
    for (int w = 0; w < head_words; ++w) out[w] = packed[w];
    int extra = head_words * 64 - head_bits;
    if (extra > 0) out[head_words - 1] &= ~0ULL >> extra;
  }
  static int level(const uint64_t* packed, int lbits) {
    return lbits == 0 ? 0 : (int)(packed[0] & ((1ULL << lbits) - 1));
  }
};

// The bodies, once with software pext / pdep and once with BMI2's (picked at load time).
#define SECMARL_CODEC_BODIES(SUFFIX, PEXT, PDEP)                                               \
  void encode_##SUFFIX(const Codec& C, const uint64_t* wide, const int* rs, uint64_t* out) {   \
    const Kernel& K = *C.K;                                                                    \
    for (int w = 0; w < C.words; ++w) out[w] = 0;                                              \
    int pos = 0;                                                                               \
    put_bits(out, pos, (uint64_t)level_of(wide), C.lbits);                                     \
    put_bits(out, pos, state_of(wide), C.sbits);                                               \
    put_bits(out, pos, wide[1], C.cbits);                                                      \
    if (!K.type_a) return;                                                                     \
    for (int i = 0; i < K.M; ++i) {                                                            \
      uint64_t allow = K.allowed[(size_t)i * K.p + rs[i]];                                     \
      put_bits(out, pos, PEXT(get_mask(K, wide, i), allow), C.mbits[i]);                       \
    }                                                                                          \
  }                                                                                            \
  void decode_##SUFFIX(const Codec& C, const uint64_t* packed, uint64_t* wide, int* rs) {      \
    const Kernel& K = *C.K;                                                                    \
    int pos = 0;                                                                               \
    uint64_t lvl = get_bits(packed, pos, C.lbits);                                             \
    uint64_t s = get_bits(packed, pos, C.sbits);                                               \
    wide[0] = head((int)lvl, s);                                                               \
    wide[1] = get_bits(packed, pos, C.cbits);                                                  \
    long long code = (long long)wide[1];                                                       \
    for (int i = 0; i < K.M; ++i) rs[i] = K.region(code, i);                                   \
    if (!K.type_a) return;                                                                     \
    for (int w = 0; w < K.mask_words; ++w) wide[2 + w] = 0;                                    \
    for (int i = 0; i < K.M; ++i) {                                                            \
      uint64_t allow = K.allowed[(size_t)i * K.p + rs[i]];                                     \
      set_mask(K, wide, i, PDEP(get_bits(packed, pos, C.mbits[i]), allow));                    \
    }                                                                                          \
  }

SECMARL_CODEC_BODIES(sw, pext_sw, pdep_sw)
#ifdef SECMARL_X86
#pragma GCC push_options
#pragma GCC target("bmi2")
SECMARL_CODEC_BODIES(hw, _pext_u64, _pdep_u64)
#pragma GCC pop_options
#endif
#undef SECMARL_CODEC_BODIES

}  // namespace
