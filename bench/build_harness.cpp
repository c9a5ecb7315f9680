// Build-time A/B of hybridgi's CPU BVH against Embree 3 (issue #19: "BVH build on the CPU at least as fast as
// Embree's for the same triangles, at medium and at high build quality"), in one process, no Python:
// rounds alternate ours, Embree MEDIUM, Embree HIGH on the same triangles and threads, and the medians,
// spreads and per-round ratios are printed. Not a test.
//
//   python bench/suite.py --scenes sibenik --no-mitsuba --keep-rays      # writes CACHE/rays-sibenik.bin
//   g++ -std=c++20 -O3 -march=native -fno-math-errno -ffp-contract=off -fopenmp -Icpp/include
//       bench/build_harness.cpp -o /tmp/build_harness -lembree3      (one command)
//   /tmp/build_harness ~/.cache/hybridgi-bench/rays-sibenik.bin [rounds=7] [threads=2]
//   (HG_BUILDER=sbvh: our spatial-split builder, Embree HIGH's counterpart; HG_ONLY=ours: our side alone, for perf)
//
// "ours" is what Embree's rtcCommitScene does, from the index and vertex arrays to a traversable tree:
// the triangle boxes and centroids (as the renderer's triangle_boxes), the binned SAH build (the figure
// Session.stats["bvh_build_ms"] reports) and the collapse to the BVH8 with its triangle blocks (the
// renderer's bvh_total_ms includes it). Embree: rtcNewScene ... rtcCommitScene, as bench/embree/embree_rays.cpp.
// The tree's hash and SAH are printed too (equal hash: the same tree bit for bit).
#include <embree3/rtcore.h>
#include "embree/embree_scene.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <string>
#include <vector>
#include "hybridgi/bvh/build.h"
#include "hybridgi/bvh/collapse.h"

using namespace hg;

namespace {
double cpu_s() { timespec t; clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t); return t.tv_sec + t.tv_nsec * 1e-9; }
double wall_s() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }
double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    const size_t m = v.size() / 2;
    return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}
bool read(FILE* f, void* p, size_t n) { return fread(p, 1, n, f) == n; }
u64 fnv(u64 h, const void* p, size_t n) {
    const unsigned char* c = static_cast<const unsigned char*>(p);
    for (size_t i = 0; i < n; ++i) h = (h ^ c[i]) * 1099511628211ull;
    return h;
}
std::string spread(const std::vector<double>& v) {
    char b[96];
    snprintf(b, sizeof b, "%.1f [%.1f-%.1f]", median(v), *std::min_element(v.begin(), v.end()),
             *std::max_element(v.begin(), v.end()));
    return b;
}
}  // namespace

int main(int argc, char** argv) {
    if (argc < 2) { fprintf(stderr, "usage: %s RAYFILE [rounds=7] [threads=2]\n", argv[0]); return 2; }
    const int rounds = argc > 2 ? std::max(1, atoi(argv[2])) : 7;
    const int threads = argc > 3 ? std::max(1, atoi(argv[3])) : 2;
    FILE* f = fopen(argv[1], "rb");
    if (!f) { fprintf(stderr, "%s: cannot open\n", argv[1]); return 1; }
    char magic[8]; unsigned long long nv, nt; u32 nsets, reserved;
    if (!read(f, magic, 8) || memcmp(magic, "HGRAYS01", 8) || !read(f, &nv, 8) || !read(f, &nt, 8) ||
        !read(f, &nsets, 4) || !read(f, &reserved, 4)) { fprintf(stderr, "%s: not a HGRAYS01 file\n", argv[1]); return 1; }
    std::vector<float> pos(3 * nv + 4);  // Embree reads up to 16 bytes past the last vertex
    std::vector<u32> idx(3 * nt);
    if (!read(f, pos.data(), 12 * nv) || !read(f, idx.data(), 12 * nt)) { fprintf(stderr, "%s: file ends early\n", argv[1]); return 1; }
    fclose(f);
    for (u32 i : idx) if (i >= nv) { fprintf(stderr, "%s: index %u out of range\n", argv[1], i); return 1; }
    const Vec3f* P = reinterpret_cast<const Vec3f*>(pos.data());
    const u32 T = (u32)nt;
    cpu::set_num_threads(threads);

    RTCDevice dev = rtcNewDevice(("threads=" + std::to_string(threads)).c_str());
    if (!dev) { fprintf(stderr, "rtcNewDevice failed\n"); return 1; }
    double embree_cpu = 0.0;
    auto embree = [&](RTCBuildQuality q) {
        const double t0 = wall_s(), c0 = cpu_s();
        RTCScene scene = embree_triangle_scene(dev, pos.data(), nv, idx.data(), nt, q);
        const double ms = (wall_s() - t0) * 1e3;
        embree_cpu = (cpu_s() - c0) * 1e3;
        rtcReleaseScene(scene);
        return ms;
    };
    double sah = 0.0;
    int depth = 0;
    u64 hash = 0, whash = 0;
    size_t wide_nodes = 0;
    auto ours = [&](double* parts) {
        const double t0 = wall_s(), c0 = cpu_s();
        std::vector<BBox> boxes(T); std::vector<Vec3f> centers(T); std::vector<u32> ids(T);
        // As the renderer's triangle_boxes (scene_upload.cpp): chunks of 8192 on all threads from 64k on.
#pragma omp parallel for schedule(dynamic, 1) num_threads(cpu::num_threads()) if (T >= 65536)
        for (u32 c = 0; c < (T + 8191) / 8192; ++c)
            for (u32 t = c * 8192; t < std::min(T, (c + 1) * 8192); ++t) {
                BBox b = BBox::empty();
                for (int k = 0; k < 3; ++k) b.extend(P[idx[3 * t + k]]);
                boxes[t] = b; centers[t] = b.center(); ids[t] = t;
            }
        const double t1 = wall_s(), c1 = cpu_s();
        BvhOptions opt{};  // HG_BUILDER=binned|sbvh|ploc (default binned, the renderer's)
        if (const char* e = getenv("HG_BUILDER")) opt.builder = e;
        BuildResult br = build_bvh(boxes.data(), centers.data(), T, std::move(ids), opt, nullptr, SplitGeometry{P, idx.data(), T});
        const double t2 = wall_s(), c2 = cpu_s();
        BvhWide w = collapse_to_wide(br.nodes, br.prim_index, P, idx.data(), T);
        const double t3 = wall_s(), c3 = cpu_s();
        parts[3] = (c2 - c1) * 1e3; parts[4] = (c3 - c2) * 1e3; parts[5] = (c3 - c0) * 1e3;
        parts[0] = (t1 - t0) * 1e3; parts[1] = (t2 - t1) * 1e3; parts[2] = (t3 - t2) * 1e3;
        sah = br.sah_cost; depth = br.depth; wide_nodes = w.nodes.size();
        hash = fnv(fnv(14695981039346656037ull, br.nodes.data(), br.nodes.size() * sizeof(BvhNode)),
                   br.prim_index.data(), br.prim_index.size() * 4);
        whash = fnv(fnv(fnv(14695981039346656037ull, w.nodes.data(), w.nodes.size() * sizeof(BvhWideNode)), w.blocks.data(),
                        w.blocks.size() * sizeof(TriBlock)), w.src.data(), w.src.size() * 4);
        return (t3 - t0) * 1e3;
    };
    std::vector<double> o, ob, ot, oc, otc, occ, oall, emc, ehc, em, eh, rm, rh;
    const bool ours_only = getenv("HG_ONLY") && std::string(getenv("HG_ONLY")) == "ours";  // for perf record
    double parts[6];
    ours(parts); embree(RTC_BUILD_QUALITY_MEDIUM); embree(RTC_BUILD_QUALITY_HIGH);  // warm-up: allocators, thread pools
    for (int r = 0; r < rounds; ++r) {
        o.push_back(ours(parts)); ob.push_back(parts[0]); ot.push_back(parts[1]); oc.push_back(parts[2]); otc.push_back(parts[3]); occ.push_back(parts[4]); oall.push_back(parts[5]);
        if (ours_only) continue;
        em.push_back(embree(RTC_BUILD_QUALITY_MEDIUM)); emc.push_back(embree_cpu);
        eh.push_back(embree(RTC_BUILD_QUALITY_HIGH)); ehc.push_back(embree_cpu);
        rm.push_back(o.back() / em.back()); rh.push_back(o.back() / eh.back());
    }
    printf("%u triangles, %d threads, %d rounds (median [min-max] ms)\n", T, threads, rounds);
    printf("  ours total %s = boxes %s + build %s + collapse %s; SAH %.4f, depth %d, %zu wide nodes, tree hash %016llx, wide hash %016llx\n",
           spread(o).c_str(), spread(ob).c_str(), spread(ot).c_str(), spread(oc).c_str(), sah, depth, wide_nodes,
           (unsigned long long)hash, (unsigned long long)whash);
    if (ours_only) { rtcReleaseDevice(dev); return 0; }
    // Process CPU time: steadier than wall time on a shared machine with one thread; with more it
    // also counts threads spinning in a barrier or waiting for work (both OpenMP's and TBB's).
    printf("  process CPU ms: ours total %s (build %s, collapse %s); Embree medium %s, high %s\n", spread(oall).c_str(),
           spread(otc).c_str(), spread(occ).c_str(), spread(emc).c_str(), spread(ehc).c_str());
    printf("  Embree %s: medium %s, high %s\n", RTC_VERSION_STRING, spread(em).c_str(), spread(eh).c_str());
    auto ratios = [](const std::vector<double>& v) {
        char b[96];
        snprintf(b, sizeof b, "%.2f [%.2f-%.2f]", median(v), *std::min_element(v.begin(), v.end()),
                 *std::max_element(v.begin(), v.end()));
        return std::string(b);
    };
    printf("  ours / Embree per round: medium %s, high %s\n", ratios(rm).c_str(), ratios(rh).c_str());
    rtcReleaseDevice(dev);
    return 0;
}
