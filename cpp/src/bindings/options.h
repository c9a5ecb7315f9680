// Host only: the renderer's named options, one table each (name -> value). The core looks a name up
// here and refuses an unknown one (never a fallback); record_layouts()["options"] exports the same
// tables, and Python checks user input against them first, naming the file or field
// (docs/contributing.md, "Where input is checked").
#pragma once
#include <string>

#include "bindings/common.h"
#include "hybridgi/core/records.h"
#include "hybridgi/core/sampler.h"
#include "hybridgi/integrators/common.h"

namespace hg::bind {

struct OptionName {
    const char* name;
    u32 value;
};

inline constexpr OptionName kFilterOptions[] = {{"box", kFilterBox}, {"tent", kFilterTent}, {"gaussian", kFilterGaussian}};
inline constexpr OptionName kMisOptions[] = {{"power", 0u}, {"balance", (u32)kBdptBalance}};  // the path_flags bit
inline constexpr OptionName kSamplerOptions[] = {{"independent", kSamplerIndependent}, {"sobol", kSamplerSobol}};
inline constexpr OptionName kLightSelectionOptions[] = {{"uniform", 0u}, {"power", 1u}};
// The selection and the BVH's options keep their names in the renderer (bvh/build.h takes the builder's);
// their values only number them.
inline constexpr OptionName kBvhBuilderOptions[] = {{"binned", 0u}, {"ploc", 1u}, {"sbvh", 2u}};
inline constexpr OptionName kBvhUpdateOptions[] = {{"auto", 0u}, {"refit", 1u}, {"rebuild", 2u}};
inline constexpr OptionName kTraversalOptions[] = {{"wide", 0u}, {"cwbvh", 1u}};

// The value of `name` in `table`, or an error: "<what> must be one of 'a', 'b', got 'x'".
template <size_t N>
u32 option_value(const OptionName (&table)[N], const std::string& name, const char* what) {
    std::string names;
    for (size_t i = 0; i < N; ++i) {
        if (name == table[i].name) return table[i].value;
        names += std::string(i ? ", '" : "'") + table[i].name + "'";
    }
    throw std::invalid_argument(std::string(what) + " must be one of " + names + ", got '" + name + "'");
}

}  // namespace hg::bind
