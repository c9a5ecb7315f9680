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

// A batch of rays for the query hooks: origins and directions (N, 3), tmax (N,).
struct RayArrays {
    const Vec3f* o;
    const Vec3f* d;
    const float* tmax;
    size_t n;
};
inline RayArrays ray_arrays(const In<float>& o, const In<float>& d, const In<float>& tmax) {
    RayArrays r{rows_of<Vec3f>(o, 3, "origins"), rows_of<Vec3f>(d, 3, "directions"), tmax.data(), o.shape(0)};
    require(d.shape(0) == r.n && tmax.size() == r.n, "origins, directions and tmax must have the same length");
    return r;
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

// What an argument of type T must be, for errors.
template <class T> struct Expect;
template <> struct Expect<In<float>> { static constexpr const char* what = "a C-contiguous float32 array"; };
template <> struct Expect<In<double>> { static constexpr const char* what = "a C-contiguous float64 array"; };
template <> struct Expect<In<uint32_t>> { static constexpr const char* what = "a C-contiguous uint32 array"; };
template <> struct Expect<In<int32_t>> { static constexpr const char* what = "a C-contiguous int32 array"; };
template <> struct Expect<In<uint8_t>> { static constexpr const char* what = "a C-contiguous uint8 array (record bytes)"; };
template <> struct Expect<std::string> { static constexpr const char* what = "a string"; };
template <> struct Expect<bool> { static constexpr const char* what = "a bool"; };
template <> struct Expect<int32_t> { static constexpr const char* what = "an int32 integer"; };
template <> struct Expect<uint32_t> { static constexpr const char* what = "a uint32 integer"; };
template <> struct Expect<float> { static constexpr const char* what = "a number"; };
template <> struct Expect<uint64_t> { static constexpr const char* what = "a uint64 integer"; };
template <> struct Expect<std::pair<int32_t, int32_t>> { static constexpr const char* what = "a pair of integers"; };
template <> struct Expect<std::vector<uint32_t>> { static constexpr const char* what = "a list of non-negative integers"; };

// The named fields of a dict argument (set_scene's arrays, render_pass's
// settings): each read once by name and type; a missing required field, a
// field of the wrong type and a name nobody reads (a typo) are errors that
// name the field.
class Fields {
public:
    Fields(nb::dict d, std::string what) : d_(d), what_(std::move(what)) {}
    template <class T> T get(const char* name) {
        nb::handle v = take(name);
        require(v.is_valid() && !v.is_none(), what_ + ": missing field '" + name + "' (" + Expect<T>::what + ")");
        return cast<T>(name, v);
    }
    template <class T> T get(const char* name, T fallback) {
        nb::handle v = take(name);
        return v.is_valid() && !v.is_none() ? cast<T>(name, v) : fallback;
    }
    template <class T> std::optional<T> maybe(const char* name) {
        nb::handle v = take(name);
        if (!v.is_valid() || v.is_none()) return std::nullopt;
        return cast<T>(name, v);
    }
    // After the reads: every field of the dict was one of them.
    void done() const {
        for (auto [k, v] : d_) {
            std::string name = nb::cast<std::string>(nb::str(k));
            bool known = false;
            for (const std::string& t : taken_) known |= t == name;
            std::string list;
            for (const std::string& t : taken_) list += (list.empty() ? "" : ", ") + t;
            require(known, what_ + ": unknown field '" + name + "' (fields: " + list + ")");
        }
    }
private:
    nb::handle take(const char* name) {
        taken_.push_back(name);
        return nb::handle(PyDict_GetItemString(d_.ptr(), name));  // borrowed (the dict keeps it), or null
    }
    template <class T> T cast(const char* name, nb::handle v) const {
        T out;
        if (!nb::try_cast<T>(v, out)) throw std::invalid_argument(what_ + ": field '" + name + "' must be " + Expect<T>::what);
        return out;
    }
    nb::dict d_;
    std::string what_;
    std::vector<std::string> taken_;
};

// The parts of the module, one per binding file (module.cpp calls them).
void bind_records(nb::module_& m);
void bind_renderer(nb::module_& m);
void bind_testing(nb::module_& m);

}  // namespace hg::bind
