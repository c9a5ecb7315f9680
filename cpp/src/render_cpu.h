// The CPU backend's view of the shared render kernels: what every CPU unit that
// includes them must agree on (the wave size below is part of inline code, so it
// is defined in one place). Included by render_cpu.cpp (the entry point and the
// dispatch) and render_cpu_pass.cpp (one integrator's pass per unit).
#pragma once
#include <memory>
#include "hybridgi/parallel/parallel_cpu.h"
#define HG_BACKEND cpu
#define HG_PACKET_PRIMARY 1     // camera rays in packets of a 4x2 pixel tile (bvh/packet.h; render_kernels.inl)
#define HG_PIPELINE_WAVE (1u << 16)  // work per wave (batches of iterations for small images); paths in flight: 256 per thread
// The pass units are a shared library of their own (CMakeLists.txt: built with FMA contraction, and
// with hidden visibility so that their inline code is never merged with the module's): what it exports.
#define HG_PASS_EXPORT __attribute__((visibility("default")))
#include "render_kernels.inl"
#include "render_api.h"

namespace hg::cpu {
// The library keeps its own copy of the calling thread's thread count (parallel_cpu.h: an inline
// function's thread_local, which hidden visibility does not share with the module): the dispatch sets
// it before each pass (render_cpu.cpp).
HG_PASS_EXPORT void set_pass_threads(int n);
}  // namespace hg::cpu
