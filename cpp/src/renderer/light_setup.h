// Host-side light setup, run by Renderer::set_scene: per light its core-filled
// fields (area, CDF tables, table sizes), its power (what power-proportional
// light selection uses, W as R + G + B) and whether light sampling may pick it.
// One function per light type (light_setup.cpp), chosen by setup_light.
#pragma once
#include <string>
#include <vector>

#include "hybridgi/core/records.h"
#include "hybridgi/textures/texture.h"

namespace hg::bind {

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

// Fills lights[k]'s core fields and `out` for every light (throws
// std::invalid_argument on records that would read out of range).
void setup_lights(std::vector<LightRecord>& lights, const LightSetupInputs& in, LightSetup* out);

// p_L(k), light choice (eq. 7): "uniform" or "power"; unsamplable lights get weight 0.
std::vector<float> light_selection_cdf(const LightSetup& setup, const std::string& selection);

// CDF of the weights w (w.size() + 1 entries, last exactly 1; uniform if all are 0).
std::vector<float> normalized_cdf(const std::vector<double>& w);

}  // namespace hg::bind
