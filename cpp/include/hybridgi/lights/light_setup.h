// Host only (std::vector, exceptions): what a light type's static setup() gets and gives when
// Renderer::set_scene prepares the lights (renderer/light_setup.cpp dispatches to the type's own
// file through the registry). Each light file defines its setup() under #if !HG_DEVICE_CODE:
// the core-filled (H) fields of its payload (areas, table offsets and sizes), CDF tables appended to
// out->cdf, whether light sampling may pick it, and its power (W, R + G + B), which
// power-proportional light selection uses. Never included by kernel code.
#pragma once
#include <stdexcept>
#include <string>
#include <vector>

#include "../core/records.h"
#include "../textures/texture.h"

namespace hg {

// What the lights' setup reads from the scene.
struct LightSetupInputs {
    const Vec3f* positions;
    const u32* indices;
    const u32* tri_material;  // 0xffffffff: a freed triangle slot
    size_t num_tris;
    const u32* light_tris;
    size_t num_light_tris;
    const ShapeRecord* shapes;  // with the core's fields filled
    size_t num_shapes;
    const float* shape_data;
    TextureView textures;
    float scene_radius;  // of the scene's bounding sphere: infinite lights' power enters it
};

// What it makes: CDF tables (pooled, each light's at its cdf_offset), powers,
// sampling flags and the environment light (-1: none).
struct LightSetup {
    std::vector<float> cdf;
    std::vector<double> power;
    std::vector<char> samplable;
    i32 env_light = -1;
};

// CDF of the weights w (w.size() + 1 entries, last exactly 1; uniform if all are 0).
inline std::vector<float> normalized_cdf(const std::vector<double>& w) {
    std::vector<float> cdf(w.size() + 1, 0.f);
    double total = 0; for (double x : w) total += x;
    double acc = 0;
    for (size_t i = 0; i < w.size(); ++i) { acc += w[i]; cdf[i + 1] = total > 0 ? (float)(acc / total) : (float)(i + 1) / w.size(); }
    if (!w.empty()) cdf.back() = 1.f;
    return cdf;
}

inline std::string light_name(u32 k) { return "light " + std::to_string(k); }

// Records that would make a kernel read out of range are refused (std::invalid_argument).
inline void light_require(bool ok, const std::string& msg) {
    if (!ok) throw std::invalid_argument(msg);
}

// R + G + B of a surface emitter's radiance for its power: with a radiance texture, the
// factor times the texture's mean texel (times its scale): the power of a texture that
// covers the surface's uv square once; documented in docs/lights.md.
inline double emitter_radiance_sum(const float (&radiance)[3], i32 texture, const TextureView& tv, u32 k) {
    if (texture < 0) return radiance[0] + radiance[1] + radiance[2];
    light_require((u32)texture < tv.count, light_name(k) + ": emitter radiance texture index out of range");
    const TextureRecord& t = tv.records[texture];
    double m[3] = {0, 0, 0};
    const u64 n = (u64)t.width * t.height;
    for (u64 i = 0; i < n; ++i)
        for (int c = 0; c < 3; ++c) m[c] += tv.texels[t.offset + 4 * i + c];
    double sum = 0;
    for (int c = 0; c < 3; ++c) sum += (double)radiance[c] * t.scale[c] * (n ? m[c] / n : 0.0);
    return sum;
}

inline void claim_environment(u32 k, LightSetup* out) {
    light_require(out->env_light < 0, "only one environment light (constant, envmap or sky) is supported");
    out->env_light = (i32)k;
}

// R + G + B of an RGB payload field (radiance, intensity or irradiance, by type), summed in float.
inline float rgb_sum(const float (&v)[3]) { return v[0] + v[1] + v[2]; }

}  // namespace hg
