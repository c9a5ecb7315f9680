// Test hooks on phase functions and media (media/media.h): phase sampling and evaluation, medium
// properties, majorant segments (the DDA), free-flight sampling and transmittance estimates, for
// the chi-square and unbiasedness tests (tests/test_phase.py, tests/test_media.py).
#include <type_traits>
#include "bindings/common.h"
#include "hybridgi/core/rng.h"
#include "hybridgi/media/media.h"

namespace hg::bind {

namespace {

const PhaseRecord& phase_of_bytes(const In<uint8_t>& rec) {
    require(rec.size() == sizeof(PhaseRecord), "phase record: expected one PhaseRecord (16 bytes)");
    const auto& r = *reinterpret_cast<const PhaseRecord*>(rec.data());
    require(r.type < kPhaseTypeCount, "phase record: unknown type");
    return r;
}

// The media records and their float pool, checked so that no lookup reads outside the pool.
MediaView media_of(const In<uint8_t>& recs, const In<float>& data, u32 medium) {
    require(recs.size() % sizeof(MediumRecord) == 0 && recs.size() > 0, "media: expected MediumRecord bytes");
    MediaView v{reinterpret_cast<const MediumRecord*>(recs.data()), (u32)(recs.size() / sizeof(MediumRecord)), data.data()};
    require(medium < v.count, "medium index out of range");
    const char* err = check_media_record(v.media[medium], data.size());
    require(err == nullptr, std::string("medium record: ") + (err ? err : ""));
    return v;
}

void put3(std::vector<float>& a, size_t i, Vec3f v) { a[3 * i] = v.x; a[3 * i + 1] = v.y; a[3 * i + 2] = v.z; }

nb::tuple phase_sample(In<uint8_t> rec, In<float> wo_, In<float> u) {
    const PhaseRecord& r = phase_of_bytes(rec);
    Vec3f wo = vec_of(wo_);
    const Vec2f* U = rows_of<Vec2f>(u, 2, "u");
    size_t n = u.shape(0);
    std::vector<float> wi(3 * n), weight(n), pdf(n);
    std::vector<uint8_t> valid(n);
    for (size_t i = 0; i < n; ++i) {
        PhaseSample s = Phase::sample(r, wo, U[i]);
        put3(wi, i, s.wi);
        weight[i] = s.weight; pdf[i] = s.pdf; valid[i] = s.valid;
    }
    return nb::make_tuple(make_array(std::move(wi), {n, 3}), make_array(std::move(weight), {n}),
                          make_array(std::move(pdf), {n}), make_array(std::move(valid), {n}));
}

nb::tuple phase_eval(In<uint8_t> rec, In<float> wo_, In<float> wi_) {
    const PhaseRecord& r = phase_of_bytes(rec);
    Vec3f wo = vec_of(wo_);
    const Vec3f* W = rows_of<Vec3f>(wi_, 3, "wi");
    size_t n = wi_.shape(0);
    std::vector<float> f(n), pdf(n);
    for (size_t i = 0; i < n; ++i) { f[i] = Phase::eval(r, wo, W[i]); pdf[i] = Phase::pdf(r, wo, W[i]); }
    return nb::make_tuple(make_array(std::move(f), {n}), make_array(std::move(pdf), {n}));
}

nb::tuple medium_properties(In<uint8_t> recs, In<float> data, u32 medium, In<float> points) {
    MediaView v = media_of(recs, data, medium);
    const Vec3f* P = rows_of<Vec3f>(points, 3, "points");
    size_t n = points.shape(0);
    std::vector<float> sa(3 * n), ss(3 * n), le(3 * n);
    const MediumRecord& m = v.media[medium];
    for (size_t i = 0; i < n; ++i) {
        MediumProperties mp = dispatch_medium(m, [&](auto type) { return decltype(type)::properties(m, v.data, P[i]); });
        put3(sa, i, mp.sigma_a); put3(ss, i, mp.sigma_s); put3(le, i, mp.Le);
    }
    return nb::make_tuple(make_array(std::move(sa), {n, 3}), make_array(std::move(ss), {n, 3}), make_array(std::move(le), {n, 3}));
}

// The majorant segments of one ray, in order, with the brick (x, y, z) of each (heterogeneous; -1
// for a homogeneous medium).
nb::tuple medium_majorants(In<uint8_t> recs, In<float> data, u32 medium, In<float> o, In<float> d, float tmax) {
    MediaView v = media_of(recs, data, medium);
    const MediumRecord& m = v.media[medium];
    Ray ray{vec_of(o), vec_of(d), tmax};
    std::vector<float> t0, t1, smaj;
    std::vector<int32_t> brick;
    dispatch_medium(m, [&](auto type) {
        using M = decltype(type);
        auto it = M::majorants(m, v.data, ray);
        MajorantSegment s;
        for (;;) {
            int32_t b[3] = {-1, -1, -1};
            if constexpr (std::is_same_v<M, HeterogeneousMedium>) for (int a = 0; a < 3; ++a) b[a] = it.voxel[a];
            if (!it.next(&s)) break;
            require(t0.size() < (1u << 24), "majorant iterator does not end");
            t0.push_back(s.t0); t1.push_back(s.t1);
            for (int c = 0; c < 3; ++c) { smaj.push_back(s.sigma_maj[c]); brick.push_back(b[c]); }
        }
    });
    size_t k = t0.size();
    return nb::make_tuple(make_array(std::move(t0), {k}), make_array(std::move(t1), {k}), make_array(std::move(smaj), {k, 3}),
                          make_array(std::move(brick), {k, 3}));
}

struct RayBatch {
    RayArrays r;
    const u32* hero;
};
RayBatch batch_of(const In<float>& o, const In<float>& d, const In<float>& tmax, const In<uint32_t>& hero) {
    RayBatch b{ray_arrays(o, d, tmax), hero.data()};
    require(hero.size() == b.r.n, "hero: one channel per ray");
    for (size_t i = 0; i < b.r.n; ++i) require(b.hero[i] < 3, "hero: channels are 0, 1, 2");
    return b;
}

// Free-flight sampling of each ray from fresh path weights; RNG streams keyed by (seed, ray).
nb::tuple medium_free_flight(In<uint8_t> recs, In<float> data, u32 medium, In<float> o, In<float> d, In<float> tmax,
                             In<uint32_t> hero, u64 seed, bool emission) {
    MediaView v = media_of(recs, data, medium);
    RayBatch b = batch_of(o, d, tmax, hero);
    size_t n = b.r.n;
    std::vector<uint32_t> event(n), nulls(n);
    std::vector<float> t(n), beta(3 * n), ru(3 * n), rl(3 * n), le(3 * n);
    for (size_t i = 0; i < n; ++i) {
        Pcg32 rng = make_sample_rng(seed, i, 0);
        PathWeights w = path_weights_start();
        FreeFlight ff = sample_free_flight(v, medium, Ray{b.r.o[i], b.r.d[i], b.r.tmax[i]}, b.hero[i], rng, w, emission);
        event[i] = ff.event; t[i] = ff.t; nulls[i] = ff.nulls;
        put3(beta, i, w.beta); put3(ru, i, w.r_u); put3(rl, i, w.r_l); put3(le, i, ff.emitted);
    }
    return nb::make_tuple(make_array(std::move(event), {n}), make_array(std::move(t), {n}), make_array(std::move(beta), {n, 3}),
                          make_array(std::move(ru), {n, 3}), make_array(std::move(rl), {n, 3}), make_array(std::move(le), {n, 3}),
                          make_array(std::move(nulls), {n}));
}

nb::tuple medium_transmittance(In<uint8_t> recs, In<float> data, u32 medium, In<float> o, In<float> d, In<float> tmax,
                               In<uint32_t> hero, u64 seed) {
    MediaView v = media_of(recs, data, medium);
    RayBatch b = batch_of(o, d, tmax, hero);
    size_t n = b.r.n;
    std::vector<float> beta(3 * n), ru(3 * n), rl(3 * n);
    for (size_t i = 0; i < n; ++i) {
        Pcg32 rng = make_sample_rng(seed, i, 0);
        PathWeights w = path_weights_start();
        transmittance(v, medium, Ray{b.r.o[i], b.r.d[i], b.r.tmax[i]}, b.hero[i], rng, w);
        put3(beta, i, w.beta); put3(ru, i, w.r_u); put3(rl, i, w.r_l);
    }
    return nb::make_tuple(make_array(std::move(beta), {n, 3}), make_array(std::move(ru), {n, 3}), make_array(std::move(rl), {n, 3}));
}

}  // namespace

void bind_testing_media(nb::module_& m) {
    m.def("phase_sample", &phase_sample, "(wi, weight, pdf, valid) of a PhaseRecord's sample() for each row of u (N, 2)");
    m.def("phase_eval", &phase_eval, "(p, pdf) of a PhaseRecord for each direction of wi (N, 3)");
    m.def("medium_properties", &medium_properties, "(sigma_a, sigma_s, Le) of medium i at world points (N, 3)");
    m.def("medium_majorants", &medium_majorants, "(t0, t1, sigma_maj, brick) of the majorant segments of one ray");
    m.def("medium_free_flight", &medium_free_flight,
          "(event, t, beta, r_u, r_l, emitted, nulls) of free-flight sampling from fresh path weights, per ray");
    m.def("medium_transmittance", &medium_transmittance, "(T_ray, r_u, r_l) of the transmittance estimator, per ray");
}

}  // namespace hg::bind
