// Traversal harness for the BVH headers (issue #19: "Traversal at least 1.0x Embree on the same rays"):
// hybridgi's CPU BVH8 against Embree 3 on a suite ray file's triangles and rays, in one process, with no
// Python in either timed loop. Our side is the traversal the renderer's kernels call (bvh_closest /
// bvh_any over the wide tree, or the compressed one, and its triangle blocks, built as the renderer
// builds them); Embree's is rtcIntersect1 / rtcOccluded1 at MEDIUM and HIGH build quality. Rounds
// alternate the three on the same OpenMP threads; the medians and per-round ratios are printed. A header
// change is measured in seconds of compile time instead of a module build. Not a test.
//
//   python bench/suite.py --scenes sibenik --no-mitsuba --keep-rays      # writes CACHE/rays-sibenik.bin
//   g++ -std=c++20 -O3 -march=native -fno-math-errno -ffp-contract=off -fopenmp -Icpp/include
//       bench/bvh_harness.cpp -o /tmp/bvh_harness -lembree3           (one command)
//   /tmp/bvh_harness ~/.cache/hybridgi-bench/rays-sibenik.bin [rounds=5] [threads=2] [min_seconds=0.3]
//
// Environment: HG_CWBVH=1 traverses the compressed wide BVH (bvh/cwbvh.h) instead; HG_ONLY=ours|medium|high
// times one side alone and HG_SET=NAME one ray set (for perf record); HG_TRAVERSAL_COST, HG_MAX_LEAF and
// HG_BINS override the builder's BuildConfig, HG_BUILDER=binned|sbvh|ploc picks the builder, and HG_SPLIT_BUDGET, HG_SPATIAL_BINS,
// HG_SPATIAL_MIN, HG_SPATIAL_ALPHA, HG_SPATIAL_LARGEST and HG_SPATIAL_WHOLE override sbvh's SbvhConfig. The sides check each other: the hit distances are compared
// ray by ray (more than 0.1% of the rays differing is reported), and our closest hits' checksum (the sum
// of their distances) is printed: equal checksums, the same hits.
#include <embree3/rtcore.h>
#include "embree/embree_scene.h"
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>
#include "hybridgi/bvh/build.h"
#include "hybridgi/bvh/collapse.h"
#include "hybridgi/bvh/cwbvh.h"
#include "hybridgi/bvh/packet.h"
#include "hybridgi/bvh/traverse.h"

using namespace hg;

namespace {
double wall_s() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }
double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    const size_t m = v.size() / 2;
    return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}
bool read(FILE* f, void* p, size_t n) { return fread(p, 1, n, f) == n; }

struct RaySet {
    std::string name;
    u32 flags = 0;
    u64 n = 0;
    std::vector<float> o, d, tmax;
};

// A triangle-only scene: leaves hold no shape primitives.
struct NoShapes {
    bool intersect(u32, const Ray&, float, float*, float*, float*) const { return false; }
};
}  // namespace

int main(int argc, char** argv) {
    if (argc < 2) { fprintf(stderr, "usage: %s RAYFILE [rounds=5] [threads=2] [min_seconds=0.3]\n", argv[0]); return 2; }
    const int rounds = argc > 2 ? std::max(1, atoi(argv[2])) : 5;
    const int threads = argc > 3 ? std::max(1, atoi(argv[3])) : 2;
    const double min_s = argc > 4 ? std::max(0.0, atof(argv[4])) : 0.3;
    FILE* f = fopen(argv[1], "rb");
    if (!f) { fprintf(stderr, "%s: cannot open\n", argv[1]); return 1; }
    char magic[8]; unsigned long long nv, nt; u32 nsets, reserved;
    if (!read(f, magic, 8) || memcmp(magic, "HGRAYS01", 8) || !read(f, &nv, 8) || !read(f, &nt, 8) ||
        !read(f, &nsets, 4) || !read(f, &reserved, 4)) { fprintf(stderr, "%s: not a HGRAYS01 file\n", argv[1]); return 1; }
    std::vector<float> pos(3 * nv + 4);  // Embree reads up to 16 bytes past the last vertex
    std::vector<u32> idx(3 * nt);
    if (!read(f, pos.data(), 12 * nv) || !read(f, idx.data(), 12 * nt)) { fprintf(stderr, "%s: file ends early\n", argv[1]); return 1; }
    for (u32 i : idx) if (i >= nv) { fprintf(stderr, "%s: index %u out of range\n", argv[1], i); return 1; }
    std::vector<RaySet> sets(nsets);
    for (RaySet& s : sets) {
        char name[17] = {};
        if (!read(f, name, 16) || !read(f, &s.flags, 4) || !read(f, &reserved, 4) || !read(f, &s.n, 8)) {
            fprintf(stderr, "%s: file ends early\n", argv[1]); return 1;
        }
        s.name = name;
        s.o.resize(3 * s.n); s.d.resize(3 * s.n); s.tmax.resize(s.n);
        if (!read(f, s.o.data(), 12 * s.n) || !read(f, s.d.data(), 12 * s.n) || !read(f, s.tmax.data(), 4 * s.n)) {
            fprintf(stderr, "%s: file ends early\n", argv[1]); return 1;
        }
    }
    fclose(f);
    const Vec3f* P = reinterpret_cast<const Vec3f*>(pos.data());
    const u32 T = (u32)nt;
    cpu::set_num_threads(threads);
    omp_set_num_threads(threads);

    // ours, as the renderer builds it (binned SAH, then the collapse to BVH8 with triangle blocks)
    std::vector<BBox> boxes(T); std::vector<Vec3f> centers(T); std::vector<u32> ids(T);
    for (u32 t = 0; t < T; ++t) {
        BBox b = BBox::empty();
        for (int k = 0; k < 3; ++k) b.extend(P[idx[3 * t + k]]);
        boxes[t] = b; centers[t] = b.center(); ids[t] = t;
    }
    BvhOptions opt{};  // the renderer's defaults; HG_TRAVERSAL_COST, HG_MAX_LEAF, HG_BINS try others
    if (const char* e = getenv("HG_TRAVERSAL_COST")) opt.cfg.traversal_cost = (float)atof(e);
    if (const char* e = getenv("HG_MAX_LEAF")) opt.cfg.max_leaf = atoi(e);
    if (const char* e = getenv("HG_BINS")) opt.cfg.bins = atoi(e);
    if (const char* e = getenv("HG_BUILDER")) opt.builder = e;
    if (const char* e = getenv("HG_SPLIT_BUDGET")) opt.sbvh.split_budget = (float)atof(e);
    if (const char* e = getenv("HG_SPATIAL_BINS")) opt.sbvh.spatial_bins = atoi(e);
    if (const char* e = getenv("HG_SPATIAL_MIN")) opt.sbvh.min_refs = (u32)atoi(e);
    if (const char* e = getenv("HG_SPATIAL_ALPHA")) opt.sbvh.overlap_alpha = (float)atof(e);
    if (const char* e = getenv("HG_SPATIAL_LARGEST")) opt.sbvh.largest_axis = atoi(e) != 0;
    if (const char* e = getenv("HG_SPATIAL_WHOLE")) opt.sbvh.keep_whole_area = (float)atof(e);
    const double b0 = wall_s();
    BuildResult br = build_bvh(boxes.data(), centers.data(), T, std::move(ids), opt, nullptr, SplitGeometry{P, idx.data(), T});
    printf("builder %s: %.1f ms, %zu references (%.3f per triangle), SAH %.2f\n", br.builder.c_str(), 1e3 * (wall_s() - b0),
           br.prim_index.size(), double(br.prim_index.size()) / T, br.sah_cost);
    BvhWide w = collapse_to_wide(br.nodes, br.prim_index, P, idx.data(), T);
    BvhView view{};
    view.nodes = w.nodes.data(); view.blocks = w.blocks.data(); view.num_nodes = (u32)w.nodes.size();
    CwbvhBuffers<cpu::Backend> cwb;
    const bool cw = getenv("HG_CWBVH") && std::string(getenv("HG_CWBVH")) == "1";
    if (cw) {
        u32 bad = 0;
        if (!build_cwbvh<cpu::Backend>(cwb, w.nodes.data(), (u32)w.nodes.size(), w.blocks.data(), (u32)w.blocks.size(), &bad) || bad) {
            fprintf(stderr, "cwbvh conversion failed (%u)\n", bad); return 1;
        }
        view.cw_nodes = cwb.nodes.get(); view.cw_blocks = cwb.blocks.get();
    }
    const NoShapes leaf;
    const double node_b = double(w.nodes.size()) * sizeof(BvhWideNode), block_b = double(w.blocks.size()) * sizeof(TriBlock);
    u64 used = 0;
    for (const TriBlock& b : w.blocks) for (u32 p : b.prim) used += p != kNoPrim;
    printf("%u triangles, %d threads, %d rounds; ours (%s): %zu wide nodes (%.1f B/tri), %zu blocks (%.1f B/tri, %.0f%% lanes used)\n",
           T, threads, rounds, cw ? "compressed wide BVH" : "BVH8", w.nodes.size(), node_b / T, w.blocks.size(), block_b / T, 100.0 * used / (4.0 * w.blocks.size()));

    RTCDevice dev = rtcNewDevice(("threads=" + std::to_string(threads)).c_str());
    if (!dev) { fprintf(stderr, "rtcNewDevice failed\n"); return 1; }
    auto embree_scene = [&](RTCBuildQuality q) {
        RTCScene scene = embree_triangle_scene(dev, pos.data(), nv, idx.data(), nt, q);
        return scene;
    };
    RTCScene em = embree_scene(RTC_BUILD_QUALITY_MEDIUM), eh = embree_scene(RTC_BUILD_QUALITY_HIGH);

    // HG_ONLY=ours|medium|high times one side alone and HG_SET=NAME one ray set (for perf stat / record)
    const std::string only = getenv("HG_ONLY") ? getenv("HG_ONLY") : "", only_set = getenv("HG_SET") ? getenv("HG_SET") : "";
    for (const RaySet& s : sets) {
        if (!only_set.empty() && s.name != only_set) continue;
        if (!only.empty()) {
            std::vector<float> tt(s.n);
            std::vector<double> rates;
            for (int r = 0; r < rounds; ++r) {
                const double t0 = wall_s();
                const bool any = s.flags & 2u;
                const RTCScene sc = only == "high" ? eh : em;
#pragma omp parallel for schedule(dynamic, 1024)
                for (long i = 0; i < (long)s.n; ++i) {
                    Ray ray{{s.o[3 * i], s.o[3 * i + 1], s.o[3 * i + 2]}, {s.d[3 * i], s.d[3 * i + 1], s.d[3 * i + 2]}, s.tmax[i]};
                    if (only == "ours") {
                        Hit h;
                        tt[i] = any ? (bvh_any(view, leaf, ray) ? 0.f : kInf) : (bvh_closest(view, leaf, ray, &h) ? h.t : kInf);
                    } else {
                        RTCIntersectContext ctx;
                        rtcInitIntersectContext(&ctx);
                        RTCRayHit rh;
                        rh.ray.org_x = ray.o.x; rh.ray.org_y = ray.o.y; rh.ray.org_z = ray.o.z;
                        rh.ray.dir_x = ray.d.x; rh.ray.dir_y = ray.d.y; rh.ray.dir_z = ray.d.z;
                        rh.ray.tnear = 0.f; rh.ray.tfar = ray.tmax; rh.ray.time = 0.f;
                        rh.ray.mask = ~0u; rh.ray.id = 0; rh.ray.flags = 0;
                        rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
                        rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
                        if (any) rtcOccluded1(sc, &ctx, &rh.ray); else rtcIntersect1(sc, &ctx, &rh);
                        tt[i] = rh.ray.tfar;
                    }
                }
                rates.push_back(s.n / (wall_s() - t0) / 1e6);
            }
            printf("  %-10s %s alone: %.2f MRays/s (median of %d passes)\n", s.name.c_str(), only.c_str(), median(rates), rounds);
            continue;
        }
        const bool any = s.flags & 2u;
        const long n = (long)s.n;
        std::vector<float> t_ours(n), t_emb(n);
        // one pass: seconds; writes each ray's hit distance (inf: none; any hit: 0 or inf)
        auto pass_ours = [&](float* tout) {
            const double t0 = wall_s();
#pragma omp parallel for schedule(dynamic, 1024)
            for (long i = 0; i < n; ++i) {
                Ray r{{s.o[3 * i], s.o[3 * i + 1], s.o[3 * i + 2]}, {s.d[3 * i], s.d[3 * i + 1], s.d[3 * i + 2]}, s.tmax[i]};
                if (any) {
                    tout[i] = bvh_any(view, leaf, r) ? 0.f : kInf;
                } else {
                    Hit h;
                    tout[i] = bvh_closest(view, leaf, r, &h) ? h.t : kInf;
                }
            }
            return wall_s() - t0;
        };
        auto pass_embree = [&](RTCScene scene, float* tout) {
            const double t0 = wall_s();
#pragma omp parallel for schedule(dynamic, 1024)
            for (long i = 0; i < n; ++i) {
                RTCIntersectContext ctx;
                rtcInitIntersectContext(&ctx);
                RTCRayHit rh;
                rh.ray.org_x = s.o[3 * i]; rh.ray.org_y = s.o[3 * i + 1]; rh.ray.org_z = s.o[3 * i + 2];
                rh.ray.dir_x = s.d[3 * i]; rh.ray.dir_y = s.d[3 * i + 1]; rh.ray.dir_z = s.d[3 * i + 2];
                rh.ray.tnear = 0.f; rh.ray.tfar = s.tmax[i]; rh.ray.time = 0.f;
                rh.ray.mask = ~0u; rh.ray.id = 0; rh.ray.flags = 0;
                if (any) {
                    rtcOccluded1(scene, &ctx, &rh.ray);
                    tout[i] = rh.ray.tfar < 0.f ? 0.f : kInf;
                } else {
                    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
                    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
                    rtcIntersect1(scene, &ctx, &rh);
                    tout[i] = rh.hit.geomID != RTC_INVALID_GEOMETRY_ID ? rh.ray.tfar : kInf;
                }
            }
            return wall_s() - t0;
        };
        // passes per sample: as many as fill min_s (a pass of a few ms is measured in time slices otherwise)
        const double tw = std::max({pass_ours(t_ours.data()), pass_embree(em, t_emb.data()), pass_embree(eh, t_emb.data()), 1e-6});
        const int k = std::max(1, (int)std::ceil(min_s / tw));
        std::vector<double> ro, rm, rh, qm, qh;
        for (int r = 0; r < rounds; ++r) {
            double a = 0, b = 0, c = 0;
            for (int j = 0; j < k; ++j) a += pass_ours(t_ours.data());
            for (int j = 0; j < k; ++j) b += pass_embree(em, t_emb.data());
            for (int j = 0; j < k; ++j) c += pass_embree(eh, t_emb.data());
            ro.push_back(n * k / a / 1e6); rm.push_back(n * k / b / 1e6); rh.push_back(n * k / c / 1e6);
            qm.push_back(b / a); qh.push_back(c / a);
        }
        long ho = 0, he = 0, differ = 0;
        double checksum = 0.0;
        for (long i = 0; i < n; ++i) {
            ho += t_ours[i] < kInf; he += t_emb[i] < kInf;
            if (!any && t_ours[i] < kInf) checksum += t_ours[i];
            const float a = t_ours[i], b = t_emb[i];
            differ += (a < kInf) != (b < kInf) || (a < kInf && std::fabs(a - b) > 1e-3f * std::max(1.f, std::fabs(b)));
        }
        printf("  %-10s %-7s %8ld rays: ours %6.2f MRays/s, Embree medium %6.2f, high %6.2f; ours/Embree medium %.2f [%.2f-%.2f], high %.2f [%.2f-%.2f]; hits %.4f / %.4f, checksum %.9e%s\n",
               s.name.c_str(), any ? "any" : "closest", n, median(ro), median(rm), median(rh), median(qm),
               *std::min_element(qm.begin(), qm.end()), *std::max_element(qm.begin(), qm.end()), median(qh),
               *std::min_element(qh.begin(), qh.end()), *std::max_element(qh.begin(), qh.end()), double(ho) / n,
               double(he) / n, checksum, differ > n / 1000 ? "  (hits differ on more than 0.1% of the rays)" : "");
    }
    // Packet queries on the coherent sets (the ray file orders them in 4x2 pixel tiles): ours
    // (bvh/packet.h, 8 consecutive rays) against rtcIntersect8/rtcOccluded8 with the coherent hint, as
    // Embree's packet tutorials call it; our packet hits checked against our one-ray hits.
    for (const RaySet& s : sets) {
        if (!(s.flags & 1u) || (!only.empty() && only != "ours") || (!only_set.empty() && s.name != only_set)) continue;
        const bool any = s.flags & 2u;
        const long n = (long)s.n, np = (n + kPacketSize - 1) / kPacketSize;
        std::vector<float> t1(n), tp(n), te(n);
        const auto accept = [](int) { return AcceptAll{}; };
        auto pass_one = [&](float* tout) {
            const double t0 = wall_s();
#pragma omp parallel for schedule(dynamic, 1024)
            for (long i = 0; i < n; ++i) {
                Ray r{{s.o[3 * i], s.o[3 * i + 1], s.o[3 * i + 2]}, {s.d[3 * i], s.d[3 * i + 1], s.d[3 * i + 2]}, s.tmax[i]};
                Hit h;
                tout[i] = any ? (bvh_any(view, leaf, r) ? 0.f : kInf) : (bvh_closest(view, leaf, r, &h) ? h.t : kInf);
            }
            return wall_s() - t0;
        };
        auto pass_packet = [&](float* tout) {
            const double t0 = wall_s();
#pragma omp parallel for schedule(dynamic, 128)
            for (long q = 0; q < np; ++q) {
                RayPacket pk;
                pk.valid = 0;
                for (int k = 0; k < kPacketSize; ++k) {
                    const long i = std::min(kPacketSize * q + k, n - 1);
                    pk.set(k, Ray{{s.o[3 * i], s.o[3 * i + 1], s.o[3 * i + 2]}, {s.d[3 * i], s.d[3 * i + 1], s.d[3 * i + 2]}, s.tmax[i]});
                    if (kPacketSize * q + k >= n) pk.valid &= ~(1u << k);
                }
                Hit hits[kPacketSize];
                const u32 f = any ? bvh_any_packet(view, leaf, pk, accept) : bvh_closest_packet(view, leaf, pk, hits, accept);
                for (int k = 0; k < kPacketSize && kPacketSize * q + k < n; ++k)
                    tout[kPacketSize * q + k] = (f >> k) & 1u ? (any ? 0.f : hits[k].t) : kInf;
            }
            return wall_s() - t0;
        };
        auto pass_embree8 = [&](RTCScene scene, float* tout) {
            const double t0 = wall_s();
#pragma omp parallel for schedule(dynamic, 128)
            for (long q = 0; q < np; ++q) embree_packet8(scene, s.o.data(), s.d.data(), s.tmax.data(), n, q, any, tout + 8 * q);
            return wall_s() - t0;
        };
        const double tw = std::max({pass_one(t1.data()), pass_packet(tp.data()), pass_embree8(em, te.data()), 1e-6});
        const int k = std::max(1, (int)std::ceil(min_s / tw));
        std::vector<double> r1, rp, rm, rh, qm, qh;
        for (int r = 0; r < rounds; ++r) {
            double a = 0, b = 0, c = 0, d = 0;
            for (int j = 0; j < k; ++j) a += pass_one(t1.data());
            for (int j = 0; j < k; ++j) b += pass_packet(tp.data());
            for (int j = 0; j < k; ++j) c += pass_embree8(em, te.data());
            for (int j = 0; j < k; ++j) d += pass_embree8(eh, te.data());
            r1.push_back(n * k / a / 1e6); rp.push_back(n * k / b / 1e6); rm.push_back(n * k / c / 1e6);
            rh.push_back(n * k / d / 1e6); qm.push_back(c / b); qh.push_back(d / b);
        }
        long differ = 0, differ_e = 0;
        double worst = 0;
        for (long i = 0; i < n; ++i) {
            differ += t1[i] != tp[i];
            if (t1[i] != tp[i]) worst = std::max(worst, (t1[i] < kInf && tp[i] < kInf) ? std::fabs(t1[i] - tp[i]) / t1[i] : 1.0);
            differ_e += (tp[i] < kInf) != (te[i] < kInf) || (tp[i] < kInf && std::fabs(tp[i] - te[i]) > 1e-3f * std::max(1.f, std::fabs(te[i])));
        }
        printf("  %-10s %-7s %8ld rays in packets of %d: ours one-ray %6.2f MRays/s, packets %6.2f; Embree 8-packets medium %6.2f, high %6.2f; "
               "ours/Embree medium %.2f [%.2f-%.2f], high %.2f [%.2f-%.2f]; %ld rays differ from our one-ray hits (by at most %.1e of t), %ld from Embree's%s\n",
               s.name.c_str(), any ? "any" : "closest", n, kPacketSize, median(r1), median(rp), median(rm), median(rh), median(qm),
               *std::min_element(qm.begin(), qm.end()), *std::max_element(qm.begin(), qm.end()), median(qh),
               *std::min_element(qh.begin(), qh.end()), *std::max_element(qh.begin(), qh.end()), differ, worst, differ_e,
               differ_e > n / 1000 ? "  (more than 0.1%)" : "");
    }
    rtcReleaseScene(em); rtcReleaseScene(eh);
    rtcReleaseDevice(dev);
    return 0;
}
