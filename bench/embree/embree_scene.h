// The one Embree 3 scene both C++ harnesses build (bench/build_harness.cpp, bench/bvh_harness.cpp): the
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
