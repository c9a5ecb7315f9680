// Small fixed-size vector math shared by host and device code.
#pragma once
#include <cmath>
#include "device.h"

namespace hg {

constexpr float kPi = 3.14159265358979323846f;
constexpr float kInvPi = 0.31830988618379067154f;
constexpr float kInf = __builtin_huge_valf();

struct Vec2f { float x, y; };

struct Vec3f {
    float x, y, z;
    HG_HD HG_INLINE float operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
    HG_HD HG_INLINE float& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }
};

HG_HD HG_INLINE Vec3f vec3(float x, float y, float z) { return Vec3f{x, y, z}; }
HG_HD HG_INLINE Vec3f vec3(float v) { return Vec3f{v, v, v}; }
HG_HD HG_INLINE Vec3f operator+(Vec3f a, Vec3f b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
HG_HD HG_INLINE Vec3f operator-(Vec3f a, Vec3f b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
HG_HD HG_INLINE Vec3f operator-(Vec3f a) { return {-a.x, -a.y, -a.z}; }
HG_HD HG_INLINE Vec3f operator*(Vec3f a, Vec3f b) { return {a.x * b.x, a.y * b.y, a.z * b.z}; }
HG_HD HG_INLINE Vec3f operator*(Vec3f a, float s) { return {a.x * s, a.y * s, a.z * s}; }
HG_HD HG_INLINE Vec3f operator*(float s, Vec3f a) { return {a.x * s, a.y * s, a.z * s}; }
HG_HD HG_INLINE Vec3f operator/(Vec3f a, float s) { float r = 1.0f / s; return a * r; }
HG_HD HG_INLINE Vec3f& operator+=(Vec3f& a, Vec3f b) { a = a + b; return a; }
HG_HD HG_INLINE Vec3f& operator*=(Vec3f& a, Vec3f b) { a = a * b; return a; }
HG_HD HG_INLINE Vec3f& operator*=(Vec3f& a, float s) { a = a * s; return a; }
HG_HD HG_INLINE float dot(Vec3f a, Vec3f b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
HG_HD HG_INLINE Vec3f cross(Vec3f a, Vec3f b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
HG_HD HG_INLINE float length(Vec3f a) { return sqrtf(dot(a, a)); }
HG_HD HG_INLINE Vec3f normalize(Vec3f a) { return a / length(a); }
// min/max as plain compares: one minss/maxss instruction. fminf/fmaxf carry
// NaN rules that make GCC call libm, which cost 30% of traversal time.
HG_HD HG_INLINE float minf(float a, float b) { return a < b ? a : b; }
HG_HD HG_INLINE float maxf(float a, float b) { return a > b ? a : b; }
HG_HD HG_INLINE Vec3f vmin(Vec3f a, Vec3f b) { return {minf(a.x, b.x), minf(a.y, b.y), minf(a.z, b.z)}; }
HG_HD HG_INLINE Vec3f vmax(Vec3f a, Vec3f b) { return {maxf(a.x, b.x), maxf(a.y, b.y), maxf(a.z, b.z)}; }
HG_HD HG_INLINE float max_component(Vec3f a) { return maxf(a.x, maxf(a.y, a.z)); }
HG_HD HG_INLINE Vec3f vabs(Vec3f a) { return {fabsf(a.x), fabsf(a.y), fabsf(a.z)}; }
// x - x is 0 for finite x and NaN for inf/NaN (no -ffast-math anywhere).
HG_HD HG_INLINE bool is_finite(Vec3f a) { return (a.x - a.x) == 0.f && (a.y - a.y) == 0.f && (a.z - a.z) == 0.f; }
HG_HD HG_INLINE bool is_black(Vec3f a) { return a.x == 0.f && a.y == 0.f && a.z == 0.f; }
HG_HD HG_INLINE float sqr(float x) { return x * x; }
// 1/d where a zero component gets a tiny stand-in, so slab products never
// form 0 * inf = NaN.
HG_HD HG_INLINE float safe_rcp(float d) { return 1.f / (fabsf(d) > 1e-20f ? d : copysignf(1e-20f, d)); }
// Index of the lowest set bit (x != 0).
HG_HD HG_INLINE int lowest_bit(u32 x) {
#if HG_DEVICE_CODE && defined(__CUDA_ARCH__)
    return __ffs(x) - 1;
#else
    return __builtin_ctz(x);
#endif
}
template <class T> HG_HD HG_INLINE T hg_min(T a, T b) { return a < b ? a : b; }
template <class T> HG_HD HG_INLINE T hg_max(T a, T b) { return a > b ? a : b; }
template <class T> HG_HD HG_INLINE T clamp(T v, T lo, T hi) { return v < lo ? lo : (v > hi ? hi : v); }

// Orthonormal basis around a unit normal (Duff et al. 2017, "Building an
// Orthonormal Basis, Revisited"): branchless and continuous except at n.z = -1.
struct Frame {
    Vec3f s, t, n;
    HG_HD HG_INLINE static Frame from_normal(Vec3f n) {
        float sign = copysignf(1.0f, n.z);
        float a = -1.0f / (sign + n.z);
        float b = n.x * n.y * a;
        Frame f;
        f.s = {1.0f + sign * n.x * n.x * a, sign * b, -sign * n.x};
        f.t = {b, sign + n.y * n.y * a, -n.y};
        f.n = n;
        return f;
    }
    HG_HD HG_INLINE Vec3f to_local(Vec3f v) const { return {dot(v, s), dot(v, t), dot(v, n)}; }
    HG_HD HG_INLINE Vec3f to_world(Vec3f v) const { return s * v.x + t * v.y + n * v.z; }
};

constexpr float kInvSqrtPi = 0.56418958354775628695f;

// erf^-1 on (-1, 1): Giles 2010, "Approximating the erfinv function" (GPU Gems 4,
// single precision), polished by one Newton step on erf.
HG_HD HG_INLINE float erfinv_approx(float x) {
    float w = -logf((1.f - x) * (1.f + x)), p;
    if (w < 5.f) {
        w -= 2.5f;
        p = 2.81022636e-08f;
        p = 3.43273939e-07f + p * w; p = -3.5233877e-06f + p * w; p = -4.39150654e-06f + p * w;
        p = 0.00021858087f + p * w;  p = -0.00125372503f + p * w; p = -0.00417768164f + p * w;
        p = 0.246640727f + p * w;    p = 1.50140941f + p * w;
    } else {
        w = sqrtf(w) - 3.f;
        p = -0.000200214257f;
        p = 0.000100950558f + p * w; p = 0.00134934322f + p * w; p = -0.00367342844f + p * w;
        p = 0.00573950773f + p * w;  p = -0.0076224613f + p * w; p = 0.00943887047f + p * w;
        p = 1.00167406f + p * w;     p = 2.83297682f + p * w;
    }
    float y = p * x;
    float d = 2.f * kInvSqrtPi * expf(-y * y);
    return d > 0.f ? y - (erff(y) - x) / d : y;
}

// 3x4 row-major affine maps (shapes' and heterogeneous media's to_world / to_object).
HG_HD HG_INLINE Vec3f xform_point(const float* m, Vec3f p) {
    return {m[0] * p.x + m[1] * p.y + m[2] * p.z + m[3], m[4] * p.x + m[5] * p.y + m[6] * p.z + m[7],
            m[8] * p.x + m[9] * p.y + m[10] * p.z + m[11]};
}
HG_HD HG_INLINE Vec3f xform_vector(const float* m, Vec3f v) {
    return {m[0] * v.x + m[1] * v.y + m[2] * v.z, m[4] * v.x + m[5] * v.y + m[6] * v.z,
            m[8] * v.x + m[9] * v.y + m[10] * v.z};
}

struct Ray {
    Vec3f o, d;
    float tmax;
};

}  // namespace hg
