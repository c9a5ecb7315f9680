// Registration of the closed sets' types (BxDF components, lights, shapes, integrators, phase
// functions, media).
// A type's file says, once,
//     HG_REGISTER(component, kLambert, 0, "lambert", LambertComponent)
// cpp/tools/gen_registry.py (run by CMake) collects these lines into the set's enum, name table
// and include list (hybridgi/generated/<set>_types.h, <set>_list.h); the macro itself maps the
// tag to the struct for dispatch<N> (core/dispatch.h).
#pragma once
#include "device.h"

namespace hg {

struct TypeName {
    const char* name;
    u32 tag;
};

template <u32 Type> struct ComponentOf;   // bsdfs/
template <u32 Type> struct LightOf;       // lights/
template <u32 Type> struct IntegratorOf;  // integrators/ (the megakernel ones; BDPT runs as stages)
struct NoShape;
template <u32 Type> struct ShapeOf { using type = NoShape; };  // shapes/
template <u32 Type> struct PhaseOf;       // phase/ (phase functions of media)
template <u32 Type> struct MediumOf;      // media/

#define HG_REGISTER_component(Tag, Struct) template <> struct ComponentOf<Tag> { using type = Struct; }
#define HG_REGISTER_light(Tag, Struct) template <> struct LightOf<Tag> { using type = Struct; }
#define HG_REGISTER_shape(Tag, Struct) template <> struct ShapeOf<Tag> { using type = Struct; }
#define HG_REGISTER_integrator(Tag, Struct) template <> struct IntegratorOf<Tag> { using type = Struct; }
#define HG_REGISTER_phase(Tag, Struct) template <> struct PhaseOf<Tag> { using type = Struct; }
#define HG_REGISTER_medium(Tag, Struct) template <> struct MediumOf<Tag> { using type = Struct; }
#define HG_REGISTER(Set, Tag, Number, Name, Struct) \
    static_assert(Tag == Number, "HG_REGISTER: tag and number disagree"); HG_REGISTER_##Set(Tag, Struct)

}  // namespace hg
