// The CPU passes' library (CMakeLists.txt: hybridgi_cpu_passes): besides the passes, one per
// integrator unit, the thread count they run with, set by the module's dispatch (render_cpu.cpp).
#define HG_PASSES_ELSEWHERE
#include "render_cpu.h"

namespace hg::cpu {
void set_pass_threads(int n) { set_num_threads(n); }
}  // namespace hg::cpu
