// nanobind module hybridgi._core: the boundary between the Python host side
// (scene graph, storages) and the C++ core (device data, BVH, kernels).
// Arrays arrive as NumPy views and are used without copying on the CPU.
// The parts: records.cpp (record layouts), renderer/ (the Renderer), testing_*.cpp (test hooks).
#include <omp.h>
#include "bindings/common.h"
#include "renderer/renderer.h"

namespace hg::bind {

using namespace nb::literals;

void bind_renderer(nb::module_& m) {
    nb::class_<Renderer>(m, "Renderer")
        .def(nb::init<>())
        .def("set_scene", &Renderer::set_scene, "arrays"_a, "light_selection"_a = "uniform", "threads"_a = 0)
        .def("set_bvh_options", &Renderer::set_bvh_options, "builder"_a = "binned", "update"_a = "auto",
             "refit_limit"_a = 1.3f, "device"_a = "cpu", "ploc_radius"_a = 8, "morton_bits"_a = 60)
        .def("set_dirty", &Renderer::set_dirty)
        .def("upload_plan", &Renderer::upload_plan)
        .def("set_camera", &Renderer::set_camera, "to_world"_a, "tan_half_x"_a, "tan_half_y"_a, "width"_a, "height"_a,
             "filter"_a = "box", "radius"_a = 0.5f, "stddev"_a = 0.5f)
        .def("reset", &Renderer::reset)
        .def("render_pass", &Renderer::render_pass, "settings"_a)
        .def("aovs", &Renderer::aovs)
        .def("image", &Renderer::image)
        .def("variance", &Renderer::variance)
        .def("film_sums", &Renderer::film_sums)
        .def("set_film_sums", &Renderer::set_film_sums, "sum_hi"_a, "sum_lo"_a, "sumsq"_a, "count"_a, "spp"_a)
        .def_prop_ro("spp", &Renderer::spp)
        .def_prop_ro("aov_spp", &Renderer::aov_spp)
        .def("intersect", &Renderer::intersect, "o"_a, "d"_a, "tmax"_a, "coherent"_a = false)
        .def("set_traversal", &Renderer::set_traversal, "traversal"_a, "device"_a = "cpu")
        .def("occluded", &Renderer::occluded, "o"_a, "d"_a, "tmax"_a, "coherent"_a = false)
        .def("set_memory_limit", &Renderer::set_memory_limit, "bytes"_a)
        .def("memory", &Renderer::memory);
}

void bind_testing_bvh(nb::module_& t);
void bind_testing_lights(nb::module_& t);
void bind_testing_bsdf(nb::module_& t);
void bind_testing_media(nb::module_& t);
// Test hooks live apart from the API: _core.testing. Hooks that read a
// renderer's state take it first (testing.surfaces(renderer, o, d, tmax)).
void bind_testing(nb::module_& m) {
    nb::module_ t = m.def_submodule("testing", "test and benchmark hooks into the core (not API)");
    bind_testing_bvh(t);
    bind_testing_lights(t);
    bind_testing_bsdf(t);
    bind_testing_media(t);
    t.def("inject_invalid", [](Renderer& r, u32 period) { r.set_inject_invalid(period); }, "renderer"_a, "period"_a,
          "every period-th sample of later passes becomes NaN, Inf or negative (0: off): the invalid-sample counter's "
          "negative control");
    t.def("set_available_memory", [](Renderer& r, long long bytes) { r.set_available_memory(bytes); }, "renderer"_a,
          "bytes"_a, "the free host memory this renderer's memory budget sees (-1: MemAvailable again)");
    t.def("host_memory_available", []() -> nb::object {
        const HostMemory m = host_memory_available();
        if (!m.known) return nb::none();
        return nb::make_tuple(m.bytes, std::string(m.source));
    }, "what the memory budget reads as free host memory: (bytes, source) or None");
}

}  // namespace hg::bind

NB_MODULE(_core, m) {
    using namespace hg;
    using namespace hg::bind;
    m.doc() = "hybridgi C++ core: BVH, kernels, backends";
    m.def("cuda_available", &cuda_available, "True if this build contains the CUDA backend");
    m.def("cuda_device_count", []() { char err[256] = {0}; int n = cuda_device_count(err, sizeof err); return nb::make_tuple(n, std::string(err)); });
    m.def("default_threads", []() { return omp_get_max_threads(); });
    nb::exception<MemoryLimitError>(m, "MemoryLimitError", PyExc_MemoryError);
    bind_records(m);
    bind_renderer(m);
    bind_testing(m);
}
