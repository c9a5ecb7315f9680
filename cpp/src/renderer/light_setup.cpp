// Light setup on the host, one function per light type (see light_setup.h).
// Each returns the light's power and may append CDF tables to out->cdf.
#include "renderer/light_setup.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "bindings/common.h"
#include "hybridgi/lights/light.h"
#include "hybridgi/shapes/shape.h"
#include "sky_setup.h"

namespace hg::bind {

std::vector<float> normalized_cdf(const std::vector<double>& w) {
    std::vector<float> cdf(w.size() + 1, 0.f);
    double total = 0; for (double x : w) total += x;
    double acc = 0;
    for (size_t i = 0; i < w.size(); ++i) { acc += w[i]; cdf[i + 1] = total > 0 ? (float)(acc / total) : (float)(i + 1) / w.size(); }
    if (!w.empty()) cdf.back() = 1.f;
    return cdf;
}

namespace {

// Integral of R + G + B of an environment map's radiance over the sphere, from the
// kernel's own lookup at S x S points per texel cell (about 4M lookups, S in [2, 64]:
// fine enough for nearest-filtered maps, whose texel edges do not fall on cell edges).
double envmap_integral(const LightRecord& l, const TextureView& tv) {
    SceneView s{};
    s.textures = tv;
    const u32 W = l.width, H = l.height;
    const u32 S = (u32)std::clamp(std::sqrt(4.0e6 / ((double)W * H)), 2.0, 64.0);
    double sum = 0;
    for (u32 y = 0; y < H; ++y)
        for (u32 a = 0; a < S; ++a) {
            float v = (y + (a + 0.5f) / S) / H;
            double row = 0;
            for (u32 x = 0; x < W; ++x)
                for (u32 b = 0; b < S; ++b) {
                    Vec3f L = EnvmapLight::radiance(s, l, EnvmapLight::to_world(l, EnvmapLight::local_dir((x + (b + 0.5f) / S) / W, v)));
                    row += L.x + L.y + L.z;
                }
            sum += row * std::sin(kPi * v);
        }
    return sum * (2 * kPi / (W * S)) * (kPi / (H * S));
}

std::string light_name(u32 k) { return "light " + std::to_string(k); }

void claim_environment(u32 k, LightSetup* out) {
    require(out->env_light < 0, "only one environment light (constant, envmap or sky) is supported");
    out->env_light = (i32)k;
}

// Area light on triangles: total area and the CDF over its triangles (p(y|k)).
double setup_area(LightRecord& l, u32 k, const LightSetupInputs& in, LightSetup* out) {
    require((size_t)l.tri_offset + l.tri_count <= in.num_light_tris && l.tri_count > 0, light_name(k) + ": triangle range out of bounds");
    const Vec3f* P = in.positions;
    const u32* I = in.indices;
    std::vector<double> areas(l.tri_count);
    double total = 0;
    for (u32 i = 0; i < l.tri_count; ++i) {
        u32 t = in.light_tris[l.tri_offset + i];
        require(t < in.num_tris && in.tri_material[t] != 0xffffffffu, light_name(k) + ": bad triangle index");
        areas[i] = triangle_area(P[I[3 * t]], P[I[3 * t + 1]], P[I[3 * t + 2]]);
        total += areas[i];
    }
    require(total > 0, light_name(k) + ": emitting mesh has zero area");
    l.area = (float)total;
    l.cdf_offset = (u32)out->cdf.size();
    auto c = normalized_cdf(areas);
    out->cdf.insert(out->cdf.end(), c.begin(), c.end());
    return total * (l.value[0] + l.value[1] + l.value[2]) * kPi * ((l.flags & kLightTwoSided) ? 2 : 1);
}

// Area light on a non-triangle shape.
double setup_shape(LightRecord& l, u32 k, const LightSetupInputs& in, LightSetup* out) {
    require(l.shape < in.num_shapes && in.shapes[l.shape].light == (i32)k, light_name(k) + ": shape index does not point back to this light");
    const ShapeRecord& r = in.shapes[l.shape];
    // World area: exact for similarities, |det|^(2/3)-scaled otherwise
    // (used only for the power-proportional light choice).
    l.area = shape_object_area(r, in.shape_data + r.data_offset) * std::pow(std::fabs(det3(r.to_world)), 2.f / 3.f);
    // Kinds without area sampling (quadrics, Bezier patches, isosurfaces, SDFs,
    // fractals) emit only where rays hit them: not selectable for light sampling
    // (selection weight 0, so their light-sampling density is 0 and MIS gives
    // the BSDF-sampled hit full weight). Power 0 for the same reason.
    out->samplable[k] = l.area > 0.f;
    return l.area * (l.value[0] + l.value[1] + l.value[2]) * kPi * ((l.flags & kLightTwoSided) ? 2 : 1);
}

double setup_point(LightRecord& l, u32, const LightSetupInputs&, LightSetup*) {
    return 4 * kPi * (l.value[0] + l.value[1] + l.value[2]);
}

double setup_spot(LightRecord& l, u32 k, const LightSetupInputs&, LightSetup*) {
    require(l.cutoff > 0.f && l.beam >= 0.f && l.beam <= l.cutoff, light_name(k) + ": spot angles out of range");
    // I times the falloff's solid angle: 2 pi (1 - (sin c - sin b) / (c - b)), linear falloff from b to c
    double c = l.cutoff, b = l.beam;
    double sa = c - b > 1e-6 ? 2 * kPi * (1 - (std::sin(c) - std::sin(b)) / (c - b)) : 2 * kPi * (1 - std::cos(c));
    return sa * (l.value[0] + l.value[1] + l.value[2]);
}

// Lat-long map: marginal CDF over rows, then one conditional CDF per row,
// weights = luminance * sin(theta).
double setup_envmap(LightRecord& l, u32 k, const LightSetupInputs& in, LightSetup* out) {
    claim_environment(k, out);
    require(l.texture < in.textures.count, light_name(k) + ": envmap texture index out of range");
    const TextureRecord& tr = in.textures.records[l.texture];
    l.width = tr.width; l.height = tr.height;
    std::vector<double> rows(tr.height), cond(tr.width);
    std::vector<std::vector<float>> conds(tr.height);
    double total = 0;
    for (u32 y = 0; y < tr.height; ++y) {
        double st = std::sin(kPi * (y + 0.5) / tr.height);
        double rs = 0;
        for (u32 x = 0; x < tr.width; ++x) {
            const float* px = in.textures.texels + tr.offset + 4 * ((u64)y * tr.width + x);
            cond[x] = (0.2126 * px[0] + 0.7152 * px[1] + 0.0722 * px[2]) * st + 1e-12;
            rs += cond[x];
        }
        conds[y] = normalized_cdf(cond);
        rows[y] = rs;
        total += rs;
    }
    auto marg = normalized_cdf(rows);
    l.cdf_offset = (u32)out->cdf.size();
    out->cdf.insert(out->cdf.end(), marg.begin(), marg.end());
    for (auto& c : conds) out->cdf.insert(out->cdf.end(), c.begin(), c.end());
    float r = in.scene_radius;
    return kPi * r * r * envmap_integral(l, in.textures);
}

double setup_sky(LightRecord& l, u32 k, const LightSetupInputs& in, LightSetup* out) {
    claim_environment(k, out);
    SkyBuild sb = build_sky_light(l, out->cdf, light_name(k) + " (sky)");
    return kPi * std::pow(in.scene_radius, 2) * (sb.sky_integral + sb.sun_integral);
}

double setup_constant(LightRecord& l, u32 k, const LightSetupInputs& in, LightSetup* out) {
    claim_environment(k, out);
    float r = in.scene_radius;
    return 4 * kPi * kPi * r * r * (l.value[0] + l.value[1] + l.value[2]);
}

// Directional: the power crossing the scene's bounding disk.
double setup_directional(LightRecord& l, u32, const LightSetupInputs& in, LightSetup*) {
    float r = in.scene_radius;
    return kPi * r * r * (l.value[0] + l.value[1] + l.value[2]);
}

double setup_light(LightRecord& l, u32 k, const LightSetupInputs& in, LightSetup* out) {
    switch (l.type) {
        case kLightArea: return setup_area(l, k, in, out);
        case kLightShape: return setup_shape(l, k, in, out);
        case kLightPoint: return setup_point(l, k, in, out);
        case kLightSpot: return setup_spot(l, k, in, out);
        case kLightEnvmap: return setup_envmap(l, k, in, out);
        case kLightSky: return setup_sky(l, k, in, out);
        case kLightConstant: return setup_constant(l, k, in, out);
        case kLightDirectional: return setup_directional(l, k, in, out);
    }
    throw std::invalid_argument(light_name(k) + ": unknown type");
}

}  // namespace

void setup_lights(std::vector<LightRecord>& lights, const LightSetupInputs& in, LightSetup* out) {
    const size_t L = lights.size();
    out->cdf.clear();
    out->power.assign(L, 0.0);
    out->samplable.assign(L, 1);
    out->env_light = -1;
    for (size_t k = 0; k < L; ++k) {
        require(lights[k].type < kLightTypeCount, light_name((u32)k) + ": unknown type");
        out->power[k] = setup_light(lights[k], (u32)k, in, out);
    }
}

std::vector<float> light_selection_cdf(const LightSetup& setup, const std::string& selection) {
    require(selection == "uniform" || selection == "power", "light_selection must be 'uniform' or 'power'");
    const size_t L = setup.power.size();
    std::vector<double> sel(L, 1.0);
    if (selection == "power") sel = setup.power;
    for (size_t k = 0; k < L; ++k)
        if (!setup.samplable[k]) sel[k] = 0.0;  // all zero: normalized_cdf falls back to uniform, and every sample fails
    std::vector<float> cdf = normalized_cdf(sel);
    if (cdf.size() < 2) cdf = {0.f, 1.f};
    return cdf;
}

}  // namespace hg::bind
