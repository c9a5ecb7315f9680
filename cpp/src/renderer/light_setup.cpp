// Light setup on the host: every light type's own setup() (lights/<type>.h), through the registry.
#include "renderer/light_setup.h"

#include <stdexcept>

#include "bindings/common.h"
#include "bindings/options.h"
#include "hybridgi/lights/light.h"

namespace hg::bind {

void setup_lights(std::vector<LightRecord>& lights, const LightSetupInputs& in, LightSetup* out) {
    const size_t L = lights.size();
    out->cdf.clear();
    out->power.assign(L, 0.0);
    out->samplable.assign(L, 1);
    out->env_light = -1;
    for (size_t k = 0; k < L; ++k) {
        LightRecord& l = lights[k];
        require(l.type < kLightTypeCount, light_name((u32)k) + ": unknown type");
        out->power[k] = dispatch<kLightTypeCount>(l.type, [&](auto t) {
            return LightOf<decltype(t)::value>::type::setup(l, (u32)k, in, out);
        });
    }
}

std::vector<float> light_selection_cdf(const LightSetup& setup, const std::string& selection) {
    option_value(kLightSelectionOptions, selection, "light_selection");  // Python: Integrator, Session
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
