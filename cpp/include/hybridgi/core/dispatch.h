// The one dispatch helper for closed sets: calls fn(TypeTag<K>{}) for the
// runtime tag k, so each type's code stays in its own file and no vtable is
// needed on the device (cf. pbrt-v4 TaggedPointer::Dispatch).
#pragma once
#include "device.h"

namespace hg {

template <u32 K> struct TypeTag { static constexpr u32 value = K; };

template <u32 N, u32 K = 0, class F>
HG_HD HG_INLINE auto dispatch(u32 k, F&& fn) {
    if constexpr (K + 1 == N) {
        return fn(TypeTag<K>{});
    } else {
        if (k == K) return fn(TypeTag<K>{});
        return dispatch<N, K + 1>(k, fn);
    }
}

}  // namespace hg
