// Host-side light setup, run by Renderer::set_scene: each light type's own static setup() (in
// its file under cpp/include/hybridgi/lights/, interface in lights/light_setup.h), dispatched
// through the light registry, then the light choice p_L(k).
#pragma once
#include <string>
#include <vector>

#include "hybridgi/lights/light_setup.h"

namespace hg::bind {

// Fills lights[k]'s core fields and `out` for every light (throws
// std::invalid_argument on records that would read out of range).
void setup_lights(std::vector<LightRecord>& lights, const LightSetupInputs& in, LightSetup* out);

// p_L(k), light choice (eq. 7): "uniform" or "power"; unsamplable lights get weight 0.
std::vector<float> light_selection_cdf(const LightSetup& setup, const std::string& selection);

}  // namespace hg::bind
