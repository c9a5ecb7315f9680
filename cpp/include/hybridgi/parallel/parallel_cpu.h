// Host-only. CPU backend of the parallel primitives: OpenMP over a fixed
// thread count. Work is split into items whose results never depend on which
// thread ran them, so output is identical for any thread count.
#pragma once
#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <omp.h>

namespace hg::cpu {

// The thread count of the passes and builds that the calling thread starts (0: all cores). Per calling
// thread, not per process: Renderers in different threads (Sessions in Python threads, issue #20) each set
// theirs, and BDPT's path buffers, sized by paths_in_flight before the pass, must see the count its
// for_each_chunk then runs with.
inline int& thread_count_ref() { thread_local int n = 0; return n; }
inline int num_threads() { int n = thread_count_ref(); return n > 0 ? n : omp_get_max_threads(); }
inline void set_num_threads(int n) { thread_count_ref() = n; }

// What a launch returns; the CPU cannot fail, CUDA returns cudaError_t.
// kStatusBadArgument: a driver refused its arguments (an unknown type) before launching.
using status_t = bool;
constexpr status_t kStatusOk = true;
constexpr status_t kStatusBadArgument = false;

// fn(i) for i in [0, n). `grain` items per scheduling chunk.
template <class F>
status_t parallel_for(uint64_t n, F&& fn, int64_t grain = 1) {
    const int64_t nn = (int64_t)n;
    if (nn <= 0) return true;
    if (nn == 1 || num_threads() == 1) { for (int64_t i = 0; i < nn; ++i) fn((uint64_t)i); return true; }
#pragma omp parallel for schedule(dynamic, grain) num_threads(num_threads())
    for (int64_t i = 0; i < nn; ++i) fn((uint64_t)i);
    return true;
}

// Deterministic reduce: the range is cut into a fixed number of chunks that
// do not depend on the thread count; chunk results are combined in order.
template <class T, class Map, class Combine>
T parallel_reduce(uint64_t n, T identity, Map&& map_chunk, Combine&& combine, uint64_t chunks = 64) {
    if (n == 0) return identity;
    if (chunks > n) chunks = n;
    T parts[256];
    if (chunks > 256) chunks = 256;
    parallel_for(chunks, [&](uint64_t c) {
        uint64_t b = n * c / chunks, e = n * (c + 1) / chunks;
        parts[c] = map_chunk(b, e);
    });
    T acc = identity;
    for (uint64_t c = 0; c < chunks; ++c) acc = combine(acc, parts[c]);
    return acc;
}

// Exclusive prefix sum in place; returns the total. Large inputs: chunk sums
// in parallel, a scan of the (fixed number of) chunk sums, then each chunk
// scans from its offset; integer sums, so the result is exact.
template <class T>
T exclusive_scan(T* data, uint64_t n) {
    constexpr uint64_t kChunks = 64;
    if (n < (1u << 16) || num_threads() == 1) {
        T acc = T(0);
        for (uint64_t i = 0; i < n; ++i) { T v = data[i]; data[i] = acc; acc += v; }
        return acc;
    }
    T sums[kChunks];
    parallel_for(kChunks, [&](uint64_t c) {
        T s = T(0);
        for (uint64_t i = n * c / kChunks, e = n * (c + 1) / kChunks; i < e; ++i) s += data[i];
        sums[c] = s;
    });
    T acc = T(0);
    for (uint64_t c = 0; c < kChunks; ++c) { T v = sums[c]; sums[c] = acc; acc += v; }
    parallel_for(kChunks, [&](uint64_t c) {
        T a = sums[c];
        for (uint64_t i = n * c / kChunks, e = n * (c + 1) / kChunks; i < e; ++i) { T v = data[i]; data[i] = a; a += v; }
    });
    return acc;
}

// Stable LSD radix sort of (key, value) pairs by the low `key_bits` bits of
// the keys (K = uint32_t or uint64_t), 8 bits per pass. Each pass: per-chunk
// digit histograms in parallel, one digit-major scan of them (the chunk order
// makes it stable), a parallel scatter. Passes whose digit is the same for
// every key are skipped. keys_tmp / values_tmp: caller-provided n-element
// scratch. The sorted pairs end in keys / values.
template <class K>
status_t radix_sort_pairs(K* keys, uint32_t* values, K* keys_tmp, uint32_t* values_tmp, uint64_t n,
                          int key_bits = 8 * sizeof(K)) {
    static_assert(sizeof(K) == 4 || sizeof(K) == 8, "radix_sort_pairs: 32- or 64-bit keys");
    if (n < 2) return true;
    key_bits = std::clamp(key_bits, 1, (int)(8 * sizeof(K)));
    const uint64_t chunks = std::min<uint64_t>(64, (n + 4095) / 4096);
    uint64_t* hist = static_cast<uint64_t*>(std::malloc(chunks * 256 * sizeof(uint64_t)));
    if (!hist) return false;
    K *src_k = keys, *dst_k = keys_tmp;
    uint32_t *src_v = values, *dst_v = values_tmp;
    for (int shift = 0; shift < key_bits; shift += 8) {
        const K mask = (K)(key_bits - shift >= 8 ? 0xffu : (1u << (key_bits - shift)) - 1);  // no bits above key_bits
        parallel_for(chunks, [&](uint64_t c) {
            uint64_t* h = hist + c * 256;
            std::memset(h, 0, 256 * sizeof(uint64_t));
            for (uint64_t i = n * c / chunks, e = n * (c + 1) / chunks; i < e; ++i) h[(src_k[i] >> shift) & mask]++;
        });
        uint64_t acc = 0;
        bool trivial = false;
        for (int d = 0; d < 256; ++d) {
            uint64_t total = 0;
            for (uint64_t c = 0; c < chunks; ++c) total += hist[c * 256 + d];
            if (total == n) { trivial = true; break; }  // every key has digit d: nothing moves
            for (uint64_t c = 0; c < chunks; ++c) { uint64_t v = hist[c * 256 + d]; hist[c * 256 + d] = acc; acc += v; }
        }
        if (trivial) continue;
        parallel_for(chunks, [&](uint64_t c) {
            uint64_t* h = hist + c * 256;
            for (uint64_t i = n * c / chunks, e = n * (c + 1) / chunks; i < e; ++i) {
                uint64_t o = h[(src_k[i] >> shift) & mask]++;
                dst_k[o] = src_k[i];
                dst_v[o] = src_v[i];
            }
        });
        std::swap(src_k, dst_k);
        std::swap(src_v, dst_v);
    }
    std::free(hist);
    if (src_k != keys) {
        parallel_for(chunks, [&](uint64_t c) {
            uint64_t b = n * c / chunks, e = n * (c + 1) / chunks;
            std::memcpy(keys + b, src_k + b, (e - b) * sizeof(K));
            std::memcpy(values + b, src_v + b, (e - b) * sizeof(uint32_t));
        });
    }
    return true;
}

// The backend interface that device-portable algorithms (bvh/ploc_builder.h,
// bvh/refit.h) are written against; parallel_cuda.cuh has the same one.
// Memory comes from the host side (alloc/release); kernels only see pointers.
struct Backend {
    using status_t = bool;
    static constexpr const char* name = "cpu";
    static constexpr bool host_memory = true;  // backend memory is host memory
    static bool ok(status_t s) { return s; }
    static status_t success() { return true; }
    static const char* error_string(status_t) { return "CPU backend failure (out of host memory?)"; }
    // Element loops: chunks big enough that scheduling costs nothing; short
    // loops run on the calling thread (a parallel region costs more than they
    // do, and much more when other processes hold the cores).
    static constexpr uint64_t kSerialBelow = 4096;
    template <class F> static status_t parallel_for(uint64_t n, F fn) {
        if (n < kSerialBelow) { for (uint64_t i = 0; i < n; ++i) fn(i); return true; }
        int64_t grain = (int64_t)std::clamp<uint64_t>(n / (16 * (uint64_t)num_threads() + 1), 256, 1u << 14);
        return cpu::parallel_for(n, fn, grain);
    }
    template <class T, class Map, class Combine>
    static status_t parallel_reduce(uint64_t n, T identity, Map map_chunk, Combine combine, T* out) {
        *out = n < kSerialBelow ? combine(identity, map_chunk(0, n)) : cpu::parallel_reduce(n, identity, map_chunk, combine);
        return true;
    }
    // Exclusive scan of u32 or u64 in place; *total gets the sum (host memory).
    template <class T>
    static status_t exclusive_scan(T* data, uint64_t n, T* total) {
        *total = cpu::exclusive_scan(data, n);
        return true;
    }
    template <class K>
    static status_t radix_sort_pairs(K* keys, uint32_t* values, K* keys_tmp, uint32_t* values_tmp, uint64_t n, int bits) {
        return cpu::radix_sort_pairs(keys, values, keys_tmp, values_tmp, n, bits);
    }
    template <class T> static status_t alloc(T** p, uint64_t n) {
        *p = static_cast<T*>(std::malloc(n ? n * sizeof(T) : 1));
        return *p != nullptr;
    }
    static void release(void* p) { std::free(p); }
    // Copies between host memory and backend memory (the same memory here).
    static status_t to_device(void* dst, const void* src, uint64_t bytes) { if (bytes) std::memcpy(dst, src, bytes); return true; }
    static status_t to_host(void* dst, const void* src, uint64_t bytes) { if (bytes) std::memcpy(dst, src, bytes); return true; }
    static status_t synchronize() { return true; }
};
// The wavefront form shared with the CUDA backend: out[i] = sum of in[j < i],
// *total = sum of all (readable on the host). One sequential pass: at queue
// sizes (<= 10^6) it costs far less than the stages around it.
struct ScanScratch { void* ptr = nullptr; size_t bytes = 0; };
inline size_t exclusive_scan_scratch_bytes(uint64_t) { return 0; }
inline status_t exclusive_scan(const uint32_t* in, uint32_t* out, uint64_t n, uint32_t* total, const ScanScratch&) {
    uint32_t acc = 0;
    for (uint64_t i = 0; i < n; ++i) { uint32_t v = in[i]; out[i] = acc; acc += v; }
    *total = acc;
    return true;
}

// Executing a wavefront (the BDPT pipeline's stages and queues). On the CPU a
// wave is cut into chunks of paths, one per task: each task runs every stage
// over its chunk in turn (WaveExec runs a stage as a plain loop, scans
// serially), so stages need no barrier between them and a chunk's queues and
// path states stay in the core's caches. The stage code is the GPU's.
struct WaveExec {
    template <class F> status_t for_each(uint64_t n, F&& fn) const {
        for (uint64_t i = 0; i < n; ++i) fn(i);
        return true;
    }
    status_t scan(const uint32_t* in, uint32_t* out, uint64_t n, uint32_t* total) const {
        return exclusive_scan(in, out, n, total, ScanScratch{});
    }
};
// fn(exec, begin, end, slot) for chunks of `chunk` items covering [0, n); slot is
// the running thread (0 .. num_threads() - 1): its own scratch in the path buffers,
// reused chunk after chunk, so it stays in that core's cache.
// At most one thread per chunk runs: the buffers hold paths_in_flight = min(threads, wave / chunk) chunks,
// and a wave has at most wave / chunk of them, so every slot stays inside them (with more threads than
// chunks, e.g. threads=1024 for a wave of 256 chunks, a thread's slot would pass their end).
template <class F>
status_t for_each_chunk(uint64_t n, uint64_t chunk, const ScanScratch&, F&& fn) {
    const int64_t nc = (int64_t)((n + chunk - 1) / chunk);
    const int nt = (int)std::min<int64_t>(num_threads(), nc);
    bool ok = true;
    if (nt <= 1) {
        for (int64_t c = 0; c < nc; ++c) {
            uint64_t b = (uint64_t)c * chunk, e = b + chunk < n ? b + chunk : n;
            if (!fn(WaveExec{}, b, e, 0)) ok = false;
        }
        return ok;
    }
#pragma omp parallel for schedule(dynamic, 1) num_threads(nt)
    for (int64_t c = 0; c < nc; ++c) {
        uint64_t b = (uint64_t)c * chunk, e = b + chunk < n ? b + chunk : n;
        if (!fn(WaveExec{}, b, e, (uint64_t)omp_get_thread_num())) ok = false;
    }
    return ok;
}
// Paths in flight at once: one chunk per thread.
inline uint64_t paths_in_flight(uint64_t wave, uint64_t chunk) {
    uint64_t p = (uint64_t)num_threads() * chunk;
    return p < wave ? p : wave;
}

}  // namespace hg::cpu
