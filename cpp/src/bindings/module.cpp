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
        .def("set_scene", &Renderer::set_scene, "positions"_a, "normals"_a.none(), "uvs"_a.none(), "indices"_a,
             "tri_material"_a, "tri_light"_a, "materials"_a, "components"_a, "textures"_a, "texels"_a, "lights"_a, "light_tris"_a,
             "shapes"_a.none() = nb::none(), "shape_data"_a.none() = nb::none(), "light_selection"_a = "uniform",
             "threads"_a = 0)
        .def("set_bvh_max_depth", &Renderer::set_bvh_max_depth, "depth"_a)
        .def("set_bvh_options", &Renderer::set_bvh_options, "builder"_a = "binned", "update"_a = "auto",
             "refit_limit"_a = 1.3f, "device"_a = "cpu", "ploc_radius"_a = 8, "morton_bits"_a = 60)
        .def("set_dirty", &Renderer::set_dirty)
        .def("upload_plan", &Renderer::upload_plan)
        .def("mark_uploaded", &Renderer::mark_uploaded,
             "Test hook: act as if the device copy were now current (what a successful CUDA upload does)")
        .def("set_camera", &Renderer::set_camera, "to_world"_a, "tan_half_x"_a, "tan_half_y"_a, "width"_a, "height"_a,
             "filter"_a = "box", "radius"_a = 0.5f, "stddev"_a = 0.5f)
        .def("reset", &Renderer::reset)
        .def("render_pass", &Renderer::render_pass, "spp"_a, "seed"_a, "max_depth"_a, "rr_depth"_a, "threads"_a = 0,
             "device"_a = "cpu", "path_flags"_a = 0u, "integrator"_a = "path", "light_length"_a = -1,
             "eye_length"_a = -1, "mis"_a = "power", "strategy"_a.none() = nb::none(), "aovs"_a = false,
             "sampler"_a = "independent")
        .def("aovs", &Renderer::aovs)
        .def("sample_light_emission", &Renderer::sample_light_emission)
        .def("light_emission_pdf", &Renderer::light_emission_pdf)
        .def("light_emission_pdf_pos", &Renderer::light_emission_pdf_pos_at, "k"_a, "p"_a, "n"_a)
        .def("bdpt_mis_check", &Renderer::bdpt_mis_check, "n"_a, "k"_a, "seed"_a = 0, "light_length"_a = -1,
             "eye_length"_a = -1, "mis"_a = "power")
        .def("image", &Renderer::image)
        .def("variance", &Renderer::variance)
        .def_prop_ro("spp", &Renderer::spp)
        .def("intersect", &Renderer::intersect)
        .def("set_traversal", &Renderer::set_traversal, "traversal"_a, "device"_a = "cpu")
        .def("trace_test", &Renderer::trace_test, "o"_a, "d"_a, "tmax"_a, "traversal"_a, "stack"_a)
        .def("cwbvh_arrays", &Renderer::cwbvh_arrays, "threads"_a = 0)
        .def("occluded", &Renderer::occluded)
        .def("surfaces", &Renderer::surfaces)
        .def("tangents", &Renderer::tangents)
        .def("bvh_arrays", &Renderer::bvh_arrays)
        .def("wide_arrays", &Renderer::wide_arrays,
             "The wide tree traversal uses as uint32 bits: nodes (W, 64), blocks (B, 40), src (8 W) (downloaded if kept on a device)")
        .def("sample_lights", &Renderer::sample_lights)
        .def("light_pdfs_along", &Renderer::light_pdfs_along)
        .def("light_samples", &Renderer::light_samples, "x"_a, "u"_a, "k"_a = -1)
        .def("light_pdfs", &Renderer::light_pdfs, "k"_a, "x"_a, "p"_a, "n"_a, "w"_a, "all_lights"_a = false)
        .def("environment", &Renderer::environment);
}

void bind_testing_bvh(nb::module_& m);
void bind_testing_bsdf(nb::module_& m);
void bind_testing(nb::module_& m) {
    bind_testing_bvh(m);
    bind_testing_bsdf(m);
}

}  // namespace hg::bind

NB_MODULE(_core, m) {
    using namespace hg;
    using namespace hg::bind;
    m.doc() = "hybridgi C++ core: BVH, kernels, backends";
    m.def("cuda_available", &cuda_available, "True if this build contains the CUDA backend");
    m.def("cuda_device_count", []() { char err[256] = {0}; int n = cuda_device_count(err, sizeof err); return nb::make_tuple(n, std::string(err)); });
    m.def("default_threads", []() { return omp_get_max_threads(); });
    bind_records(m);
    bind_renderer(m);
    bind_testing(m);
}
