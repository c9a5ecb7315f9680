// Embree 3 helpers of the C++ harnesses. The one scene both build (bench/build_harness.cpp, bench/bvh_harness.cpp): the
// ray file's triangles as one shared-buffer triangle geometry at build quality q, committed. The caller
// releases it. pos must have 16 bytes after the last vertex (Embree reads them).
#pragma once
#include <embree3/rtcore.h>

inline RTCScene embree_triangle_scene(RTCDevice dev, const float* pos, unsigned long long nv, const unsigned* idx,
                                      unsigned long long nt, RTCBuildQuality q) {
    RTCScene scene = rtcNewScene(dev);
    rtcSetSceneBuildQuality(scene, q);
    RTCGeometry g = rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_TRIANGLE);
    rtcSetGeometryBuildQuality(g, q);
    rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, pos, 0, 12, nv);
    rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, idx, 0, 12, nt);
    rtcCommitGeometry(g);
    rtcAttachGeometry(scene, g);
    rtcReleaseGeometry(g);
    rtcCommitScene(scene);
    return scene;
}

// Packet q of 8 consecutive rays (fewer at the end of n) through rtcIntersect8 / rtcOccluded8 with the
// coherent hint, as Embree's packet tutorials call them. out[k] (k < 8, rays that exist): the hit
// distance, or +inf for none; any-hit queries give 0 for occluded. Returns how many hit.
inline long embree_packet8(RTCScene scene, const float* O, const float* D, const float* T, long n, long q, bool any,
                           float* out) {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    alignas(32) int valid[8];
    alignas(32) RTCRayHit8 rh;
    for (int k = 0; k < 8; ++k) {
        const long i = 8 * q + k < n ? 8 * q + k : n - 1;
        valid[k] = 8 * q + k < n ? -1 : 0;
        rh.ray.org_x[k] = O[3 * i]; rh.ray.org_y[k] = O[3 * i + 1]; rh.ray.org_z[k] = O[3 * i + 2];
        rh.ray.dir_x[k] = D[3 * i]; rh.ray.dir_y[k] = D[3 * i + 1]; rh.ray.dir_z[k] = D[3 * i + 2];
        rh.ray.tnear[k] = 0.f; rh.ray.tfar[k] = T[i]; rh.ray.time[k] = 0.f;
        rh.ray.mask[k] = ~0u; rh.ray.id[k] = 0; rh.ray.flags[k] = 0;
        rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
        rh.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
    }
    if (any) rtcOccluded8(valid, scene, &ctx, &rh.ray);
    else rtcIntersect8(valid, scene, &ctx, &rh);
    long hits = 0;
    for (int k = 0; k < 8 && 8 * q + k < n; ++k) {
        const bool h = any ? rh.ray.tfar[k] < 0.f : rh.hit.geomID[k] != RTC_INVALID_GEOMETRY_ID;
        hits += h;
        out[k] = !h ? __builtin_inff() : any ? 0.f : rh.ray.tfar[k];
    }
    return hits;
}
