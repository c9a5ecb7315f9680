// Test hooks on BxDF components, BDPT's vertex sampling, the sample warps,
// sample generators and texture lookups (chi-square and exactness tests).
#include "bindings/common.h"
#include "bindings/options.h"
#include "hybridgi/bsdfs/components.h"
#include "hybridgi/core/sampler.h"
#include "hybridgi/core/sampling.h"
#include "hybridgi/integrators/bdpt.h"
#include "renderer/light_setup.h"

namespace hg::bind {

using namespace nb::literals;

namespace {

// BxDF component hooks for the chi-square and energy tests: one record, one
// wo, many samples.
// The record may be followed by its side data records (rough_plastic).
const ComponentRecord& component_of(const In<uint8_t>& rec) {
    require(rec.size() >= sizeof(ComponentRecord) && rec.size() % sizeof(ComponentRecord) == 0,
            "component record: expected a ComponentRecord (and its side data records)");
    const auto& c = *reinterpret_cast<const ComponentRecord*>(rec.data());
    require(c.type < kComponentTypeCount, "component record: unknown type");
    require(!(c.flags & kComponentResolved), "component record: kComponentResolved is for material_at's copies only");
    require(c.type != kRoughPlastic || (c.data >= 1 && (c.data + kRoughPlasticDataRecords) * sizeof(ComponentRecord) <= rec.size()),
            "component record: rough_plastic needs its side data records after it");
    return c;
}

nb::tuple component_sample(In<uint8_t> rec, In<float> wo_, In<float> u) {
    const ComponentRecord& c = component_of(rec);
    Vec3f wo = vec_of(wo_);
    require(u.ndim() == 2 && u.shape(1) == 3, "u: expected (N, 3)");
    size_t n = u.shape(0);
    std::vector<float> wi(3 * n), w(3 * n), pdf(n), eta(n);
    std::vector<uint8_t> valid(n), delta(n);
    const float* U = u.data();
    for (size_t i = 0; i < n; ++i) {
        ComponentSample cs = Component::sample(c, wo, {U[3 * i], U[3 * i + 1]}, U[3 * i + 2]);
        wi[3 * i] = cs.wi.x; wi[3 * i + 1] = cs.wi.y; wi[3 * i + 2] = cs.wi.z;
        w[3 * i] = cs.weight.x; w[3 * i + 1] = cs.weight.y; w[3 * i + 2] = cs.weight.z;
        pdf[i] = cs.pdf; eta[i] = cs.eta; valid[i] = cs.valid; delta[i] = cs.delta;
    }
    return nb::make_tuple(make_array(std::move(wi), {n, 3}), make_array(std::move(w), {n, 3}),
                          make_array(std::move(pdf), {n}), make_array(std::move(valid), {n}),
                          make_array(std::move(delta), {n}), make_array(std::move(eta), {n}));
}

nb::tuple component_eval_pdf(In<uint8_t> rec, In<float> wo_, In<float> wi) {
    const ComponentRecord& c = component_of(rec);
    Vec3f wo = vec_of(wo_);
    const Vec3f* W = rows_of<Vec3f>(wi, 3, "wi");
    size_t n = wi.shape(0);
    std::vector<float> f(3 * n), pdf(n);
    for (size_t i = 0; i < n; ++i) {
        Vec3f v = Component::eval(c, wo, W[i]);
        f[3 * i] = v.x; f[3 * i + 1] = v.y; f[3 * i + 2] = v.z;
        pdf[i] = Component::pdf(c, wo, W[i]);
    }
    return nb::make_tuple(make_array(std::move(f), {n, 3}), make_array(std::move(pdf), {n}));
}

// material_at over the records as MaterialStorage.records() writes them: the ranges checked as far
// as the view and the components' side data (rough_plastic) reach.
MaterialView material_view_at(const In<uint8_t>& materials, const In<uint8_t>& components, const In<uint8_t>& textures,
                              const In<float>& texels, u32 material, const In<float>& uv_) {
    require(materials.size() % sizeof(MaterialRecord) == 0 && (material + 1) * sizeof(MaterialRecord) <= materials.size(),
            "material index out of range");
    require(components.size() % sizeof(ComponentRecord) == 0 && textures.size() % sizeof(TextureRecord) == 0,
            "record sizes");
    require(uv_.size() == 2, "uv: expected 2 floats");
    const auto& mr = reinterpret_cast<const MaterialRecord*>(materials.data())[material];
    const size_t C = components.size() / sizeof(ComponentRecord);
    const auto* comps = reinterpret_cast<const ComponentRecord*>(components.data());
    require((size_t)mr.first_component + mr.num_components <= C && mr.num_components <= kMaxComponents,
            "component range");
    for (u32 i = mr.first_component; i < mr.first_component + mr.num_components; ++i)
        require(!(comps[i].flags & kComponentResolved) &&
                    (comps[i].type != kRoughPlastic || (comps[i].data >= 1 && i + comps[i].data + kRoughPlasticDataRecords <= C)),
                "component " + std::to_string(i) + ": bad flags or side-data range");
    const Vec2f uv = {uv_.data()[0], uv_.data()[1]};
    TextureView tv{reinterpret_cast<const TextureRecord*>(textures.data()), texels.data(),
                   (u32)(textures.size() / sizeof(TextureRecord))};
    return material_at(mr, comps, tv, uv);
}

// BDPT's vertex sampling (integrators/bdpt.h) for chi-square tests: a material of the given
// component records (untextured), shading frame = geometric frame = the local one (z up).
MaterialView material_of(const In<uint8_t>& recs) {
    require(recs.size() % sizeof(ComponentRecord) == 0 && recs.size() >= sizeof(ComponentRecord) &&
                recs.size() <= kMaxComponents * sizeof(ComponentRecord), "components: expected 1..8 ComponentRecords");
    MaterialView m{};
    m.c = reinterpret_cast<const ComponentRecord*>(recs.data());
    m.n = (u32)(recs.size() / sizeof(ComponentRecord));
    for (u32 i = 0; i < m.n; ++i) {
        require(m.c[i].type < kComponentTypeCount, "component record: unknown type");
        m.alpha[i] = {m.c[i].weight[0], m.c[i].weight[1], m.c[i].weight[2]};
    }
    return m;
}

// The BDPT vertex hooks' shading point: components as given, frame = the
// standard basis, no normal or bump map.
ShadingPoint standard_shading_point(In<uint8_t> recs) {
    static const MaterialRecord plain = [] { MaterialRecord m{}; m.normal_map = m.bump_map = m.alpha_map = -1; return m; }();
    ShadingPoint sp;
    sp.m = material_of(recs);
    sp.fr.s = {1.f, 0.f, 0.f}; sp.fr.t = {0.f, 1.f, 0.f}; sp.fr.n = {0.f, 0.f, 1.f};
    sp.ns0 = sp.fr.n;
    sp.mr = &plain;
    return sp;
}

nb::tuple bdpt_vertex_sample(In<uint8_t> recs, In<float> given_, In<float> u, bool light_mode, bool absorb) {
    ShadingPoint sp = standard_shading_point(recs);
    SurfaceHit sh{};
    sh.ng = {0.f, 0.f, 1.f};
    const Vec3f given = vec_of(given_);
    require(u.ndim() == 2 && u.shape(1) == 4, "u: expected (N, 4)");
    const size_t n = u.shape(0);
    std::vector<float> wi(3 * n), w(3 * n), pdf(n), pdf_rev(n);
    std::vector<uint8_t> valid(n), delta(n);
    const float* U = u.data();
    for (size_t i = 0; i < n; ++i) {
        // the four numbers sample_vertex draws: component choice, direction (2), lobe choice
        struct Fixed {
            const float* v; int k;
            float next_float() { return v[k++]; }
            Vec2f next_2d() { float a = v[k++]; return {a, v[k++]}; }
        };
        Fixed f{U + 4 * i, 0};
        VertexSample vs = sample_vertex_with(sh, sp, given, light_mode, absorb, f);
        for (int c = 0; c < 3; ++c) { wi[3 * i + c] = vs.d[c]; w[3 * i + c] = vs.weight[c]; }
        pdf[i] = vs.pdf; pdf_rev[i] = vs.pdf_rev; valid[i] = vs.valid; delta[i] = vs.delta;
    }
    return nb::make_tuple(make_array(std::move(wi), {n, 3}), make_array(std::move(w), {n, 3}),
                          make_array(std::move(pdf), {n}), make_array(std::move(pdf_rev), {n}),
                          make_array(std::move(valid), {n}), make_array(std::move(delta), {n}));
}

nb::tuple bdpt_vertex_eval(In<uint8_t> recs, In<float> wo_, In<float> wi_, bool absorb) {
    ShadingPoint sp = standard_shading_point(recs);
    const Vec3f wo = vec_of(wo_);
    const Vec3f* W = rows_of<Vec3f>(wi_, 3, "wi");
    const size_t n = wi_.shape(0);
    std::vector<float> f(3 * n), pdf(n);
    for (size_t i = 0; i < n; ++i) {
        Vec3f v = vertex_f(sp, wo, W[i]);
        for (int c = 0; c < 3; ++c) f[3 * i + c] = v[c];
        pdf[i] = vertex_pdf(sp, wo, W[i], absorb);
    }
    return nb::make_tuple(make_array(std::move(f), {n, 3}), make_array(std::move(pdf), {n}));
}

}  // namespace

void bind_testing_bsdf(nb::module_& m) {
    m.def("sampler_points", [](const std::string& type, u64 seed, u64 pixel, u64 first, u64 count,
                               const std::string& pattern) {
        const u32 kind = option_value(kSamplerOptions, type, "sampler");
        size_t dims = 0;
        for (char c : pattern) {
            require(c == '1' || c == '2', "pattern: '1' (next_float) or '2' (next_2d) per draw");
            dims += c - '0';
        }
        std::vector<float> out(count * dims);
        for (u64 i = 0; i < count; ++i) {
            Sampler smp = make_sampler(kind, seed, pixel, first + i);
            float* o = out.data() + i * dims;
            for (char c : pattern) {
                if (c == '1') *o++ = smp.next_float();
                else { Vec2f v = smp.next_2d(); *o++ = v.x; *o++ = v.y; }
            }
        }
        return make_array(std::move(out), {(size_t)count, dims});
    }, "type, seed, pixel, first, count, pattern: samples first..first+count-1 of one pixel, each drawing "
       "`pattern` ('1' = next_float, '2' = next_2d), as (count, dims) (test hook)");
    m.def("texture_lookup", [](In<uint8_t> rec, In<float> texels, In<float> uv) {
        require(rec.size() == sizeof(TextureRecord), "expected one TextureRecord");
        TextureView tv{reinterpret_cast<const TextureRecord*>(rec.data()), texels.data(), 1};
        require(tv.records->offset + 4ull * tv.records->width * tv.records->height <= texels.size(), "texel range");
        return map_rows(uv, 2, 4, [&](const float* a, float* o) {
            Rgba r = texture_lookup(tv, 0, {a[0], a[1]}); o[0] = r.r; o[1] = r.g; o[2] = r.b; o[3] = r.a;
        });
    }, "RGBA lookups of one texture at uv (N, 2), for tests");
    m.def("texture_gradient", [](In<uint8_t> rec, In<float> texels, In<float> uv) {
        require(rec.size() == sizeof(TextureRecord), "expected one TextureRecord");
        TextureView tv{reinterpret_cast<const TextureRecord*>(rec.data()), texels.data(), 1};
        require(tv.records->offset + 4ull * tv.records->width * tv.records->height <= texels.size(), "texel range");
        return map_rows(uv, 2, 2, [&](const float* a, float* o) {
            Vec2f g = texture_gradient_r(tv, 0, {a[0], a[1]}); o[0] = g.x; o[1] = g.y;
        });
    }, "d/d(u, v) of the first channel of one texture at uv (N, 2) (bump maps), for tests");
    nb::module_ bx = m.def_submodule("bxdf", "BxDF component hooks for tests: sample, eval, pdf");
    bx.def("sample", &component_sample, "record"_a, "wo"_a, "u"_a,
           "(wi, weight, pdf, valid, delta, eta) for samples u (N, 3) = (u1, u2, u_choice)");
    bx.def("eval_pdf", &component_eval_pdf, "record"_a, "wo"_a, "wi"_a, "(f * |cos theta_i| (N, 3), pdf (N,))");
    bx.def("bdpt_sample", &bdpt_vertex_sample, "components"_a, "given"_a, "u"_a, "light_mode"_a, "absorb"_a,
           "BDPT vertex sampling: (wi, weight, pdf, pdf_rev, valid, delta) for u (N, 4)");
    bx.def("bdpt_eval", &bdpt_vertex_eval, "components"_a, "wo"_a, "wi"_a, "absorb"_a,
           "BDPT vertex BSDF: (f |cos wi| (N, 3), mixture pdf (N,))");

    bx.def("material_at", [](In<uint8_t> materials, In<uint8_t> components, In<uint8_t> textures, In<float> texels,
                             u32 material, In<float> uv) {
        MaterialView mv = material_view_at(materials, components, textures, texels, material, uv);
        std::vector<uint8_t> out(mv.n * sizeof(ComponentRecord));
        for (u32 i = 0; i < mv.n; ++i) {  // as stored, with the resolved slots (a copy's side-data pointer stays here)
            ComponentRecord r = mv.comp(i);
            r.flags &= ~(u32)kComponentResolved;
            std::memcpy(out.data() + i * sizeof(ComponentRecord), &r, sizeof(ComponentRecord));
        }
        std::vector<float> alpha(3 * mv.n);
        for (u32 i = 0; i < mv.n; ++i) for (int k = 0; k < 3; ++k) alpha[3 * i + k] = mv.alpha[i][k];
        return nb::make_tuple(make_array(std::move(out), {(size_t)mv.n * sizeof(ComponentRecord)}),
                              make_array(std::move(alpha), {(size_t)mv.n, 3}));
    }, "materials"_a, "components"_a, "textures"_a, "texels"_a, "material"_a, "uv"_a,
       "(component records as the kernels see them at uv, textured parameters resolved (bytes), weights (n, 3))");
    bx.def("material_at_eval_pdf", [](In<uint8_t> materials, In<uint8_t> components, In<uint8_t> textures,
                                      In<float> texels, u32 material, In<float> uv, In<float> wo_, In<float> wi) {
        MaterialView mv = material_view_at(materials, components, textures, texels, material, uv);
        Vec3f wo = vec_of(wo_);
        const Vec3f* W = rows_of<Vec3f>(wi, 3, "wi");
        const size_t n = wi.shape(0);
        std::vector<float> f(3 * n * mv.n), pdf(n * mv.n);
        for (u32 i = 0; i < mv.n; ++i)
            for (size_t j = 0; j < n; ++j) {
                Vec3f v = Component::eval(mv.comp(i), wo, W[j]);
                for (int k = 0; k < 3; ++k) f[3 * (i * n + j) + k] = v[k];
                pdf[i * n + j] = Component::pdf(mv.comp(i), wo, W[j]);
            }
        return nb::make_tuple(make_array(std::move(f), {(size_t)mv.n, n, 3}), make_array(std::move(pdf), {(size_t)mv.n, n}));
    }, "materials"_a, "components"_a, "textures"_a, "texels"_a, "material"_a, "uv"_a, "wo"_a, "wi"_a,
       "(f |cos wi| (n, N, 3), pdf (n, N)) of each component through MaterialView::comp at uv: a resolved copy "
       "as the kernels evaluate it (its side data reached from the copy)");

    nb::module_ s = m.def_submodule("sampling", "warping functions, exposed for chi-square tests");
    s.def("square_to_cosine_hemisphere", [](In<float> u) {
        return map_rows(u, 2, 3, [](const float* a, float* o) { Vec3f v = square_to_cosine_hemisphere({a[0], a[1]}); o[0] = v.x; o[1] = v.y; o[2] = v.z; });
    });
    s.def("square_to_cosine_hemisphere_pdf", [](In<float> v) {
        return map_rows(v, 3, 1, [](const float* a, float* o) { o[0] = square_to_cosine_hemisphere_pdf({a[0], a[1], a[2]}); });
    });
    s.def("square_to_uniform_disk_concentric", [](In<float> u) {
        return map_rows(u, 2, 2, [](const float* a, float* o) { Vec2f v = square_to_uniform_disk_concentric({a[0], a[1]}); o[0] = v.x; o[1] = v.y; });
    });
    s.def("square_to_uniform_triangle", [](In<float> u) {
        return map_rows(u, 2, 2, [](const float* a, float* o) { Vec2f v = square_to_uniform_triangle({a[0], a[1]}); o[0] = v.x; o[1] = v.y; });
    });
    s.def("discrete_sample", [](In<float> weights, In<float> u) {
        std::vector<double> w(weights.data(), weights.data() + weights.size());
        for (double x : w) require(x >= 0 && std::isfinite(x), "weights must be finite and non-negative");
        auto cdf = normalized_cdf(w);
        DiscreteView dv{cdf.data(), (u32)w.size()};
        size_t n = u.size();
        std::vector<int64_t> idx(n); std::vector<float> pmf(n), rem(n);
        for (size_t i = 0; i < n; ++i) { float p, r; idx[i] = dv.sample(u.data()[i], &p, &r); pmf[i] = p; rem[i] = r; }
        return nb::make_tuple(make_array(std::move(idx), {n}), make_array(std::move(pmf), {n}), make_array(std::move(rem), {n}));
    });
    s.def("sample_triangle", [](In<float> tri, In<float> u) {
        require(tri.size() == 9, "tri: expected 3x3 vertices");
        const float* t = tri.data();
        Vec3f v0{t[0], t[1], t[2]}, v1{t[3], t[4], t[5]}, v2{t[6], t[7], t[8]};
        float inv_area = 1.f / triangle_area(v0, v1, v2);
        return map_rows(u, 2, 4, [&](const float* a, float* o) {
            float b1, b2; Vec3f p = sample_triangle(v0, v1, v2, {a[0], a[1]}, &b1, &b2);
            o[0] = p.x; o[1] = p.y; o[2] = p.z; o[3] = inv_area;
        });
    });
}

}  // namespace hg::bind
