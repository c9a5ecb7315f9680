// Packet traversal of the wide BVH for coherent rays (Wald, Slusallek, Benthin & Wagner 2001,
// "Interactive Rendering with Coherent Ray Tracing"; as Embree's 8-ray packets): kPacketSize rays walk
// the tree together, each node is fetched once for the packet and its child boxes are tested against
// all the packet's rays (one SIMD lane per ray), and a child is visited when any active ray hits it.
// Leaves test each triangle against all the rays at once with the operations of the one-ray block test
// (intersect_block) where the rays share its axis permutation, else ray by ray (intersect_leaf), so a
// ray's hit is the one bvh_closest/bvh_any finds (only the order in which equal distances are met can
// differ, as between any two traversal orders).
// It pays where rays share their path through the tree: camera rays of neighbouring pixels, shadow
// rays from neighbouring points towards one light. Incoherent rays take the one-ray query.
// CPU code (vector extensions); a device build and the compressed tree take the rays one by one.
#pragma once
#include "traverse.h"

namespace hg {

constexpr int kPacketSize = 8;

// The packet's rays (SoA) and which lanes are real rays.
struct RayPacket {
    float ox[kPacketSize], oy[kPacketSize], oz[kPacketSize];
    float dx[kPacketSize], dy[kPacketSize], dz[kPacketSize];
    float tmax[kPacketSize];
    u32 valid;  // bit k: lane k is a ray
    HG_HD HG_INLINE void set(int k, const Ray& r) {
        ox[k] = r.o.x; oy[k] = r.o.y; oz[k] = r.o.z;
        dx[k] = r.d.x; dy[k] = r.d.y; dz[k] = r.d.z;
        tmax[k] = r.tmax;
        valid |= 1u << k;
    }
    HG_HD HG_INLINE Ray ray(int k) const { return Ray{{ox[k], oy[k], oz[k]}, {dx[k], dy[k], dz[k]}, tmax[k]}; }
    // Rays first, first + 1, ... of arrays of n rays (fewer lanes at the end).
    HG_HD HG_INLINE static RayPacket of(const Vec3f* o, const Vec3f* d, const float* tmax, u64 n, u64 first) {
        RayPacket p;
        p.valid = 0;
        for (int k = 0; k < kPacketSize && first + k < n; ++k) p.set(k, Ray{o[first + k], d[first + k], tmax[first + k]});
        return p;
    }
};

namespace detail {

// Lanes of rays that hit nothing: a NaN or infinite origin or direction (as bvh_traverse) or a NaN tmax.
HG_HD HG_INLINE u32 packet_traceable(const RayPacket& p) {
    u32 m = 0;
    for (int k = 0; k < kPacketSize; ++k) {
        if (!((p.valid >> k) & 1u)) continue;
        const Ray r = p.ray(k);
        if (is_finite(r.o) && is_finite(r.d) && r.tmax == r.tmax) m |= 1u << k;
    }
    return m;
}

// The packet's rays one by one through the one-ray queries (a device, the compressed tree).
template <bool AnyHit, LeafIntersector Leaf, class FilterOf>
HG_HD HG_INLINE u32 packet_ray_by_ray(const BvhView& bvh, const Leaf& leaf, const RayPacket& p, Hit* hits,
                                      const FilterOf& filter) {
    u32 found = 0;
    for (int k = 0; k < kPacketSize; ++k) {
        hits[k].prim = kInvalidPrim;
        if (!((p.valid >> k) & 1u)) continue;
        const bool f = AnyHit ? bvh_any(bvh, leaf, p.ray(k), filter(k)) : bvh_closest(bvh, leaf, p.ray(k), &hits[k], filter(k));
        if (f) found |= 1u << k;
    }
    return found;
}

}  // namespace detail

// Closest hits (AnyHit = false: hits[k], found bit k) or occlusion (AnyHit = true: found bit k when
// ray k hits something in (0, tmax)). filter(k) gives ray k's hit filter (alpha cut-outs).
// Returns the mask of lanes that found a hit.
template <bool AnyHit, LeafIntersector Leaf, class FilterOf>
HG_HD HG_INLINE u32 bvh_traverse_packet(const BvhView& bvh, const Leaf& leaf, const RayPacket& p, Hit* hits,
                                        const FilterOf& filter) {
    for (int k = 0; k < kPacketSize; ++k) hits[k].prim = kInvalidPrim;
    u32 active = bvh.num_nodes == 0 ? 0u : detail::packet_traceable(p);
    u32 found = 0;
#if !HG_DEVICE_CODE && defined(__GNUC__)
    if (active == 0) return 0;
    typedef float fw __attribute__((vector_size(4 * kPacketSize)));
    typedef int iw __attribute__((vector_size(4 * kPacketSize)));
    auto load = [](const float* q) { fw v; __builtin_memcpy(&v, q, sizeof(fw)); return v; };
    auto vmin = [](fw a, fw b) { return a < b ? a : b; };
    auto vmax = [](fw a, fw b) { return a > b ? a : b; };
    auto bits = [](iw m) {
#if defined(__AVX__)
        static_assert(kPacketSize == 8, "movemask below assumes 8 lanes");
        return (u32)_mm256_movemask_ps((__m256)m);
#else
        u32 b = 0;
        for (int k = 0; k < kPacketSize; ++k) b |= m[k] ? 1u << k : 0u;
        return b;
#endif
    };
    // Per ray: the reciprocal direction (safe_rcp, as NodeRay) and the one-ray leaf test's set-up. Lanes
    // that are no ray (never written by the caller) are not read: they get a harmless stand-in.
    fw ox, oy, oz, ix, iy, iz;
    WatertightRay wr[kPacketSize];
    Ray rays[kPacketSize];
    float tmax_s[kPacketSize];
    for (int k = 0; k < kPacketSize; ++k) {
        const bool on = (active >> k) & 1u;
        rays[k] = on ? p.ray(k) : Ray{{0.f, 0.f, 0.f}, {0.f, 0.f, 1.f}, 0.f};
        ox[k] = rays[k].o.x; oy[k] = rays[k].o.y; oz[k] = rays[k].o.z;
        ix[k] = safe_rcp(rays[k].d.x); iy[k] = safe_rcp(rays[k].d.y); iz[k] = safe_rcp(rays[k].d.z);
        tmax_s[k] = rays[k].tmax;
        if (on) wr[k] = WatertightRay::make(rays[k].o, rays[k].d);
    }
    fw tmax = load(tmax_s);
    const fw zero = {};
    // The watertight test's per-ray constants as vectors, for rays that share its axis permutation.
    const WatertightRay& w0 = wr[lowest_bit(active)];
    bool same_axes = true;
    fw Ox, Oy, Oz, Sx, Sy, Sz;
    for (int k = 0; k < kPacketSize; ++k) {
        const WatertightRay& w = (active >> k) & 1u ? wr[k] : w0;
        same_axes = same_axes && w.kx == w0.kx && w.ky == w0.ky && w.kz == w0.kz;
        Ox[k] = w.ox; Oy[k] = w.oy; Oz[k] = w.oz; Sx[k] = w.sx; Sy[k] = w.sy; Sz[k] = w.sz;
    }
    // A stack entry: a child, the rays that entered its box and their entry distances (a popped entry
    // goes on with the rays whose entry is not beyond their closest hit so far).
    struct Entry { fw t; u32 ref, count, rays; };
    Entry stack[kBvhStackSize];
    int sp = 0;
    u32 ref = 0, count = 0, rays_in = active;
    for (;;) {
        if (count != 0) {
            const u32 m = rays_in & active;
            const u32 n_tri = blocks_for(leaf_triangles(count)), n_shape = blocks_for(leaf_shapes(count));
            // Triangles: all rays at once, one triangle at a time, when the rays share the watertight
            // test's axis permutation (coherent rays do); the same operations per ray as intersect_block.
            const bool simd = same_axes && (m & (m - 1)) != 0;
            if (simd) {
                for (u32 bi = ref, end = ref + n_tri; bi < end; ++bi) {
                    const TriBlock& b = bvh.blocks[bi];
                    for (int l = 0; l < kTriBlockWidth; ++l) {
                        const u32 prim = b.prim[l];
                        if (prim == kNoPrim) continue;
                        const fw Az = b.v[0][w0.kz][l] - Oz, Bz = b.v[1][w0.kz][l] - Oz, Cz = b.v[2][w0.kz][l] - Oz;
                        // every product rounded alone, as intersect_triangle (bvh/watertight.h)
                        const fw Ax = (b.v[0][w0.kx][l] - Ox) - rounded(Sx * Az), Ay = (b.v[0][w0.ky][l] - Oy) - rounded(Sy * Az);
                        const fw Bx = (b.v[1][w0.kx][l] - Ox) - rounded(Sx * Bz), By = (b.v[1][w0.ky][l] - Oy) - rounded(Sy * Bz);
                        const fw Cx = (b.v[2][w0.kx][l] - Ox) - rounded(Sx * Cz), Cy = (b.v[2][w0.ky][l] - Oy) - rounded(Sy * Cz);
                        const fw U = rounded(Cx * By) - rounded(Cy * Bx), V = rounded(Ax * Cy) - rounded(Ay * Cx),
                                 W = rounded(Bx * Ay) - rounded(By * Ax);
                        const fw det = U + V + W;
                        const fw T = (rounded(rounded(U * Az) + rounded(V * Bz)) + rounded(W * Cz)) * Sz;
                        const iw inside = ((U >= zero) & (V >= zero) & (W >= zero)) | ((U <= zero) & (V <= zero) & (W <= zero));
                        const fw lim = det * tmax;
                        const iw in_range = ((det < zero) & (T < zero) & (T >= lim)) | ((det > zero) & (T > zero) & (T <= lim));
                        u32 hm = bits(inside & in_range) & m & active;
                        if (hm == 0) continue;
                        const fw inv = 1.0f / det;
                        const fw t = T * inv, b1 = V * inv, b2 = W * inv;
                        for (; hm; hm &= hm - 1) {
                            const int k = lowest_bit(hm);
                            if (!filter(k)(prim, b1[k], b2[k])) continue;
                            found |= 1u << k;
                            hits[k].t = t[k]; hits[k].b1 = b1[k]; hits[k].b2 = b2[k]; hits[k].prim = prim;
                            hits[k].block = block_ref(&b, l);
                            if (AnyHit) active &= ~(1u << k);
                            else tmax_s[k] = t[k];
                        }
                        tmax = load(tmax_s);
                    }
                }
            }
            // Shape primitives (and, without the shared permutation, the triangles too): ray by ray.
            if (!simd || n_shape != 0) {
                const u32 first = simd ? ref + n_tri : ref, nt = simd ? 0u : n_tri;
                for (u32 mm = m & active; mm; mm &= mm - 1) {
                    const int k = lowest_bit(mm);
                    bool f = (found >> k) & 1u;
                    float tk = tmax_s[k];
                    const bool done = intersect_leaf<AnyHit>(leaf, bvh.blocks, first, nt, n_shape, wr[k], rays[k], tk, f,
                                                             &hits[k], filter(k));
                    if (f) found |= 1u << k;
                    if (AnyHit && done) active &= ~(1u << k);  // occluded: this ray is finished
                    tmax_s[k] = tk;
                }
                tmax = load(tmax_s);
            }
            if (AnyHit && active == 0) return found;
        } else {
            const BvhWideNode& n = bvh.nodes[ref];
            Entry hit_children[kBvhWidth];
            float key[kBvhWidth];
            int nh = 0;
            u32 cand = 0;  // the non-empty children
            for (int c = 0; c < kBvhWidth; ++c) cand |= n.count[c] != kEmptySlot ? 1u << c : 0u;
            for (; cand; cand &= cand - 1) {
                const int c = lowest_bit(cand);
                // Robust slab test per ray (the one-ray test's planes and 1 + 2 gamma(3) widening).
                const fw t0x = (n.lo_x[c] - ox) * ix, t1x = (n.hi_x[c] - ox) * ix;
                const fw t0y = (n.lo_y[c] - oy) * iy, t1y = (n.hi_y[c] - oy) * iy;
                const fw t0z = (n.lo_z[c] - oz) * iz, t1z = (n.hi_z[c] - oz) * iz;
                const fw tn = vmax(vmax(vmin(t0x, t1x), vmin(t0y, t1y)), vmax(vmin(t0z, t1z), zero));
                const fw tf = vmin(vmin(vmax(t0x, t1x), vmax(t0y, t1y)), vmin(vmax(t0z, t1z), tmax));
                const u32 hm = bits((tn <= tf * 1.0000004f) & (tn < kInf)) & rays_in & active;
                if (hm == 0) continue;
                float kmin = kInf;  // the packet's nearest entry
                for (u32 m = hm; m; m &= m - 1) kmin = minf(kmin, tn[lowest_bit(m)]);
                Entry e{tn, n.child[c], n.count[c], hm};
                int j = nh++;  // near-to-far by the packet's nearest entry (any order for any hit)
                if (!AnyHit)
                    while (j > 0 && key[j - 1] > kmin) { hit_children[j] = hit_children[j - 1]; key[j] = key[j - 1]; --j; }
                hit_children[j] = e;
                key[j] = kmin;
            }
            if (nh > 0) {
                for (int k = nh - 1; k >= 1 && sp < kBvhStackSize; --k) stack[sp++] = hit_children[k];
                ref = hit_children[0].ref; count = hit_children[0].count;
                rays_in = hit_children[0].rays;
                continue;
            }
        }
        // pop the next entry that some ray still needs: entered before that ray's closest hit
        for (;;) {
            if (sp == 0) return found;
            const Entry& e = stack[--sp];
            const u32 still = bits(e.t <= tmax) & e.rays & active;
            if (still) { ref = e.ref; count = e.count; rays_in = still; break; }
        }
    }
#else
    (void)active; (void)found;
    return detail::packet_ray_by_ray<AnyHit>(bvh, leaf, p, hits, filter);
#endif
}

// The kernels' packet queries: the compressed tree (and a device) runs the rays one by one.
template <LeafIntersector Leaf, class FilterOf>
HG_HD HG_INLINE u32 bvh_closest_packet(const BvhView& bvh, const Leaf& leaf, const RayPacket& p, Hit* hits, const FilterOf& filter) {
    if (bvh.cw_nodes) return detail::packet_ray_by_ray<false>(bvh, leaf, p, hits, filter);
    return bvh_traverse_packet<false>(bvh, leaf, p, hits, filter);
}
template <LeafIntersector Leaf, class FilterOf>
HG_HD HG_INLINE u32 bvh_any_packet(const BvhView& bvh, const Leaf& leaf, const RayPacket& p, const FilterOf& filter) {
    Hit hits[kPacketSize];
    if (bvh.cw_nodes) return detail::packet_ray_by_ray<true>(bvh, leaf, p, hits, filter);
    return bvh_traverse_packet<true>(bvh, leaf, p, hits, filter);
}

}  // namespace hg
