// Host-side owner of one backend allocation (cpu::Backend or cuda::Backend):
// device-portable algorithms keep their scratch in these, and kernels only see
// the raw pointer. Grows, never shrinks, so rebuilding every frame reuses it.
#pragma once
#include <cstdint>

namespace hg {

template <class B, class T>
class BackendArray {
public:
    BackendArray() = default;
    BackendArray(const BackendArray&) = delete;
    BackendArray& operator=(const BackendArray&) = delete;
    ~BackendArray() { B::release(ptr_); }
    typename B::status_t reserve(uint64_t n) {
        if (ptr_ && n <= size_) return B::success();
        B::release(ptr_);
        ptr_ = nullptr; size_ = 0;
        auto s = B::alloc(&ptr_, n);
        if (B::ok(s)) size_ = n;
        else ptr_ = nullptr;
        return s;
    }
    T* get() const { return ptr_; }
    uint64_t size() const { return size_; }

private:
    T* ptr_ = nullptr;
    uint64_t size_ = 0;
};

}  // namespace hg
