// Embree 3 side of bench/suite.py: BVH build and traversal throughput on a ray file, with no Python in
// the timed loops. Build: g++ -O3 -march=native -fopenmp embree_rays.cpp -o embree_rays -lembree3
// (Debian's libembree-dev; suite.py compiles it on first use). Run:
// embree_rays RAYS.bin [repeats=3] [threads=2] [min_seconds=0.25]
//
// Ray file (little-endian, written by bench/raysets.py, format documented there):
//   char magic[8] = "HGRAYS01"; u64 nverts; u64 ntris; u32 nsets; u32 reserved
//   f32 positions[nverts][3]; u32 indices[ntris][3]
//   per set: char name[16] (NUL-padded); u32 flags (1: coherent, also time 8-ray packets;
//            2: any-hit query, else closest hit); u32 reserved; u64 nrays;
//            f32 origins[n][3]; f32 directions[n][3]; f32 tmax[n]
// Output: one JSON line: build ms at RTC_BUILD_QUALITY_MEDIUM and HIGH (median of `repeats` builds), and per
// set and quality the MRays/s of rtcIntersect1/rtcOccluded1 and (coherent sets) rtcIntersect8/rtcOccluded8,
// each the median of `repeats` timed samples (each >= min_seconds of passes) after one warm-up, and the hit fraction (a check that both
// renderers traced the same thing).
#include <embree3/rtcore.h>
#include <omp.h>
#include "embree_scene.h"

#include <algorithm>
#include <cmath>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

namespace {

struct RaySet {
    std::string name;
    uint32_t flags = 0;
    uint64_t n = 0;
    std::vector<float> o, d, tmax;
};

[[noreturn]] void fail(const char* what, const char* file) {
    std::fprintf(stderr, "embree_rays: %s: %s\n", file, what);
    std::exit(2);
}

template <class T>
void read(FILE* f, T* p, size_t n, const char* file) {
    if (n && std::fread(p, sizeof(T), n, f) != n) fail("file ends early (truncated or not a HGRAYS01 file)", file);
}

double now_s() {
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    const size_t m = v.size() / 2;
    return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

// Vertex buffer with the 16-byte read-past slack Embree asks of shared buffers (rtcSetSharedGeometryBuffer).
struct Mesh {
    std::vector<float> pos;
    std::vector<uint32_t> idx;
    uint64_t nverts = 0, ntris = 0;
};

RTCScene build(RTCDevice dev, const Mesh& m, RTCBuildQuality q) {
    RTCScene scene = rtcNewScene(dev);
    rtcSetSceneBuildQuality(scene, q);
    RTCGeometry g = rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_TRIANGLE);
    rtcSetGeometryBuildQuality(g, q);
    rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, m.pos.data(), 0, 12, m.nverts);
    rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, m.idx.data(), 0, 12, m.ntris);
    rtcCommitGeometry(g);
    rtcAttachGeometry(scene, g);
    rtcReleaseGeometry(g);
    rtcCommitScene(scene);
    return scene;
}

// One pass of a query over all rays; returns (seconds, hits).
std::pair<double, long> run_single(RTCScene scene, const RaySet& s, bool any) {
    const long n = (long)s.n;
    long hits = 0;
    const float *O = s.o.data(), *D = s.d.data(), *T = s.tmax.data();
    const double t0 = now_s();
#pragma omp parallel for schedule(dynamic, 1024) reduction(+ : hits)
    for (long i = 0; i < n; ++i) {
        RTCIntersectContext ctx;
        rtcInitIntersectContext(&ctx);
        RTCRayHit rh;
        rh.ray.org_x = O[3 * i]; rh.ray.org_y = O[3 * i + 1]; rh.ray.org_z = O[3 * i + 2];
        rh.ray.dir_x = D[3 * i]; rh.ray.dir_y = D[3 * i + 1]; rh.ray.dir_z = D[3 * i + 2];
        rh.ray.tnear = 0.f; rh.ray.tfar = T[i]; rh.ray.time = 0.f;
        rh.ray.mask = ~0u; rh.ray.id = 0; rh.ray.flags = 0;
        if (any) {
            rtcOccluded1(scene, &ctx, &rh.ray);
            hits += rh.ray.tfar < 0.f;  // Embree marks an occluded ray with tfar = -inf
        } else {
            rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
            rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
            rtcIntersect1(scene, &ctx, &rh);
            hits += rh.hit.geomID != RTC_INVALID_GEOMETRY_ID;
        }
    }
    return {now_s() - t0, hits};
}

// Packets of 8 consecutive rays (the ray file orders coherent sets so that neighbours are close: primary
// rays in 4x2 pixel tiles), the coherent-context hint set, as Embree's own packet tutorials do.
std::pair<double, long> run_packet8(RTCScene scene, const RaySet& s, bool any) {
    const long n = (long)s.n, np = (n + 7) / 8;
    long hits = 0;
    const double t0 = now_s();
#pragma omp parallel for schedule(dynamic, 128) reduction(+ : hits)
    for (long p = 0; p < np; ++p) {
        float out[8];
        hits += embree_packet8(scene, s.o.data(), s.d.data(), s.tmax.data(), n, p, any, out);
    }
    return {now_s() - t0, hits};
}

// Median MRays/s over `repeats` timed samples after one warm-up pass, and the hit fraction. A sample runs
// as many passes as the warm-up says fill `min_s` seconds: on a busy machine a pass of a few ms is
// otherwise measured in scheduler time slices (suite.py's side does the same).
template <class F>
std::pair<double, double> timed(F&& pass, const RaySet& s, int repeats, double min_s) {
    const double tw = pass().first;
    const int k = std::max(1, (int)std::ceil(min_s / std::max(tw, 1e-6)));
    std::vector<double> rates;
    long hits = 0;
    for (int r = 0; r < repeats; ++r) {
        double t = 0;
        for (int j = 0; j < k; ++j) {
            auto [tj, h] = pass();
            t += tj;
            hits = h;
        }
        rates.push_back(double(s.n) * k / t / 1e6);
    }
    return {median(rates), s.n ? double(hits) / double(s.n) : 0.0};
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 2) {
        std::fprintf(stderr, "usage: embree_rays RAYS.bin [repeats=3] [threads=2] [min_seconds=0.25]\n");
        return 2;
    }
    const char* file = argv[1];
    const int repeats = argc > 2 ? std::max(1, std::atoi(argv[2])) : 3;
    const int threads = argc > 3 ? std::max(1, std::atoi(argv[3])) : 2;
    const double min_s = argc > 4 ? std::max(0.0, std::atof(argv[4])) : 0.25;
    FILE* f = std::fopen(file, "rb");
    if (!f) fail("cannot open", file);
    char magic[8];
    read(f, magic, 8, file);
    if (std::memcmp(magic, "HGRAYS01", 8) != 0) fail("not a HGRAYS01 ray file", file);
    Mesh m;
    uint32_t nsets = 0, reserved = 0;
    read(f, &m.nverts, 1, file);
    read(f, &m.ntris, 1, file);
    read(f, &nsets, 1, file);
    read(f, &reserved, 1, file);
    m.pos.resize(3 * m.nverts + 4);  // + 16 bytes of slack
    m.idx.resize(3 * m.ntris);
    read(f, m.pos.data(), 3 * m.nverts, file);
    read(f, m.idx.data(), 3 * m.ntris, file);
    for (uint64_t i = 0; i < 3 * m.ntris; ++i)
        if (m.idx[i] >= m.nverts) fail("triangle index out of range", file);
    std::vector<RaySet> sets(nsets);
    for (auto& s : sets) {
        char name[17] = {0};
        read(f, name, 16, file);
        s.name = name;
        read(f, &s.flags, 1, file);
        read(f, &reserved, 1, file);
        read(f, &s.n, 1, file);
        s.o.resize(3 * s.n); s.d.resize(3 * s.n); s.tmax.resize(s.n);
        read(f, s.o.data(), 3 * s.n, file);
        read(f, s.d.data(), 3 * s.n, file);
        read(f, s.tmax.data(), s.n, file);
    }
    std::fclose(f);

    omp_set_num_threads(threads);
    const std::string cfg = "threads=" + std::to_string(threads);
    RTCDevice dev = rtcNewDevice(cfg.c_str());
    if (!dev) fail("rtcNewDevice failed", file);

    std::printf("{\"embree\": \"%s\", \"threads\": %d, \"repeats\": %d, \"triangles\": %llu, \"ray8_native\": %lld",
                RTC_VERSION_STRING, threads, repeats, (unsigned long long)m.ntris,
                (long long)rtcGetDeviceProperty(dev, RTC_DEVICE_PROPERTY_NATIVE_RAY8_SUPPORTED));
    const struct { const char* name; RTCBuildQuality q; } qualities[] = {
        {"medium", RTC_BUILD_QUALITY_MEDIUM}, {"high", RTC_BUILD_QUALITY_HIGH}};
    std::string sets_json[2];
    for (int qi = 0; qi < 2; ++qi) {
        const auto& Q = qualities[qi];
        std::vector<double> ms;
        RTCScene scene = nullptr;
        for (int r = 0; r < repeats + 1; ++r) {  // the first build warms up the allocator and thread pool
            if (scene) rtcReleaseScene(scene);
            const double t0 = now_s();
            scene = build(dev, m, Q.q);
            if (r) ms.push_back((now_s() - t0) * 1e3);
        }
        std::printf(", \"build_ms_%s\": %.3f", Q.name, median(ms));
        std::string js;
        for (const auto& s : sets) {
            const bool any = s.flags & 2u;
            auto single = timed([&] { return run_single(scene, s, any); }, s, repeats, min_s);
            char buf[256];
            std::snprintf(buf, sizeof buf, "%s\"%s\": {\"query\": \"%s\", \"rays\": %llu, \"single_mrays\": %.4f, "
                          "\"hit_fraction\": %.6f", js.empty() ? "" : ", ", s.name.c_str(), any ? "any" : "closest",
                          (unsigned long long)s.n, single.first, single.second);
            js += buf;
            if (s.flags & 1u) {
                auto packet = timed([&] { return run_packet8(scene, s, any); }, s, repeats, min_s);
                std::snprintf(buf, sizeof buf, ", \"packet8_mrays\": %.4f, \"packet8_hit_fraction\": %.6f",
                              packet.first, packet.second);
                js += buf;
            }
            js += "}";
        }
        sets_json[qi] = js;
        rtcReleaseScene(scene);
    }
    std::printf(", \"sets_medium\": {%s}, \"sets_high\": {%s}}\n", sets_json[0].c_str(), sets_json[1].c_str());
    rtcReleaseDevice(dev);
    return 0;
}
