// Host-only: the vector type of the CPU BVH's arrays (the builders' references and nodes, the wide
// tree and its leaf blocks). Two differences from std::vector's default allocator:
// - resize() leaves new elements default-initialised (for these plain structs: not written), so an
//   array that a parallel loop fills next is not first zeroed by one thread: a 1M-triangle build
//   zeroed 40 MB of leaf blocks and 64 MB of binary nodes serially, a tenth of its time at 2 threads;
// - arrays of 2 MiB or more sit in transparent huge pages where the kernel offers them (madvise):
//   fewer page faults while they are filled, fewer TLB misses while rays traverse them (Embree's
//   allocator does the same). Elsewhere (no madvise, or THP off) they are plain aligned memory.
#pragma once
#include <cstddef>
#include <cstdlib>
#include <new>
#include <vector>
#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace hg {

template <class T>
struct UninitAllocator {
    using value_type = T;
    static constexpr std::size_t kHuge = std::size_t(2) << 20;

    UninitAllocator() noexcept = default;
    template <class U>
    UninitAllocator(const UninitAllocator<U>&) noexcept {}

    T* allocate(std::size_t n) {
        if (n > std::size_t(-1) / sizeof(T)) throw std::bad_array_new_length();
        const std::size_t bytes = n * sizeof(T);
        if (bytes < kHuge) {
            return static_cast<T*>(::operator new(bytes, std::align_val_t(alignment())));
        }
        const std::size_t whole = (bytes + kHuge - 1) / kHuge * kHuge;  // aligned_alloc wants a multiple
        void* p = std::aligned_alloc(kHuge, whole);
        if (!p) throw std::bad_alloc();
#if defined(__linux__) && defined(MADV_HUGEPAGE)
        madvise(p, whole, MADV_HUGEPAGE);  // advice only: an error leaves ordinary pages
#endif
        return static_cast<T*>(p);
    }
    void deallocate(T* p, std::size_t n) noexcept {
        if (n * sizeof(T) < kHuge) ::operator delete(p, std::align_val_t(alignment()));
        else std::free(p);
    }
    // Default-initialise on resize(n); construct(p, args...) as usual.
    template <class U>
    void construct(U* p) noexcept(noexcept(::new (static_cast<void*>(p)) U)) {
        ::new (static_cast<void*>(p)) U;
    }
    template <class U, class... Args>
    void construct(U* p, Args&&... args) {
        ::new (static_cast<void*>(p)) U(static_cast<Args&&>(args)...);
    }
    // Cache-line aligned (a 256-byte wide node then spans 4 lines, not 5), or the type's own if larger.
    static constexpr std::size_t alignment() { return alignof(T) > 64 ? alignof(T) : 64; }

    template <class U>
    bool operator==(const UninitAllocator<U>&) const noexcept { return true; }
    template <class U>
    bool operator!=(const UninitAllocator<U>&) const noexcept { return false; }
};

template <class T>
using HostVec = std::vector<T, UninitAllocator<T>>;

}  // namespace hg
