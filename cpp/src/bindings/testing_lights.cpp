// Test hooks on light sampling, emission and BDPT's MIS weights.
#include "bindings/options.h"
#include "renderer/renderer.h"
#include "hybridgi/integrators/bdpt.h"
#include "hybridgi/lights/light.h"
#include "hybridgi/shapes/surface.h"

namespace hg::bind {

using namespace nb::literals;

nb::tuple Renderer::sample_lights(In<float> x, In<float> u) const {
    const Vec3f* X = rows_of<Vec3f>(x, 3, "points");
    require(u.ndim() == 2 && u.shape(1) == 3 && u.shape(0) == x.shape(0), "u: expected (N, 3)");
    size_t n = x.shape(0);
    std::vector<float> wi(3 * n), pdf(n), dist(n);
    const float* U = u.data();
    for (size_t i = 0; i < n; ++i) {
        LightSample ls = sample_light(view_, X[i], U[3 * i], {U[3 * i + 1], U[3 * i + 2]});
        wi[3 * i] = ls.wi.x; wi[3 * i + 1] = ls.wi.y; wi[3 * i + 2] = ls.wi.z;
        pdf[i] = ls.pdf; dist[i] = ls.dist;
    }
    return nb::make_tuple(make_array(std::move(wi), {n, 3}), make_array(std::move(pdf), {n}), make_array(std::move(dist), {n}));
}

Out<float> Renderer::lights_below_plane(In<float> x, In<float> n) const {
    const Vec3f* X = rows_of<Vec3f>(x, 3, "points");
    const Vec3f* N = rows_of<Vec3f>(n, 3, "normals");
    require(n.shape(0) == x.shape(0), "points and normals must have the same length");
    const size_t m = x.shape(0), L = view_.num_lights;
    std::vector<float> below(m * L);
    for (size_t i = 0; i < m; ++i)
        for (size_t k = 0; k < L; ++k) below[i * L + k] = light_below_plane(view_, view_.lights[k], X[i], N[i]) ? 1.f : 0.f;
    return make_array(std::move(below), {m, L});
}

Out<float> Renderer::light_pdfs_along(In<float> x, In<float> w) const {
    ensure_host_bvh(false);
    const Vec3f* X = rows_of<Vec3f>(x, 3, "points");
    const Vec3f* W = rows_of<Vec3f>(w, 3, "directions");
    size_t n = x.shape(0);
    require(w.shape(0) == n, "points and directions must have the same length");
    std::vector<float> pdf(n, 0.f);
    for (size_t i = 0; i < n; ++i) {
        Ray r{X[i], normalize(W[i]), kInf};
        Hit h;
        if (!intersect_closest(view_.bvh, r, &h)) {
            if (view_.env_light >= 0) pdf[i] = light_pdf(view_, (u32)view_.env_light, X[i], X[i], r.d, r.d);
            continue;
        }
        SurfaceHit sh = surface_at(view_, r, h);
        if (sh.light < 0) continue;
        if (!AreaLight::emits_towards(view_.lights[sh.light], sh.ng, -r.d)) continue;
        pdf[i] = light_pdf(view_, (u32)sh.light, X[i], sh.p, sh.ng, r.d);
    }
    return make_array(std::move(pdf), {n});
}

nb::dict Renderer::light_samples(In<float> x, In<float> u, int k) const {
    const Vec3f* X = rows_of<Vec3f>(x, 3, "points");
    require(u.ndim() == 2 && u.shape(1) == 3 && u.shape(0) == x.shape(0), "u: expected (N, 3)");
    require(k < (int)view_.num_lights, "light index out of range");
    require(view_.num_lights > 0, "the scene has no lights");
    size_t n = x.shape(0);
    std::vector<float> wi(3 * n), val(3 * n), p(3 * n), nn(3 * n), pdf(n), dist(n);
    std::vector<int32_t> light(n);
    std::vector<uint8_t> delta(n);
    const float* U = u.data();
    for (size_t i = 0; i < n; ++i) {
        LightSample ls;
        if (k < 0) {
            float ps, ur;
            light[i] = (int32_t)view_.light_select.sample(U[3 * i], &ps, &ur);
            ls = sample_light(view_, X[i], U[3 * i], {U[3 * i + 1], U[3 * i + 2]});
        } else {
            light[i] = k;
            ls = sample_light_k(view_, (u32)k, X[i], {U[3 * i + 1], U[3 * i + 2]});
        }
        for (int c = 0; c < 3; ++c) {
            wi[3 * i + c] = ls.wi[c]; val[3 * i + c] = ls.value[c]; p[3 * i + c] = ls.p[c]; nn[3 * i + c] = ls.n[c];
        }
        pdf[i] = ls.pdf; dist[i] = ls.dist; delta[i] = ls.delta;
    }
    nb::dict d;
    d["wi"] = make_array(std::move(wi), {n, 3}); d["value"] = make_array(std::move(val), {n, 3});
    d["p"] = make_array(std::move(p), {n, 3}); d["n"] = make_array(std::move(nn), {n, 3});
    d["pdf"] = make_array(std::move(pdf), {n}); d["dist"] = make_array(std::move(dist), {n});
    d["delta"] = make_array(std::move(delta), {n}); d["light"] = make_array(std::move(light), {n});
    return d;
}

Out<float> Renderer::light_pdfs(int k, In<float> x, In<float> p, In<float> n, In<float> w, bool all_lights) const {
    require(k >= 0 && k < (int)view_.num_lights, "light index out of range");
    const Vec3f* X = rows_of<Vec3f>(x, 3, "points");
    const Vec3f* Pp = rows_of<Vec3f>(p, 3, "light points");
    const Vec3f* Nn = rows_of<Vec3f>(n, 3, "light normals");
    const Vec3f* Ww = rows_of<Vec3f>(w, 3, "directions");
    size_t m = x.shape(0);
    require(p.shape(0) == m && n.shape(0) == m && w.shape(0) == m, "x, p, n and w must have the same length");
    std::vector<float> out(m);
    for (size_t i = 0; i < m; ++i) out[i] = light_pdf(view_, (u32)k, X[i], Pp[i], Nn[i], Ww[i], all_lights);
    return make_array(std::move(out), {m});
}

nb::tuple Renderer::environment(In<float> w) const {
    require(view_.env_light >= 0, "the scene has no environment light");
    const Vec3f* Ww = rows_of<Vec3f>(w, 3, "directions");
    size_t m = w.shape(0);
    const LightRecord& l = view_.lights[view_.env_light];
    std::vector<float> rad(3 * m), pdf(m);
    for (size_t i = 0; i < m; ++i) {
        Vec3f L = env_radiance(view_, l, Ww[i]);
        rad[3 * i] = L.x; rad[3 * i + 1] = L.y; rad[3 * i + 2] = L.z;
        pdf[i] = env_pdf(view_, l, Ww[i]);
    }
    return nb::make_tuple(make_array(std::move(rad), {m, 3}), make_array(std::move(pdf), {m}));
}

nb::tuple Renderer::sample_light_emission(u32 k, In<float> u) const {
    require(k < view_.num_lights, "light index out of range");
    require(u.ndim() == 2 && u.shape(1) == 4, "u: expected (N, 4)");
    const size_t n = u.shape(0);
    std::vector<float> P(3 * n), Nn(3 * n), D(3 * n), pp(n), pd(n);
    std::vector<uint8_t> ok(n);
    const float* U = u.data();
    for (size_t i = 0; i < n; ++i) {
        LightEmission e = hg::sample_light_emission(view_, k, {U[4 * i], U[4 * i + 1]}, {U[4 * i + 2], U[4 * i + 3]});
        for (int c = 0; c < 3; ++c) { P[3 * i + c] = e.p[c]; Nn[3 * i + c] = e.n[c]; D[3 * i + c] = e.d[c]; }
        pp[i] = e.pdf_pos; pd[i] = e.pdf_dir; ok[i] = e.valid;
    }
    return nb::make_tuple(make_array(std::move(P), {n, 3}), make_array(std::move(Nn), {n, 3}),
                          make_array(std::move(D), {n, 3}), make_array(std::move(pp), {n}),
                          make_array(std::move(pd), {n}), make_array(std::move(ok), {n}));
}

Out<float> Renderer::light_emission_pdf(u32 k, In<float> n_, In<float> d_) const {
    require(k < view_.num_lights, "light index out of range");
    const Vec3f* Nn = rows_of<Vec3f>(n_, 3, "n");
    const Vec3f* D = rows_of<Vec3f>(d_, 3, "d");
    require(n_.shape(0) == d_.shape(0), "n and d need the same length");
    const size_t n = d_.shape(0);
    std::vector<float> pdf(n);
    for (size_t i = 0; i < n; ++i) pdf[i] = light_emission_pdf_dir(view_, k, Nn[i], D[i]);
    return make_array(std::move(pdf), {n});
}

Out<float> Renderer::light_emission_pdf_pos_at(u32 k, In<float> p_, In<float> n_) const {
    require(k < view_.num_lights, "light index out of range");
    const Vec3f* Pp = rows_of<Vec3f>(p_, 3, "p");
    const Vec3f* Nn = rows_of<Vec3f>(n_, 3, "n");
    require(n_.shape(0) == p_.shape(0), "p and n need the same length");
    const size_t n = p_.shape(0);
    std::vector<float> pdf(n);
    for (size_t i = 0; i < n; ++i) pdf[i] = light_emission_pdf_pos(view_, k, Pp[i], Nn[i]);
    return make_array(std::move(pdf), {n});
}

nb::tuple Renderer::bdpt_mis_check(u32 npaths, i32 k, u64 seed, i32 light_length, i32 eye_length, const std::string& mis) {
    ensure_host_bvh(false);
    require(k >= 1 && k <= 16, "k must be in 1..16");
    require(view_.num_lights > 0 && cam_.width > 0, "bdpt_mis_check needs a scene with lights and a camera");
    const u32 mis_flag = option_value(kMisOptions, mis, "mis");
    IntegratorParams ip{};
    ip.type = kIntegratorBdpt; ip.max_depth = k; ip.rr_depth = 1 << 20;
    ip.light_length = light_length; ip.eye_length = eye_length;
    ip.flags = mis_flag;
    const BdptLimits lim = bdpt_limits(ip);
    const SceneView& sv = view_;
    const Vec3f cam_o = camera_origin(cam_);
    const float nan = std::nanf("");
    std::vector<float> W((size_t)npaths * (k + 1), nan);
    std::vector<uint8_t> any_delta(npaths, 0);
    Sampler rng = make_sampler(kSamplerIndependent, seed, 0x6d6973, 0);
    auto unit = [](Vec3f a) { return a / length(a); };
    u64 attempts = 0;
    for (u32 pi = 0; pi < npaths;) {
        require(++attempts < 1000ull * npaths + 100000, "bdpt_mis_check: the scene yields no paths of this length");
        std::vector<BdptVertex> x(k + 1);
        std::vector<uint8_t> dl(k + 1, 0);
        x[k] = camera_vertex(cam_);
        Ray ray = camera_ray(cam_, rng.next_float(), rng.next_float());
        bool ok = true;
        for (i32 i = k - 1; i >= 1; --i) {  // eye walk: x[k-1] .. x[1]
            Hit h{};
            if (!trace_closest(sv, ray, &h)) { ok = false; break; }
            SurfaceHit sh = surface_at(sv, ray, h);
            x[i] = surface_vertex(sh, -ray.d, vec3(1.f));
            if (i == 1) break;
            ShadingPoint sp = shading_point(sv, sh, x[i].wi);
            VertexSample vs = sample_vertex(sh, sp, x[i].wi, false, lim.absorb, rng);
            if (!vs.valid) { ok = false; break; }
            dl[i] = vs.delta ? 1 : 0;
            ray = spawn_ray(sh, vs.d);
        }
        if (!ok) continue;
        float p_sel, ur;
        const u32 lk = sv.light_select.sample(rng.next_float(), &p_sel, &ur);
        const u32 kind = light_kind(sv.lights[lk]);
        if (kind & kLightKindInfinite) continue;  // finite lights only
        const bool point = (kind & kLightKindDeltaPosition) != 0;
        if (point && k == 1) continue;  // a point light is never seen directly
        const Vec3f from = k >= 2 ? x[1].p : cam_o;
        LightSample ls = sample_light_k(sv, lk, from, {rng.next_float(), rng.next_float()});
        if (!(ls.pdf > 0.f) || is_black(ls.value) || !(p_sel > 0.f)) continue;
        ls.pdf *= p_sel;
        Ray lr{k >= 2 ? offset_origin(from, x[1].ng, ls.wi, x[1].eps) : from, ls.wi, kInf};
        if (point) {
            lr = k >= 2 ? shadow_ray_to(x[1].p, x[1].ng, x[1].eps, ls) : lr;
            if (trace_occluded(sv, lr)) continue;
            x[0] = light_vertex(sv, lk, ls.p, vec3(0.f), p_sel * light_emission_pdf_pos(sv, lk, ls.p, vec3(0.f)));
        } else {
            Hit h{};
            if (!trace_closest(sv, lr, &h)) continue;
            SurfaceHit sh = surface_at(sv, lr, h);
            if (sh.light != (i32)lk || length(sh.p - ls.p) > 1e-3f * (1.f + length(ls.p))) continue;  // occluded
            x[0] = surface_vertex(sh, vec3(0.f), vec3(1.f));
            if (!AreaLight::emits_towards(sv.lights[lk], sh.ng, -ls.wi)) continue;
            if (k == 1 && !camera_look(cam_, sh.p).valid) continue;
        }
        if (k >= 2) {  // the last eye vertex must reflect towards the light
            ShadingPoint sp = shading_point(sv, vertex_surface(x[1]), x[1].wi);
            if (is_black(vertex_f(sp, x[1].wi, ls.wi))) continue;
        }
        // Densities of every vertex from either side, as the two walks would set them.
        std::vector<float> pfL(k + 1, 0.f), pfE(k + 1, 0.f);
        auto sp_at = [&](i32 i, Vec3f towards) { return shading_point(sv, vertex_surface(x[i]), towards); };
        pfL[0] = p_sel * light_emission_pdf_pos(sv, lk, x[0].p, x[0].ng);
        BdptVertex y0 = point ? x[0] : light_vertex(sv, lk, x[0].p, x[0].ng, pfL[0]);
        if (k >= 2) pfL[1] = to_area(light_emission_pdf_dir(sv, lk, y0.ng, unit(x[1].p - x[0].p)), x[0].p, x[1]);
        for (i32 i = 2; i <= k - 1; ++i) {
            if (dl[i - 1]) continue;
            Vec3f g = unit(x[i - 2].p - x[i - 1].p), d = unit(x[i].p - x[i - 1].p);
            pfL[i] = to_area(vertex_pdf(sp_at(i - 1, g), g, d, lim.absorb), x[i - 1].p, x[i]);
        }
        pfE[k - 1] = to_area(camera_pdf_dir(cam_, unit(x[k - 1].p - cam_o)), cam_o, x[k - 1]);
        for (i32 i = k - 2; i >= 0; --i) {
            if (dl[i + 1]) continue;
            Vec3f g = unit(x[i + 2].p - x[i + 1].p), d = unit(x[i].p - x[i + 1].p);
            pfE[i] = to_area(vertex_pdf(sp_at(i + 1, g), g, d, lim.absorb), x[i + 1].p, i == 0 ? y0 : x[i]);
        }
        for (i32 i = 1; i < k; ++i) any_delta[pi] |= dl[i];
        for (i32 s = 0; s <= k; ++s) {
            const i32 t = k + 1 - s;
            bool evaluated = t == 1 ? (s >= 1 && s <= lim.smax) : (t <= lim.tmax && (s <= 1 || s <= lim.smax));
            if (s == 0 && point) evaluated = false;
            // A strategy joining the subpaths at a vertex the walk left through a delta lobe
            // measures that vertex's smooth components only: another path (not this one).
            if ((s >= 1 && dl[s - 1]) || (s <= k - 1 && dl[s])) evaluated = false;
            if (!evaluated) continue;
            std::vector<BdptVertex> Y(std::max(s, 1)), Z(t);
            for (i32 i = 0; i < s; ++i) {
                Y[i] = i == 0 ? y0 : x[i];
                if (i > 0) Y[i].wi = unit(x[i - 1].p - x[i].p);
                Y[i].pdf_fwd = pfL[i];
                Y[i].pdf_rev = i >= s - 2 ? nan : pfE[i];
                Y[i].info = (Y[i].info & ~(u32)kVertexDelta) | (dl[i] ? (u32)kVertexDelta : 0u);
            }
            for (i32 j = 0; j < t; ++j) {
                const i32 i = k - j;
                Z[j] = x[i];
                if (j > 0) {
                    Z[j].wi = unit(x[i + 1].p - x[i].p);
                    Z[j].pdf_fwd = pfE[i];
                    Z[j].pdf_rev = (j >= t - 2) ? nan : pfL[i];
                    Z[j].info = (Z[j].info & ~(u32)kVertexDelta) | (dl[i] ? (u32)kVertexDelta : 0u);
                }
            }
            float w = 0.f;
            if (s == 0) {
                bdpt_connect_s0(sv, Z.data(), t, lim, &w);
            } else if (t == 1) {
                bdpt_connect_t1(sv, cam_, Y.data(), s, Z.data(), lim, &w);
            } else if (s == 1) {
                LightSample l1 = ls;  // from x[1], as sampled above, ending exactly at x[0]
                l1.p = x[0].p;
                l1.wi = unit(x[0].p - x[1].p);
                l1.dist = length(x[0].p - x[1].p);
                bdpt_connect_s1_at(sv, Z.data(), t, lim, lk, p_sel, l1, &w);
            } else {
                bdpt_connect_st(sv, Y.data(), s, Z.data(), t, lim, &w);
            }
            W[(size_t)pi * (k + 1) + s] = w;
        }
        ++pi;
    }
    return nb::make_tuple(make_array(std::move(W), {(size_t)npaths, (size_t)(k + 1)}),
                          make_array(std::move(any_delta), {(size_t)npaths}));
}

void bind_testing_lights(nb::module_& m) {
    m.def("sample_lights", &Renderer::sample_lights, "renderer"_a, "x"_a, "u"_a);
    m.def("lights_below_plane", &Renderer::lights_below_plane, "renderer"_a, "x"_a, "n"_a);
    m.def("light_pdfs_along", &Renderer::light_pdfs_along, "renderer"_a, "x"_a, "w"_a);
    m.def("light_samples", &Renderer::light_samples, "renderer"_a, "x"_a, "u"_a, "k"_a = -1);
    m.def("light_pdfs", &Renderer::light_pdfs, "renderer"_a, "k"_a, "x"_a, "p"_a, "n"_a, "w"_a, "all_lights"_a = false);
    m.def("environment", &Renderer::environment, "renderer"_a, "w"_a);
    m.def("sample_light_emission", &Renderer::sample_light_emission, "renderer"_a, "k"_a, "u"_a);
    m.def("light_emission_pdf", &Renderer::light_emission_pdf, "renderer"_a, "k"_a, "n"_a, "d"_a);
    m.def("light_emission_pdf_pos", &Renderer::light_emission_pdf_pos_at, "renderer"_a, "k"_a, "p"_a, "n"_a);
    m.def("bdpt_mis_check", &Renderer::bdpt_mis_check, "renderer"_a, "n"_a, "k"_a, "seed"_a = 0, "light_length"_a = -1,
          "eye_length"_a = -1, "mis"_a = "power");
}

}  // namespace hg::bind
