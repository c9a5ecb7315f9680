// Pinhole perspective camera (Mitsuba's convention: camera space x left, y up,
// z forward; film (0,0) is the top-left corner). Primary rays are jittered
// uniformly inside the pixel: the box filter h(p) of the paper's eq. 10.
#pragma once
#include "../core/math.h"
#include "../core/records.h"

namespace hg {

HG_HD HG_INLINE Vec3f camera_origin(const CameraRecord& c) { return {c.to_world[3], c.to_world[7], c.to_world[11]}; }

HG_HD HG_INLINE Ray camera_ray(const CameraRecord& c, float fx, float fy) {
    // fx, fy in [0,1): position on the film.
    Vec3f dc = {(1.f - 2.f * fx) * c.tan_half_x, (1.f - 2.f * fy) * c.tan_half_y, 1.f};
    const float* m = c.to_world;
    Vec3f d = {m[0] * dc.x + m[1] * dc.y + m[2] * dc.z,
               m[4] * dc.x + m[5] * dc.y + m[6] * dc.z,
               m[8] * dc.x + m[9] * dc.y + m[10] * dc.z};
    Ray r;
    r.o = camera_origin(c);
    r.d = normalize(d);
    r.tmax = kInf;
    return r;
}

// The camera seen from a scene point (light tracing, BDPT t = 1). Importance
// of a pinhole with a box-filtered film: a pixel's value is the mean of L over
// its area on the image plane z = 1, and d(omega) = cos^3(theta) dA there, so
// W_e(omega) = 1 / (A_film cos^3 theta) when every pixel gets one sample per
// iteration (A_film = 4 tan_x tan_y; Veach 1997 §10.2, pbrt-v3 §16.1.1 with
// the cosine at the camera kept out). The same value is the solid-angle
// density of the camera's primary rays over the whole film, which BDPT's MIS
// weights use. With a reconstruction filter wider than a pixel (camera/filter.h)
// the film is extended by the filter's reach beyond the border pixels' centres,
// where eye rays of those pixels also go: points seen there are valid and are
// splatted to the border pixels. Assumes an orthonormal camera frame (rotations
// and mirrors).
struct CameraLook {
    float importance;  // W_e = pdf of the direction, per solid angle
    float film_x, film_y;  // film position in pixels ((0, 0) the top-left corner)
    bool valid;        // in front of the camera and inside the (extended) film
};

HG_HD HG_INLINE CameraLook camera_look(const CameraRecord& c, Vec3f p) {
    CameraLook r{0.f, 0.f, 0.f, false};
    const float* m = c.to_world;
    Vec3f d = p - camera_origin(c);
    // camera space: the transpose of the (orthonormal) rotation part
    Vec3f l = {m[0] * d.x + m[4] * d.y + m[8] * d.z, m[1] * d.x + m[5] * d.y + m[9] * d.z,
               m[2] * d.x + m[6] * d.y + m[10] * d.z};
    if (!(l.z > 0.f)) return r;
    float fx = 0.5f * (1.f - l.x / (l.z * c.tan_half_x)), fy = 0.5f * (1.f - l.y / (l.z * c.tan_half_y));
    r.film_x = fx * c.width;
    r.film_y = fy * c.height;
    const float e = c.filter_radius > 0.5f ? c.filter_radius - 0.5f : 0.f;  // beyond the film's edge, in pixels
    if (!(r.film_x >= -e && r.film_x < c.width + e && r.film_y >= -e && r.film_y < c.height + e)) return r;
    float cos_t = l.z / length(l);
    r.importance = 1.f / (4.f * c.tan_half_x * c.tan_half_y * cos_t * cos_t * cos_t);
    r.valid = true;
    return r;
}

// Solid-angle density of the primary ray along unit direction d (world), the
// same W_e as camera_look (0 outside the extended film). MIS uses it as the
// eye strategy's density; the filter's fall-off at the border is left out.
HG_HD HG_INLINE float camera_pdf_dir(const CameraRecord& c, Vec3f d) {
    CameraLook l = camera_look(c, camera_origin(c) + d);
    return l.valid ? l.importance : 0.f;
}

}  // namespace hg
