// A direct-volume-rendering medium (issue #17, DVR): a scalar grid (CT, MRI) looked up trilinearly
// (cell-centred, clamped, the unit cube under to_world as heterogeneous.h) and classified after
// interpolation through a baked transfer-function table (post-classification; Engel et al., Real-Time
// Volume Graphics 2006, §4.4): entry (r, g, b, opacity), interpolated linearly, gives
//   sigma_t = opacity (grey, per unit length), albedo = (r, g, b), Le = (r, g, b) * emission_scale.
// The grid holds the scalar normalised to [0, 1] over the data's [min, max] (scene/media/dvr.py), so the
// table spans it and window/level, presets and opacity scale change only the table and the majorants.
// Majorants: bricks as heterogeneous.h's, each the table's max opacity over the scalar range its
// voxels reach (computed on the host), walked by the same DDA, so transparent space costs no collision.
#pragma once
#include "heterogeneous.h"

namespace hg {

#define HG_DVR_MEDIUM_FIELDS(F, H)                                                                 \
    F(float, to_local, 12)      /* world -> the grid's unit cube, 3x4 row-major */                 \
    F(float, emission_scale, 3) /* Le = colour * emission_scale */                                 \
    F(u32, res, 3)              /* scalar grid resolution x, y, z */                               \
    F(u32, scalar_offset, 1)    /* the normalised scalars in MediaView::data */                    \
    F(u32, table_size, 1)       /* transfer-function entries (>= 2) */                             \
    F(u32, table_offset, 1)     /* the table: table_size x (r, g, b, opacity) */                   \
    F(u32, maj_res, 3)          /* majorant bricks x, y, z */                                      \
    F(u32, maj_offset, 1)
HG_MEDIUM_PAYLOAD(DvrPayload, HG_DVR_MEDIUM_FIELDS);

struct DvrSample {
    float opacity;
    Vec3f colour;
};

struct DvrMedium {
    using Payload = DvrPayload;
    static constexpr bool kClosedForm = false;
    using Majorants = GridMajorants;

    // The classified sample at world point p (opacity 0 outside the grid's cube).
    HG_HD HG_INLINE static DvrSample classify(const Payload& m, const float* data, Vec3f p_world) {
        Vec3f p = xform_point(m.to_local, p_world);
        const float lo = -1e-5f, hi = 1.f + 1e-5f;
        if (!(p.x >= lo && p.x <= hi && p.y >= lo && p.y <= hi && p.z >= lo && p.z <= hi)) return {0.f, vec3(0.f)};
        const float u = clamp(grid_lookup(data + m.scalar_offset, m.res, 1, 0, p), 0.f, 1.f);
        const u32 n = m.table_size;
        const float x = u * (float)(n - 1);
        const u32 i = (u32)minf(floorf(x), (float)(n - 2));
        const float f = x - (float)i;
        const float* a = data + m.table_offset + 4 * (size_t)i;
        const float* b = a + 4;
        DvrSample s;
        s.colour = Vec3f{a[0], a[1], a[2]} * (1.f - f) + Vec3f{b[0], b[1], b[2]} * f;
        s.opacity = a[3] * (1.f - f) + b[3] * f;
        return s;
    }

    HG_HD HG_INLINE static MediumProperties properties(const MediumRecord& mr, const float* data, Vec3f p_world) {
        const Payload m = medium_payload<Payload>(mr);
        const DvrSample s = classify(m, data, p_world);
        MediumProperties mp;
        mp.sigma_s = s.colour * s.opacity;
        mp.sigma_a = vmax(vec3(s.opacity) - mp.sigma_s, vec3(0.f));
        mp.Le = (mr.flags & kMediumEmissive) ? s.colour * Vec3f{m.emission_scale[0], m.emission_scale[1], m.emission_scale[2]}
                                             : vec3(0.f);
        return mp;
    }

    // The bricks along the ray: heterogeneous.h's DDA over a one-channel majorant grid of unit scale.
    HG_HD HG_INLINE static Majorants majorants(const MediumRecord& mr, const float* data, Ray ray) {
        const Payload m = medium_payload<Payload>(mr);
        HeterogeneousPayload h{};
        for (int i = 0; i < 12; ++i) h.to_local[i] = m.to_local[i];
        for (int a = 0; a < 3; ++a) {
            h.sigma_t[a] = 1.f;
            h.res[a] = m.res[a];
            h.maj_res[a] = m.maj_res[a];
        }
        h.channels = 1;
        h.maj_offset = m.maj_offset;
        MediumRecord tmp = mr;
        __builtin_memcpy(tmp.payload, &h, sizeof(h));
        return HeterogeneousMedium::majorants(tmp, data, ray);
    }

#if !HG_DEVICE_CODE
    static const char* check(const Payload& m, size_t data_size) {
        auto n = [](const u32 r[3]) { return (size_t)r[0] * r[1] * r[2]; };
        if (n(m.res) == 0 || n(m.maj_res) == 0) return "dvr: empty scalar grid or majorant grid";
        if (m.table_size < 2) return "dvr: the transfer-function table needs at least 2 entries";
        if ((size_t)m.scalar_offset + n(m.res) > data_size) return "dvr: scalar grid outside the data";
        if ((size_t)m.maj_offset + n(m.maj_res) > data_size) return "dvr: majorant grid outside the data";
        if ((size_t)m.table_offset + 4 * (size_t)m.table_size > data_size) return "dvr: transfer-function table outside the data";
        return nullptr;
    }
#endif
};
HG_REGISTER(medium, kMediumDvr, 2, "dvr", DvrMedium);

}  // namespace hg
