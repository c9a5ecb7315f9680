// Helpers shared by the nanobind binding files (host only): NumPy array
// aliases, arrays handed to Python, argument checks that protect memory.
#pragma once
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/optional.h>
#include <cstddef>
#include <stdexcept>
#include <string>
#include <vector>

#include "hybridgi/core/math.h"

namespace hg::bind {

namespace nb = nanobind;

template <class T> using In = nb::ndarray<const T, nb::c_contig, nb::device::cpu>;
template <class T> using Out = nb::ndarray<nb::numpy, T>;

// A NumPy array that owns the vector's storage.
template <class T>
Out<T> make_array(std::vector<T>&& v, std::initializer_list<size_t> shape) {
    auto* heap = new std::vector<T>(std::move(v));
    nb::capsule owner(heap, [](void* p) noexcept { delete static_cast<std::vector<T>*>(p); });
    return Out<T>(heap->data(), shape, owner);
}

inline void require(bool ok, const std::string& msg) { if (!ok) throw std::invalid_argument(msg); }

template <class A> size_t rows(const A& a) { return a.ndim() ? a.shape(0) : 0; }

template <class T>
const T* rows_of(const In<float>& a, size_t cols, const char* what) {
    require(a.ndim() == 2 && a.shape(1) == cols, std::string(what) + ": expected an (N, " + std::to_string(cols) + ") float32 array");
    return reinterpret_cast<const T*>(a.data());
}

inline Vec3f vec_of(const In<float>& v) {
    require(v.size() == 3, "expected a 3-vector");
    return {v.data()[0], v.data()[1], v.data()[2]};
}

// f(row in, row out) over the rows of u (N, in_cols): (N, out_cols), or (N,) for one column.
template <class F>
Out<float> map_rows(const In<float>& u, size_t in_cols, size_t out_cols, F&& f) {
    require(u.ndim() == 2 && u.shape(1) == in_cols, "expected an (N, " + std::to_string(in_cols) + ") float32 array");
    size_t n = u.shape(0);
    std::vector<float> out(n * out_cols);
    for (size_t i = 0; i < n; ++i) f(u.data() + i * in_cols, out.data() + i * out_cols);
    if (out_cols == 1) return make_array(std::move(out), {n});
    return make_array(std::move(out), {n, out_cols});
}

// The parts of the module, one per binding file (module.cpp calls them).
void bind_records(nb::module_& m);
void bind_renderer(nb::module_& m);
void bind_testing(nb::module_& m);

}  // namespace hg::bind
