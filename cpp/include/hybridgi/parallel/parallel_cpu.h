// CPU backend of the parallel primitives: OpenMP over a fixed thread count.
// Work is split into items whose results never depend on which thread ran
// them, so output is identical for any thread count.
#pragma once
#include <cstdint>
#include <omp.h>

namespace hg::cpu {

inline int& thread_count_ref() { static int n = 0; return n; }
inline int num_threads() { int n = thread_count_ref(); return n > 0 ? n : omp_get_max_threads(); }
inline void set_num_threads(int n) { thread_count_ref() = n; }

// What a launch returns; the CPU cannot fail, CUDA returns cudaError_t.
using status_t = bool;
constexpr status_t kStatusOk = true;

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

// Exclusive prefix sum in place; returns the total.
template <class T>
T exclusive_scan(T* data, uint64_t n) {
    T acc = T(0);
    for (uint64_t i = 0; i < n; ++i) { T v = data[i]; data[i] = acc; acc += v; }
    return acc;
}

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
template <class F>
status_t for_each_chunk(uint64_t n, uint64_t chunk, const ScanScratch&, F&& fn) {
    const uint64_t nc = (n + chunk - 1) / chunk;
    bool ok = true;
    parallel_for(nc, [&](uint64_t c) {
        uint64_t b = c * chunk, e = b + chunk < n ? b + chunk : n;
        if (!fn(WaveExec{}, b, e, (uint64_t)omp_get_thread_num())) ok = false;
    });
    return ok;
}
// Paths in flight at once: one chunk per thread.
inline uint64_t paths_in_flight(uint64_t wave, uint64_t chunk) {
    uint64_t p = (uint64_t)num_threads() * chunk;
    return p < wave ? p : wave;
}

}  // namespace hg::cpu
