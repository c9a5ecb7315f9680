// The renderer's memory budget (issue #20): before each large allocation (the film, the BVH build, the
// AOVs, the BDPT pipeline, the device copies) the part it needs is estimated from the sizes alone, and
// the renderer refuses with one line that gives the numbers when the total passes the user's limit
// (Session(max_memory=), --max-memory) or what it adds passes the free memory (MemAvailable or the cgroup's
// limit on the host; cudaMemGetInfo on the device), instead of being killed by the OOM killer.
#include <cstdio>
#include <fstream>
#include <sstream>
#include "renderer/renderer.h"

namespace hg::bind {

namespace {

std::string human(u64 b) {
    char s[32];
    const double x = (double)b;
    if (x >= 1024.0 * 1024 * 1024) snprintf(s, sizeof s, "%.2f GiB", x / (1024.0 * 1024 * 1024));
    else if (x >= 1024.0 * 1024) snprintf(s, sizeof s, "%.1f MiB", x / (1024.0 * 1024));
    else if (x >= 1024.0) snprintf(s, sizeof s, "%.1f KiB", x / 1024.0);
    else snprintf(s, sizeof s, "%llu B", (unsigned long long)b);
    return s;
}

u64 sat_add(u64 a, u64 b) { return a + b < a ? ~0ull : a + b; }

// A cgroup v2 file of one number ("max" or missing: none).
bool read_number(const char* path, u64* v) {
    std::ifstream f(path);
    std::string s;
    if (!(f >> s) || s == "max") return false;
    try { *v = std::stoull(s); } catch (...) { return false; }
    return true;
}

}  // namespace

u64 mem_mul(u64 a, u64 b) { return (b != 0 && a > ~0ull / b) ? ~0ull : a * b; }

HostMemory host_memory_available() {
    HostMemory m;
    std::ifstream f("/proc/meminfo");
    std::string key, unit;
    u64 kb = 0;
    while (f >> key >> kb) {
        std::getline(f, unit);
        if (key == "MemAvailable:") { m.bytes = mem_mul(kb, 1024); m.known = true; m.source = "MemAvailable"; break; }
    }
    // In a container the OOM killer acts at the cgroup's limit, which MemAvailable does not show.
    u64 max = 0, cur = 0;
    if (read_number("/sys/fs/cgroup/memory.max", &max) && read_number("/sys/fs/cgroup/memory.current", &cur)) {
        const u64 left = max > cur ? max - cur : 0;
        if (!m.known || left < m.bytes) { m.bytes = left; m.known = true; m.source = "the cgroup's memory.max"; }
    }
    return m;
}

u64 bvh_bytes_estimate(u64 prims) {
    // Per primitive (the binned builder and the collapse; PLOC's are of the same order): the build's inputs
    // (box 24, centre 12, id 4), its references and scratch (about 48), the binary tree of at most 2N - 1
    // 32-byte nodes and the 4-byte leaf order (68), the wide tree (a 256-byte node per 4 or more primitives,
    // 64) and its leaf blocks (160 bytes per 4 triangle lanes, padded: about 80). Checked against the
    // measured peak in tests/test_reliability_core.py.
    return mem_mul(prims, 24 + 12 + 4 + 48 + 68 + 64 + 80);
}

void Renderer::reserve_memory(bool device, const std::string& what, std::initializer_list<std::pair<const char*, u64>> parts,
                              u64 device_free, bool device_known) {
    std::map<std::string, u64> next = device ? device_mem_ : host_mem_;
    u64 extra = 0;
    for (const auto& p : parts) {
        u64& cur = next[p.first];
        // the scene's arrays are NumPy's, allocated already: they count towards the limit, not the free memory
        if (p.second > cur && std::string(p.first) != kSceneArraysPart) extra = sat_add(extra, p.second - cur);
        cur = p.second;
    }
    u64 total = 0;
    std::string big;
    u64 big_bytes = 0;
    for (const auto& [k, v] : next) {
        total = sat_add(total, v);
        if (v > big_bytes) big_bytes = v, big = k;
    }
    const char* kind = device ? "device" : "host";
    const std::string largest = big.empty() ? std::string() : "; the largest part: " + big + " " + human(big_bytes);
    if (memory_limit_ && total > memory_limit_)
        throw MemoryLimitError(what + " needs " + human(total) + " of " + kind + " memory in all, over the limit of " +
                               human(memory_limit_) + " (max_memory)" + largest);
    if (device) {
        if (device_known && extra > device_free)
            throw MemoryLimitError(what + " needs " + human(extra) + " more device memory, " + human(device_free) +
                                   " free (cudaMemGetInfo)" + largest);
        device_mem_ = std::move(next);
        return;
    }
    HostMemory avail = host_memory_available();
    if (available_override_ >= 0) avail = HostMemory{(u64)available_override_, true, "the test hook's figure"};
    if (avail.known && extra > avail.bytes)
        throw MemoryLimitError(what + " needs " + human(extra) + " more host memory, " + human(avail.bytes) +
                               " available (" + avail.source + ")" + largest);
    host_mem_ = std::move(next);
}

nb::dict Renderer::memory() const {
    nb::dict host, device, d;
    u64 th = 0, td = 0;
    for (const auto& [k, v] : host_mem_) { host[k.c_str()] = v; th = sat_add(th, v); }
    for (const auto& [k, v] : device_mem_) { device[k.c_str()] = v; td = sat_add(td, v); }
    d["host"] = host;
    d["device"] = device;
    d["host_total"] = th;
    d["device_total"] = td;
    d["limit"] = memory_limit_;
    const HostMemory avail = host_memory_available();
    d["host_available"] = avail.known ? nb::cast(avail.bytes) : nb::none();
    return d;
}

}  // namespace hg::bind
