// Compressed 8-wide BVH for GPU traversal, after Ylitie, Karras & Laine 2017,
// "Efficient Incoherent Ray Traversal on GPUs Through Compressed Wide BVHs"
// (HPG 2017), §3: an 80-byte node holds its children's boxes quantized to
// 8 bits per plane on a per-node grid (origin + power-of-two scale per axis),
// one base index for the child nodes (interior children are contiguous, so a
// child's index is the base plus the number of interior children in lower
// slots) and one for the leaf blocks, plus a meta byte per child.
//
// Differences from the paper (our leaves are TriBlocks, bvh/tri_block.h):
// a leaf child's meta byte counts its triangle blocks (low nibble) and shape
// blocks (high nibble); a node's leaf children's blocks follow each other in
// slot order from `block_base`, so a leaf's offset is the sum of the counts
// in lower slots. Interior and empty slots have meta 0 (imask tells them
// apart). The blocks are copied into a layout of their own (the wide tree's
// blocks are laid out depth-first, not per node).
//
// Conversion (device-portable like refit.h: host driver over parallel_for /
// exclusive_scan kernels that see raw pointers only): one compressed node per
// wide node, renumbered so that siblings are contiguous:
//   1. per wide node: children assigned to slots (octant order, below), the
//      number of interior children and of leaf blocks; checks (reduce);
//   2. exclusive scans of both counts: node w's children start at
//      1 + scan(interior)[w], its leaf blocks at scan(blocks)[w];
//   3. each node scatters its interior children's new indices (root -> 0);
//   4. each node writes its compressed node at its new index and copies its
//      leaf blocks.
// Every step is per-node integer work, so the result does not depend on the
// schedule or the backend (tested: bit-identical for 1 and 2 threads).
#pragma once
#include "wide.h"
#include "../parallel/buffer.h"

namespace hg {

struct alignas(16) CwNode {
    float p[3];          // grid origin (the node box's lower corner)
    signed char e[3];    // per-axis scale 2^e
    unsigned char imask; // bit i: slot i is an interior child
    u32 child_base;      // index of the first interior child
    u32 block_base;      // first leaf block (in the compressed tree's block array)
    unsigned char meta[8];  // leaves: triangle blocks | shape blocks << 4; interior and empty: 0
    unsigned char qlo[3][8], qhi[3][8];  // [axis][slot]: plane = p + q * 2^e
};
static_assert(sizeof(CwNode) == 80, "CwNode layout (Ylitie et al. 2017: 80-byte nodes)");

constexpr int kCwMinExp = -126;  // 2^e stays a normal float
constexpr int kCwMaxExp = 120;   // 255 * 2^120 is still finite
constexpr u32 kCwMaxLeafBlocks = 15;  // per kind in a meta nibble

// 2^e for e in [kCwMinExp, kCwMaxExp], built from the exponent bits.
HG_HD HG_INLINE float cw_exp2(int e) {
    u32 bits = (u32)(e + 127) << 23;
    float f;
    __builtin_memcpy(&f, &bits, 4);
    return f;
}
// A quantized plane in world space. q * 2^e is exact (8 bits times a power of
// two, a normal float), so this rounds once, identically with or without a
// fused multiply-add: the conversion and the traversal (CPU or GPU) get the
// same float, and the conversion checks that float against the real box.
HG_HD HG_INLINE float cw_plane(float p, u32 q, float s) { return p + (float)q * s; }

// Smallest exponent whose 255-step grid from p reaches hi; kCwMaxExp + 1 if none.
HG_HD HG_INLINE int cw_exponent(float p, float hi) {
    const float ext = (hi - p) * (1.f / 255.f);
    int e = kCwMinExp;
    if (ext > 0.f) {
        u32 bits;
        __builtin_memcpy(&bits, &ext, 4);
        e = (int)((bits >> 23) & 255u) - 127 - 1;  // floor(log2) - 1: an estimate from below
        if (e < kCwMinExp) e = kCwMinExp;
        if (e > kCwMaxExp) e = kCwMaxExp;
    }
    // smallest e that fits: step down while e - 1 still fits, up while e does not
    while (e > kCwMinExp && cw_plane(p, 255u, cw_exp2(e - 1)) >= hi) --e;
    while (e <= kCwMaxExp && !(cw_plane(p, 255u, cw_exp2(e)) >= hi)) ++e;
    return e;
}
// Conservative quantization (the paper's floor / ceil, made exact against the
// float the traversal computes): the largest q with plane(q) <= lo, the
// smallest with plane(q) >= hi. plane() is monotone in q, so both are unique.
HG_HD HG_INLINE u32 cw_quantize_lo(float p, float s, float lo) {
    float x = (lo - p) * (1.f / s);
    x = x < 0.f ? 0.f : (x > 255.f ? 255.f : x);
    u32 q = (u32)x;
    while (q < 255u && cw_plane(p, q + 1, s) <= lo) ++q;
    while (q > 0u && cw_plane(p, q, s) > lo) --q;
    return q;
}
HG_HD HG_INLINE u32 cw_quantize_hi(float p, float s, float hi) {
    float x = (hi - p) * (1.f / s);
    x = x < 0.f ? 0.f : (x > 255.f ? 255.f : x);
    u32 q = (u32)x;
    if ((float)q < x && q < 255u) ++q;
    while (q > 0u && cw_plane(p, q - 1, s) >= hi) --q;
    while (q < 255u && cw_plane(p, q, s) < hi) ++q;
    return q;
}

// Child slot order (the paper's §3.3 in spirit, our own greedy assignment):
// slot s is meant to be visited first by rays whose direction octant is s
// (bit a of s set: d_a < 0), so it should hold the child farthest along
// v_s = (bit a set ? +1 : -1), i.e. farthest against such rays. The traversal
// visits slot (rank ^ octant) in rank order 0..7, an approximate front-to-back
// order without sorting. Greedy: repeatedly take the best (child, slot) pair
// left; ties go to the lower child, then the lower slot (deterministic).
// Returns per slot the wide lane it holds (4 bits each; 0xf: empty).
HG_HD HG_INLINE u32 cw_assign_slots(const BvhWideNode& n) {
    float cx[kBvhWidth] = {}, cy[kBvhWidth] = {}, cz[kBvhWidth] = {};
    float mx = 0.f, my = 0.f, mz = 0.f;
    int nk = 0;
    u32 lanes = 0;
    for (int i = 0; i < kBvhWidth; ++i) {
        if (n.count[i] == kEmptySlot) continue;
        cx[i] = 0.5f * n.lo_x[i] + 0.5f * n.hi_x[i];
        cy[i] = 0.5f * n.lo_y[i] + 0.5f * n.hi_y[i];
        cz[i] = 0.5f * n.lo_z[i] + 0.5f * n.hi_z[i];
        mx += cx[i]; my += cy[i]; mz += cz[i];
        ++nk;
        lanes |= 1u << i;
    }
    u32 perm = 0xffffffffu;
    if (nk == 0) return perm;
    mx /= (float)nk; my /= (float)nk; mz /= (float)nk;
    u32 free_slots = 0xffu;
    for (int k = 0; k < nk; ++k) {
        float best = -kInf;
        int bc = -1, bs = -1;
        for (u32 m = lanes; m; m &= m - 1) {
            const int c = lowest_bit(m);
            const float dx = cx[c] - mx, dy = cy[c] - my, dz = cz[c] - mz;
            for (u32 f = free_slots; f; f &= f - 1) {
                const int s = lowest_bit(f);
                const float score = ((s & 1) ? dx : -dx) + ((s & 2) ? dy : -dy) + ((s & 4) ? dz : -dz);
                if (score > best || bc < 0) { best = score; bc = c; bs = s; }
            }
        }
        lanes &= ~(1u << bc);
        free_slots &= ~(1u << bs);
        perm = (perm & ~(0xfu << (4 * bs))) | ((u32)bc << (4 * bs));
    }
    return perm;
}
HG_HD HG_INLINE int cw_slot_lane(u32 perm, int slot) { return (int)((perm >> (4 * slot)) & 0xfu); }

// The node's grid: origin = lower corner of the union of its children, and
// the exponents; false if a box is not finite or no exponent fits (a node
// spanning more than about 1.7e38: the caller keeps the wide traversal).
HG_HD HG_INLINE bool cw_grid(const BvhWideNode& n, float p[3], int e[3]) {
    float lo[3] = {kInf, kInf, kInf}, hi[3] = {-kInf, -kInf, -kInf};
    bool any = false;
    for (int i = 0; i < kBvhWidth; ++i) {
        if (n.count[i] == kEmptySlot) continue;
        const float l[3] = {n.lo_x[i], n.lo_y[i], n.lo_z[i]}, h[3] = {n.hi_x[i], n.hi_y[i], n.hi_z[i]};
        for (int a = 0; a < 3; ++a) {
            if (!(l[a] - l[a] == 0.f) || !(h[a] - h[a] == 0.f) || !(l[a] <= h[a])) return false;
            lo[a] = minf(lo[a], l[a]);
            hi[a] = maxf(hi[a], h[a]);
        }
        any = true;
    }
    if (!any) return false;
    for (int a = 0; a < 3; ++a) {
        p[a] = lo[a];
        e[a] = cw_exponent(lo[a], hi[a]);
        if (e[a] > kCwMaxExp) return false;
    }
    return true;
}

// Scratch and output of the conversion (backend memory).
template <class B>
struct CwbvhBuffers {
    BackendArray<B, CwNode> nodes;
    BackendArray<B, TriBlock> blocks;
    BackendArray<B, u32> interior, leaf_blocks, perm, new_index;
    u32 num_nodes = 0, num_blocks = 0;
};

// Why a conversion can fail (bits; the caller keeps the wide traversal).
enum CwbvhError : u32 {
    kCwErrLeafTooLarge = 1u,  // a leaf with more than 15 blocks of triangles or of shapes
    kCwErrGrid = 2u,          // non-finite boxes, or a node too large for the 8-bit grid
    kCwErrTree = 4u,          // not a tree (interior children != nodes - 1, or blocks out of range)
};

// Converts wide nodes [0, num_nodes) (root 0) and their blocks into bufs
// (backend memory in, backend memory out). Returns the backend status; *error
// gets CwbvhError bits (0: converted).
template <class B>
typename B::status_t build_cwbvh(CwbvhBuffers<B>& bufs, const BvhWideNode* wide, u32 num_nodes, const TriBlock* blocks,
                                 u32 num_blocks, u32* error) {
    *error = 0;
    bufs.num_nodes = bufs.num_blocks = 0;
    if (num_nodes == 0) return B::success();
#define HG_CWTRY(x) do { auto s_ = (x); if (!B::ok(s_)) return s_; } while (0)
    HG_CWTRY(bufs.interior.reserve(num_nodes));
    HG_CWTRY(bufs.leaf_blocks.reserve(num_nodes));
    HG_CWTRY(bufs.perm.reserve(num_nodes));
    HG_CWTRY(bufs.new_index.reserve(num_nodes));
    u32* interior = bufs.interior.get();
    u32* nblk = bufs.leaf_blocks.get();
    u32* perm = bufs.perm.get();
    u32* new_index = bufs.new_index.get();
    // 1. slots, counts, checks
    HG_CWTRY(B::parallel_for(num_nodes, [=] HG_HD(u64 w) {
        const BvhWideNode& n = wide[w];
        u32 ni = 0, nb = 0;
        for (int i = 0; i < kBvhWidth; ++i) {
            const u32 c = n.count[i];
            if (c == kEmptySlot) continue;
            if (c == 0) { ++ni; continue; }
            nb += blocks_for(leaf_triangles(c)) + blocks_for(leaf_shapes(c));
        }
        interior[w] = ni;
        nblk[w] = nb;
        perm[w] = cw_assign_slots(n);
    }));
    u32 err = 0;
    HG_CWTRY(B::parallel_reduce(num_nodes, 0u, [=] HG_HD(u64 b, u64 e) {
        u32 bad = 0;
        for (u64 w = b; w < e; ++w) {
            const BvhWideNode& n = wide[w];
            for (int i = 0; i < kBvhWidth; ++i) {
                const u32 c = n.count[i];
                if (c == kEmptySlot) continue;
                if (c == 0) { if (n.child[i] == 0 || n.child[i] >= num_nodes) bad |= kCwErrTree; continue; }
                const u32 tb = blocks_for(leaf_triangles(c)), sb = blocks_for(leaf_shapes(c));
                if (tb > kCwMaxLeafBlocks || sb > kCwMaxLeafBlocks) bad |= kCwErrLeafTooLarge;
                if ((u64)n.child[i] + tb + sb > num_blocks) bad |= kCwErrTree;
            }
            float p[3];
            int ex[3];
            if (!cw_grid(n, p, ex)) bad |= kCwErrGrid;
        }
        return bad;
    }, [] HG_HD(u32 a, u32 b) { return a | b; }, &err));
    // 2. scans
    u32 total_interior = 0, total_blocks = 0;
    HG_CWTRY(B::exclusive_scan(interior, num_nodes, &total_interior));
    HG_CWTRY(B::exclusive_scan(nblk, num_nodes, &total_blocks));
    if (total_interior != num_nodes - 1 || total_blocks > num_blocks) err |= kCwErrTree;
    if (err) { *error = err; return B::success(); }
    HG_CWTRY(bufs.nodes.reserve(num_nodes));
    HG_CWTRY(bufs.blocks.reserve(total_blocks));
    CwNode* out = bufs.nodes.get();
    TriBlock* out_blocks = bufs.blocks.get();
    // 3. new indices: children of w at 1 + scan(interior)[w], in slot order
    HG_CWTRY(B::parallel_for(num_nodes, [=] HG_HD(u64 w) {
        const BvhWideNode& n = wide[w];
        if (w == 0) new_index[0] = 0;
        u32 k = 1 + interior[w];
        for (int s = 0; s < kBvhWidth; ++s) {
            const int lane = cw_slot_lane(perm[w], s);
            if (lane < kBvhWidth && n.count[lane] == 0) new_index[n.child[lane]] = k++;
        }
    }));
    // 4. nodes and their leaf blocks
    HG_CWTRY(B::parallel_for(num_nodes, [=] HG_HD(u64 w) {
        const BvhWideNode& n = wide[w];
        CwNode c;
        int ex[3];
        cw_grid(n, c.p, ex);
        float s[3];
        for (int a = 0; a < 3; ++a) { c.e[a] = (signed char)ex[a]; s[a] = cw_exp2(ex[a]); }
        c.imask = 0;
        c.child_base = 1 + interior[w];
        c.block_base = nblk[w];
        u32 off = c.block_base;
        for (int slot = 0; slot < kBvhWidth; ++slot) {
            const int lane = cw_slot_lane(perm[w], slot);
            c.meta[slot] = 0;
            for (int a = 0; a < 3; ++a) { c.qlo[a][slot] = 255; c.qhi[a][slot] = 0; }
            if (lane >= kBvhWidth) continue;
            const float l[3] = {n.lo_x[lane], n.lo_y[lane], n.lo_z[lane]}, h[3] = {n.hi_x[lane], n.hi_y[lane], n.hi_z[lane]};
            for (int a = 0; a < 3; ++a) {
                c.qlo[a][slot] = (unsigned char)cw_quantize_lo(c.p[a], s[a], l[a]);
                c.qhi[a][slot] = (unsigned char)cw_quantize_hi(c.p[a], s[a], h[a]);
            }
            const u32 cnt = n.count[lane];
            if (cnt == 0) { c.imask |= (unsigned char)(1u << slot); continue; }
            const u32 tb = blocks_for(leaf_triangles(cnt)), sb = blocks_for(leaf_shapes(cnt));
            c.meta[slot] = (unsigned char)(tb | (sb << 4));
            for (u32 k = 0; k < tb + sb; ++k) out_blocks[off + k] = blocks[n.child[lane] + k];
            off += tb + sb;
        }
        out[new_index[w]] = c;
    }));
    HG_CWTRY(B::synchronize());
#undef HG_CWTRY
    bufs.num_nodes = num_nodes;
    bufs.num_blocks = total_blocks;
    return B::success();
}

}  // namespace hg
