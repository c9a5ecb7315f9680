// One integrator's CUDA pass in its own translation unit. CMakeLists.txt compiles
// this file once per registered integrator (a generated unit per integrator
// defines HG_PASS_INTEGRATOR, its enumerator, and includes this file).
#ifndef HG_PASS_INTEGRATOR
#error "compiled through the generated per-integrator units (CMakeLists.txt), which define HG_PASS_INTEGRATOR"
#endif
#include "render_cuda.cuh"

namespace hg::cuda {
template status_t integrator_pass<HG_PASS_INTEGRATOR>(const SceneView&, const CameraRecord&, FilmView, const PassParams&,
                                                      const PipelineBuffers*);
}  // namespace hg::cuda
