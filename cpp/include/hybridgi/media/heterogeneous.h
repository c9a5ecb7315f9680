// A heterogeneous medium on a 3-D grid: sigma_t(x) = sigma_t * density(x) (one channel) or
// sigma_t * grid(x) per RGB channel, optional RGB albedo and emission grids (each at its own
// resolution, all filling the same unit cube, as Mitsuba's gridvolumes under one to_world), trilinear lookups of cell-centred values with clamped edges (Mitsuba 3's gridvolume),
// placed by an affine to_world (the record keeps its inverse, to_local, onto the unit cube).
// Outside the cube the medium is empty.
// Majorants: a coarse grid of bricks, each the max over the voxels whose values reach it, walked
// along the ray by a 3-D DDA (Amanatides & Woo 1987; pbrt-v4 §11.4.3 DDAMajorantIterator), so
// empty bricks cost one step and no collisions (issue #17: sparse smoke costs little).
#pragma once
#include "medium.h"

namespace hg {

enum HeterogeneousGrids : u32 {
    kMediumAlbedoGrid = 1u,    // albedo from the RGB grid at albedo_offset
    kMediumEmissionGrid = 2u,  // Le = emission * the RGB grid at emission_offset
};

#define HG_HETEROGENEOUS_MEDIUM_FIELDS(F, H)                                                       \
    F(float, sigma_t, 3)      /* RGB factor of the density grid, the user's scale folded in */     \
    F(float, albedo, 3)       /* constant albedo (unless kMediumAlbedoGrid) */                     \
    F(float, emission, 3)     /* RGB radiance factor (times the emission grid if there is one) */  \
    F(float, to_local, 12)    /* world -> the grids' unit cube, 3x4 row-major */                   \
    F(u32, grids, 1)          /* HeterogeneousGrids */                                             \
    F(u32, res, 3)            /* density grid resolution x, y, z */                                \
    F(u32, channels, 1)       /* density channels, 1 (density) or 3 (RGB sigma_t) */               \
    F(u32, density_offset, 1) /* grids in MediaView::data */                                       \
    F(u32, albedo_res, 3)                                                                          \
    F(u32, albedo_offset, 1)                                                                       \
    F(u32, emission_res, 3)                                                                        \
    F(u32, emission_offset, 1)                                                                     \
    F(u32, maj_res, 3)        /* majorant grid (bricks) resolution x, y, z */                      \
    F(u32, maj_offset, 1)
HG_MEDIUM_PAYLOAD(HeterogeneousPayload, HG_HETEROGENEOUS_MEDIUM_FIELDS);

// Trilinear lookup of channel c of a cell-centred (z, y, x, ch) grid at p in the unit cube.
HG_HD HG_INLINE float grid_lookup(const float* g, const u32 res[3], u32 ch, u32 c, Vec3f p) {
    int i0[3], i1[3];
    float f[3];
    for (int a = 0; a < 3; ++a) {
        int n = (int)res[a];
        float x = p[a] * (float)n - 0.5f, fl = floorf(x);
        f[a] = x - fl;
        int i = (int)fl;
        i0[a] = clamp(i, 0, n - 1);
        i1[a] = clamp(i + 1, 0, n - 1);
    }
    auto at = [&](int x, int y, int z) { return g[(((size_t)z * res[1] + y) * res[0] + x) * ch + c]; };
    float c00 = at(i0[0], i0[1], i0[2]) * (1.f - f[0]) + at(i1[0], i0[1], i0[2]) * f[0];
    float c10 = at(i0[0], i1[1], i0[2]) * (1.f - f[0]) + at(i1[0], i1[1], i0[2]) * f[0];
    float c01 = at(i0[0], i0[1], i1[2]) * (1.f - f[0]) + at(i1[0], i0[1], i1[2]) * f[0];
    float c11 = at(i0[0], i1[1], i1[2]) * (1.f - f[0]) + at(i1[0], i1[1], i1[2]) * f[0];
    float c0 = c00 * (1.f - f[1]) + c10 * f[1], c1 = c01 * (1.f - f[1]) + c11 * f[1];
    return c0 * (1.f - f[2]) + c1 * f[2];
}

HG_HD HG_INLINE Vec3f grid_lookup_rgb(const float* g, const u32 res[3], u32 ch, Vec3f p) {
    if (ch == 1) return vec3(grid_lookup(g, res, 1, 0, p));
    return {grid_lookup(g, res, ch, 0, p), grid_lookup(g, res, ch, 1, p), grid_lookup(g, res, ch, 2, p)};
}

// The bricks a ray crosses, in order: pbrt-v4's DDAMajorantIterator in the record's unit cube
// (affine, so the ray parameter t is the world one).
struct GridMajorants {
    float t_min, t_max;
    Vec3f sigma_t;
    const float* maj;
    u32 channels;
    int res[3], voxel[3], step[3], limit[3];
    float next_t[3], delta_t[3];

    HG_HD HG_INLINE Vec3f sigma_maj(int x, int y, int z) const {
        const float* b = maj + (((size_t)z * res[1] + y) * res[0] + x) * channels;
        return channels == 1 ? sigma_t * b[0] : sigma_t * Vec3f{b[0], b[1], b[2]};
    }
    HG_HD HG_INLINE bool next(MajorantSegment* s) {
        if (!(t_min < t_max)) return false;
        // the axis whose boundary the ray meets first (pbrt-v4's branch-free table, as compares)
        int a = next_t[0] < next_t[1] ? (next_t[0] < next_t[2] ? 0 : 2) : (next_t[1] < next_t[2] ? 1 : 2);
        float t_exit = minf(t_max, next_t[a]);
        s->t0 = t_min;
        s->t1 = t_exit;
        s->sigma_maj = sigma_maj(voxel[0], voxel[1], voxel[2]);
        t_min = t_exit;
        if (next_t[a] > t_max) {
            t_min = t_max;
        } else {
            voxel[a] += step[a];
            if (voxel[a] == limit[a]) t_min = t_max;
            next_t[a] += delta_t[a];
        }
        return true;
    }
};

struct HeterogeneousMedium {
    using Payload = HeterogeneousPayload;
    static constexpr bool kClosedForm = false;
    using Majorants = GridMajorants;

    HG_HD HG_INLINE static MediumProperties properties(const MediumRecord& mr, const float* data, Vec3f p_world) {
        const Payload m = medium_payload<Payload>(mr);
        Vec3f p = xform_point(m.to_local, p_world);
        MediumProperties mp{vec3(0.f), vec3(0.f), vec3(0.f)};
        // empty outside the cube; the tolerance keeps collisions on its faces (rounding of p) inside
        const float lo = -1e-5f, hi = 1.f + 1e-5f;
        if (!(p.x >= lo && p.x <= hi && p.y >= lo && p.y <= hi && p.z >= lo && p.z <= hi)) return mp;
        Vec3f st = Vec3f{m.sigma_t[0], m.sigma_t[1], m.sigma_t[2]} * grid_lookup_rgb(data + m.density_offset, m.res, m.channels, p);
        Vec3f a = (m.grids & kMediumAlbedoGrid) ? grid_lookup_rgb(data + m.albedo_offset, m.albedo_res, 3, p)
                                                 : Vec3f{m.albedo[0], m.albedo[1], m.albedo[2]};
        mp.sigma_s = st * a;
        mp.sigma_a = vmax(st - mp.sigma_s, vec3(0.f));
        if (mr.flags & kMediumEmissive) {
            mp.Le = {m.emission[0], m.emission[1], m.emission[2]};
            if (m.grids & kMediumEmissionGrid) mp.Le *= grid_lookup_rgb(data + m.emission_offset, m.emission_res, 3, p);
        }
        return mp;
    }

    HG_HD HG_INLINE static Majorants majorants(const MediumRecord& mr, const float* data, Ray ray) {
        const Payload m = medium_payload<Payload>(mr);
        GridMajorants it{};
        it.sigma_t = {m.sigma_t[0], m.sigma_t[1], m.sigma_t[2]};
        it.maj = data + m.maj_offset;
        it.channels = m.channels;
        Vec3f o = xform_point(m.to_local, ray.o), d = xform_vector(m.to_local, ray.d);
        // clip to the unit cube (slabs)
        float t0 = 0.f, t1 = ray.tmax;
        for (int a = 0; a < 3; ++a) {
            float inv = safe_rcp(d[a]);
            float ta = (0.f - o[a]) * inv, tb = (1.f - o[a]) * inv;
            t0 = maxf(t0, minf(ta, tb));
            t1 = minf(t1, maxf(ta, tb));
        }
        it.t_min = t0;
        it.t_max = t1;
        if (!(t0 < t1)) return it;  // misses the box: next() returns false at once
        for (int a = 0; a < 3; ++a) {
            int n = (int)m.maj_res[a];
            it.res[a] = n;
            float og = o[a] * (float)n, dg = d[a] * (float)n, pos = og + dg * t0;
            it.voxel[a] = clamp((int)floorf(pos), 0, n - 1);
            if (dg == 0.f) {
                it.next_t[a] = kInf;
                it.delta_t[a] = kInf;
                it.step[a] = 0;
                it.limit[a] = -2;
            } else if (dg > 0.f) {
                it.next_t[a] = t0 + ((float)(it.voxel[a] + 1) - pos) / dg;
                it.delta_t[a] = 1.f / dg;
                it.step[a] = 1;
                it.limit[a] = n;
            } else {
                it.next_t[a] = t0 + ((float)it.voxel[a] - pos) / dg;
                it.delta_t[a] = -1.f / dg;
                it.step[a] = -1;
                it.limit[a] = -1;
            }
        }
        return it;
    }
#if !HG_DEVICE_CODE
    static const char* check(const Payload& m, size_t data_size) {
        auto n = [](const u32 r[3]) { return (size_t)r[0] * r[1] * r[2]; };
        if (n(m.res) == 0 || n(m.maj_res) == 0) return "empty grid or majorant grid";
        if (m.channels != 1 && m.channels != 3) return "density channels must be 1 or 3";
        if ((size_t)m.density_offset + n(m.res) * m.channels > data_size) return "density grid outside the data";
        if ((size_t)m.maj_offset + n(m.maj_res) * m.channels > data_size) return "majorant grid outside the data";
        if (m.grids & kMediumAlbedoGrid) {
            if (n(m.albedo_res) == 0) return "empty albedo grid";
            if ((size_t)m.albedo_offset + n(m.albedo_res) * 3 > data_size) return "albedo grid outside the data";
        }
        if (m.grids & kMediumEmissionGrid) {
            if (n(m.emission_res) == 0) return "empty emission grid";
            if ((size_t)m.emission_offset + n(m.emission_res) * 3 > data_size) return "emission grid outside the data";
        }
        return nullptr;
    }
#endif
};
HG_REGISTER(medium, kMediumHeterogeneous, 1, "heterogeneous", HeterogeneousMedium);

}  // namespace hg
