// Camera, film sums, the mean image, its variance and the AOVs.
#include "bindings/options.h"
#include "renderer/renderer.h"

namespace hg::bind {

void Renderer::set_camera(In<double> to_world, float tan_half_x, float tan_half_y, u32 width, u32 height,
                const std::string& filter, float radius, float stddev) {
    // Guards (Python's Camera reports these to users, naming the field): the film's allocation, a splat's
    // pixel loop (filter radius) and the Gaussian's division by stddev.
    require(to_world.ndim() == 2 && to_world.shape(0) == 4 && to_world.shape(1) == 4, "camera to_world: expected 4x4");
    require(width >= 1 && height >= 1 && width <= 16384 && height <= 16384, "camera size out of range");
    const u32 kind = option_value(kFilterOptions, filter, "filter");
    require(std::isfinite(radius) && radius > 0.f && radius <= 16.f, "filter radius must be in (0, 16] pixels");
    require(kind != kFilterGaussian || (std::isfinite(stddev) && stddev > 0.f), "gaussian filter stddev must be positive");
    // Memory: the film's sums, counts and readouts, checked before anything is allocated (memory_budget.cpp).
    const u64 np = (u64)width * height;
    reserve_memory(false, "a " + std::to_string(width) + "x" + std::to_string(height) + " film",
                   {{"film", mem_mul(np, kFilmBytesPerPixel)}, {"image readout", mem_mul(np, kReadoutBytesPerPixel)}, {"AOVs", 0}});
    for (int i = 0; i < 16; ++i) cam_.to_world[i] = (float)to_world.data()[i];
    cam_.tan_half_x = tan_half_x; cam_.tan_half_y = tan_half_y;
    cam_.width = width; cam_.height = height;
    cam_.filter = kind;
    cam_.filter_radius = kind == kFilterBox ? 0.5f : radius;
    cam_.filter_stddev = stddev;
    cam_.filter_norm = 1.f;
    if (cam_.filter == kFilterGaussian) {
        // Z_g = integral of g over [-r, r]; Z_f = Z_g - 2 r g(r).
        double s = stddev, r = radius;
        double zg = s * std::sqrt(2 * M_PI) * std::erf(r / (s * std::sqrt(2.0)));
        double zf = zg - 2 * r * std::exp(-r * r / (2 * s * s));
        cam_.filter_norm = (float)(zg / zf);
    }
    reset();
}

void Renderer::reset() {
    size_t np = (size_t)cam_.width * cam_.height;
    sum_.assign(3 * np, ExactSum{0, 0}); sumsq_.assign(3 * np, 0.0); rays_.assign(np, 0); count_.assign(np, 0); invalid_.assign(np, 0);
    spp_ = 0;
    aov_.clear(); prim_.clear(); aov_count_.clear(); aov_spp_ = 0;
}

nb::dict Renderer::aovs() const {
    require(aov_spp_ > 0, "no AOVs rendered yet (render a pass with aovs=True)");
    const size_t np = (size_t)cam_.width * cam_.height;
    std::vector<float> depth(np), normal(3 * np), albedo(3 * np);
    for (size_t i = 0; i < np; ++i) {
        const double n = aov_count_[i];  // (a pixel no pass with AOVs reached stays 0)
        if (n == 0) continue;
        depth[i] = (float)(aov_[kAovChannels * i + kAovDepth] / n);
        for (int c = 0; c < 3; ++c) {
            normal[3 * i + c] = (float)(aov_[kAovChannels * i + kAovNormal + c] / n);
            albedo[3 * i + c] = (float)(aov_[kAovChannels * i + kAovAlbedo + c] / n);
        }
    }
    std::vector<int32_t> prim(prim_), shape(np, -1);
    for (size_t i = 0; i < np; ++i)
        if (prim[i] != -1 && ((u32)prim[i] & kShapePrimBit)) { shape[i] = (int32_t)((u32)prim[i] & ~kShapePrimBit); prim[i] = -1; }
    nb::dict d;
    d["depth"] = make_array(std::move(depth), {cam_.height, cam_.width});
    d["normal"] = make_array(std::move(normal), {cam_.height, cam_.width, 3});
    d["albedo"] = make_array(std::move(albedo), {cam_.height, cam_.width, 3});
    d["prim_id"] = make_array(std::move(prim), {cam_.height, cam_.width});
    d["shape_id"] = make_array(std::move(shape), {cam_.height, cam_.width});
    return d;
}

Out<float> Renderer::image() const {
    size_t np = (size_t)cam_.width * cam_.height;
    std::vector<float> img(3 * np, 0.f);
    for (size_t i = 0; i < 3 * np; ++i)
        if (count_[i / 3] > 0) img[i] = (float)(exact_to_double(sum_[i]) / count_[i / 3]);
    return make_array(std::move(img), {cam_.height, cam_.width, 3});
}

nb::dict Renderer::film_sums() const {
    const size_t np = (size_t)cam_.width * cam_.height;
    std::vector<int64_t> hi(3 * np);
    std::vector<uint64_t> lo(3 * np);
    for (size_t i = 0; i < 3 * np; ++i) { hi[i] = sum_[i].hi; lo[i] = sum_[i].lo; }
    nb::dict d;
    d["sum_hi"] = make_array(std::move(hi), {cam_.height, cam_.width, 3});
    d["sum_lo"] = make_array(std::move(lo), {cam_.height, cam_.width, 3});
    d["sumsq"] = make_array(std::vector<double>(sumsq_), {cam_.height, cam_.width, 3});
    d["count"] = make_array(std::vector<u32>(count_), {cam_.height, cam_.width});
    d["spp"] = spp_;
    return d;
}

void Renderer::set_film_sums(In<int64_t> hi, In<uint64_t> lo, In<double> sumsq, In<uint32_t> count, u32 spp) {
    // Memory: every array must cover the camera's film exactly (Python names the file and field first).
    const size_t np = (size_t)cam_.width * cam_.height;
    require(cam_.width > 0, "no camera set");
    require(hi.size() == 3 * np && lo.size() == 3 * np && sumsq.size() == 3 * np && count.size() == np,
            "film sums: expected (" + std::to_string(cam_.height) + ", " + std::to_string(cam_.width) +
            ", 3) sums and (" + std::to_string(cam_.height) + ", " + std::to_string(cam_.width) + ") counts");
    for (size_t i = 0; i < 3 * np; ++i) { sum_[i] = ExactSum{lo.data()[i], hi.data()[i]}; sumsq_[i] = sumsq.data()[i]; }
    for (size_t i = 0; i < np; ++i) count_[i] = count.data()[i];
    spp_ = spp;
    aov_.clear(); prim_.clear(); aov_count_.clear(); aov_spp_ = 0;
}

Out<float> Renderer::variance() const {
    size_t np = (size_t)cam_.width * cam_.height;
    std::vector<float> v(3 * np, 0.f);
    for (size_t i = 0; i < 3 * np; ++i) {
        const double n = count_[i / 3];
        if (n < 2) continue;
        double m = exact_to_double(sum_[i]) / n;
        double var = (sumsq_[i] - n * m * m) / (n - 1.0);
        v[i] = (float)(std::max(var, 0.0) / n);
    }
    return make_array(std::move(v), {cam_.height, cam_.width, 3});
}

}  // namespace hg::bind
