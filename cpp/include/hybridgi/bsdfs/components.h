// Dispatch over the closed set of BxDF components (one file each).
#pragma once
#include <utility>
#include "../core/dispatch.h"
#include "hybridgi/generated/component_list.h"  // every file with an HG_REGISTER(component, ...) line

namespace hg {

template <u32... T> constexpr bool all_components(std::integer_sequence<u32, T...>) {
    return (BxdfComponent<typename ComponentOf<T>::type> && ...);
}
static_assert(all_components(std::make_integer_sequence<u32, kComponentTypeCount>{}),
              "a BxDF component lacks eval, pdf or sample (BxdfComponent, bsdfs/component.h)");

// Bit t set: component type t declares kReflectionOnly (its eval is zero for
// wi.z <= 0), so next-event estimation may skip lights wholly below the
// shading point's tangent plane (bsdf.h: material_reflection_only).
template <u32... T> constexpr u32 reflection_only_mask(std::integer_sequence<u32, T...>) {
    return ((requires { ComponentOf<T>::type::kReflectionOnly; } ? (1u << T) : 0u) | ...);
}
static_assert(kComponentTypeCount <= 32, "reflection_only_mask is a 32-bit mask");
constexpr u32 kReflectionOnlyComponents = reflection_only_mask(std::make_integer_sequence<u32, kComponentTypeCount>{});

struct Component {
    HG_HD HG_INLINE static Vec3f eval(const ComponentRecord& c, Vec3f wo, Vec3f wi) {
        return dispatch<kComponentTypeCount>(c.type, [&](auto t) { return ComponentOf<decltype(t)::value>::type::eval(c, wo, wi); });
    }
    HG_HD HG_INLINE static float pdf(const ComponentRecord& c, Vec3f wo, Vec3f wi) {
        return dispatch<kComponentTypeCount>(c.type, [&](auto t) { return ComponentOf<decltype(t)::value>::type::pdf(c, wo, wi); });
    }
    HG_HD HG_INLINE static ComponentSample sample(const ComponentRecord& c, Vec3f wo, Vec2f u, float uc) {
        return dispatch<kComponentTypeCount>(c.type, [&](auto t) { return ComponentOf<decltype(t)::value>::type::sample(c, wo, u, uc); });
    }
};

}  // namespace hg
