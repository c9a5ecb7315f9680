// A/B harness for the BVH headers (issue #19): builds the binned SAH tree and the BVH8 of a ray file's
// triangles and times the wide (or compressed) traversal on its ray sets, with no Python and no renderer:
// a header change is measured in seconds of compile time instead of a full module build. Not a test.
//
//   python bench/suite.py --scenes sibenik --no-mitsuba --keep-rays      # writes CACHE/rays-sibenik.bin
//   g++ -std=c++20 -O3 -march=native -fno-math-errno -ffp-contract=off -fopenmp -Icpp/include \
//       bench/bvh_harness.cpp -o /tmp/bvh_harness
//   OMP_NUM_THREADS=1 /tmp/bvh_harness ~/.cache/hybridgi-bench/rays-sibenik.bin [repeats] [wide|cwbvh]
//
// Ray file: bench/raysets.py (HGRAYS01). Prints, per set, MRays per wall second and per CPU second
// (process CPU time: on a shared machine the steadier figure), medians of `repeats`, the build and
// collapse times and a checksum of the hits (equal checksums: the same hits).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <string>
#include <vector>
#include "hybridgi/bvh/build.h"
#include "hybridgi/bvh/collapse.h"
#include "hybridgi/bvh/cwbvh.h"
#include "hybridgi/bvh/traverse.h"

using namespace hg;

namespace {
struct NoShapes {  // triangle meshes only
    bool intersect(u32, const Ray&, float, float*, float*, float*) const { return false; }
};
double cpu_s() { timespec t; clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t); return t.tv_sec + t.tv_nsec * 1e-9; }
double wall_s() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }
double median(std::vector<double> v) { std::sort(v.begin(), v.end()); return v[v.size() / 2]; }
struct Set { std::string name; u32 flags; std::vector<float> o, d, t; };
bool read(FILE* f, void* p, size_t n) { return fread(p, 1, n, f) == n; }
}  // namespace

int main(int argc, char** argv) {
    if (argc < 2) { fprintf(stderr, "usage: %s RAYFILE [repeats] [wide|cwbvh]\n", argv[0]); return 2; }
    const int reps = argc > 2 ? std::max(1, atoi(argv[2])) : 5;
    const bool cw = argc > 3 && std::string(argv[3]) == "cwbvh";
    FILE* f = fopen(argv[1], "rb");
    if (!f) { fprintf(stderr, "%s: cannot open\n", argv[1]); return 1; }
    char magic[8]; unsigned long long nv, nt; u32 nsets, reserved;
    if (!read(f, magic, 8) || memcmp(magic, "HGRAYS01", 8) || !read(f, &nv, 8) || !read(f, &nt, 8) ||
        !read(f, &nsets, 4) || !read(f, &reserved, 4)) { fprintf(stderr, "%s: not a HGRAYS01 file\n", argv[1]); return 1; }
    std::vector<Vec3f> P(nv); std::vector<u32> I(3 * nt);
    bool ok = read(f, P.data(), 12 * nv) && read(f, I.data(), 12 * nt);
    std::vector<Set> sets(nsets);
    for (Set& s : sets) {
        char name[16]; u32 res2; unsigned long long n;
        ok = ok && read(f, name, 16) && read(f, &s.flags, 4) && read(f, &res2, 4) && read(f, &n, 8);
        if (!ok) break;
        s.name.assign(name, strnlen(name, 16));
        s.o.resize(3 * n); s.d.resize(3 * n); s.t.resize(n);
        ok = read(f, s.o.data(), 12 * n) && read(f, s.d.data(), 12 * n) && read(f, s.t.data(), 4 * n);
    }
    fclose(f);
    if (!ok) { fprintf(stderr, "%s: file ends early\n", argv[1]); return 1; }
    for (u32 i : I) if (i >= nv) { fprintf(stderr, "%s: index %u out of range\n", argv[1], i); return 1; }

    const u32 T = (u32)nt;
    std::vector<BBox> boxes(T); std::vector<Vec3f> centers(T); std::vector<u32> ids(T);
    for (u32 t = 0; t < T; ++t) {
        BBox b = BBox::empty();
        for (int k = 0; k < 3; ++k) b.extend(P[I[3 * t + k]]);
        boxes[t] = b; centers[t] = b.center(); ids[t] = t;
    }
    std::vector<double> tb, tc;
    BvhWide w;
    for (int r = 0; r <= reps; ++r) {  // the first build warms up
        double t0 = wall_s();
        BuildResult br = build_bvh(boxes.data(), centers.data(), T, ids, BvhOptions{});
        double t1 = wall_s();
        w = collapse_to_wide(br.nodes, br.prim_index, P.data(), I.data(), T);
        double t2 = wall_s();
        if (r) { tb.push_back((t1 - t0) * 1e3); tc.push_back((t2 - t1) * 1e3); }
    }
    BvhView v{};
    v.nodes = w.nodes.data(); v.blocks = w.blocks.data(); v.num_nodes = (u32)w.nodes.size();
    CwbvhBuffers<cpu::Backend> cwb;
    if (cw) {
        u32 bad = 0;
        if (!build_cwbvh<cpu::Backend>(cwb, w.nodes.data(), (u32)w.nodes.size(), w.blocks.data(), (u32)w.blocks.size(), &bad) || bad) {
            fprintf(stderr, "cwbvh conversion failed (%u)\n", bad); return 1;
        }
        v.cw_nodes = cwb.nodes.get(); v.cw_blocks = cwb.blocks.get();
    }
    printf("%u triangles: build %.1f ms, collapse %.1f ms (medians of %d), %zu nodes, %zu blocks, %.1f B/tri (nodes + blocks), %s, %d threads\n",
           T, median(tb), median(tc), reps, w.nodes.size(), w.blocks.size(),
           (w.nodes.size() * sizeof(BvhWideNode) + w.blocks.size() * sizeof(TriBlock)) / double(T), cw ? "cwbvh" : "wide",
           cpu::num_threads());
    const NoShapes leaf;
    for (const Set& s : sets) {
        const long n = (long)s.t.size();
        const bool any = s.flags & 2u;
        std::vector<double> tw, tcpu;
        double sum = 0.0; long hits = 0;
        for (int r = 0; r <= reps; ++r) {
            sum = 0.0; hits = 0;
            double w0 = wall_s(), c0 = cpu_s();
#pragma omp parallel for schedule(dynamic, 256) reduction(+ : sum, hits)
            for (long i = 0; i < n; ++i) {
                const Ray ray{{s.o[3 * i], s.o[3 * i + 1], s.o[3 * i + 2]}, {s.d[3 * i], s.d[3 * i + 1], s.d[3 * i + 2]}, s.t[i]};
                if (any) { hits += bvh_any(v, leaf, ray); continue; }
                Hit h;
                if (bvh_closest(v, leaf, ray, &h)) { ++hits; sum += h.t; }
            }
            if (r) { tw.push_back(wall_s() - w0); tcpu.push_back(cpu_s() - c0); }
        }
        printf("  %-10s %-7s %8ld rays: %.2f MRays/s, %.2f MRays per CPU s, hits %.4f, checksum %.9e\n", s.name.c_str(),
               any ? "any" : "closest", n, n / median(tw) / 1e6, n / median(tcpu) / 1e6, double(hits) / std::max(n, 1L), sum);
    }
    return 0;
}
