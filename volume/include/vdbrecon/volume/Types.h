#pragma once
/// @file Types.h
/// @brief Plain value types shared by all modules: small fixed vectors and an axis-aligned box.
/// They are aggregates so that arrays of them are contiguous and can be handed to any library.

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstdlib>
#include <new>
#include <limits>
#include <memory>
#include <vector>

namespace vdbrecon {

using Vec3f = std::array<float, 3>;
using Vec3d = std::array<double, 3>;
using Rgb8 = std::array<std::uint8_t, 3>;

inline constexpr std::size_t kHugePage = std::size_t{2} << 20;
inline constexpr std::size_t kHugeThreshold = std::size_t{4} << 20;

/// @brief Asks the kernel to back [p, p + bytes) with transparent huge pages (Linux; a no-op
/// elsewhere or when refused).
void adviseHugePages(void* p, std::size_t bytes) noexcept;

/// @brief Allocator whose resize() leaves new elements of trivial types uninitialized.
///
/// Parallel passes size their output once and then write every element from the worker
/// threads; zero-filling hundreds of megabytes first would cost a serial pass (and all the
/// page faults) for nothing. Measured on the r = 400 sphere benchmark: about a quarter of
/// the extraction time went to value-initializing the mesh arrays.
///
/// Blocks of 4 MiB and up are also 2 MiB aligned and advised as transparent huge pages where
/// the system offers them: the first touch of fresh output then takes one page fault per
/// 2 MiB instead of per 4 KiB (page faults were 11 % of the same benchmark; a first splat of
/// 1 M points, whose buffers are 16 to 24 MiB, took 20 % less time when this threshold came
/// down from 64 MiB).
template <typename T>
struct DefaultInitAllocator : std::allocator<T> {
    template <typename U>
    struct rebind {
        using other = DefaultInitAllocator<U>;
    };
    DefaultInitAllocator() = default;
    template <typename U>
    DefaultInitAllocator(const DefaultInitAllocator<U>&) noexcept {}

    T* allocate(std::size_t n) {
        const std::size_t bytes = n * sizeof(T);
        if (bytes < kHugeThreshold) return std::allocator<T>::allocate(n);
        void* p = std::aligned_alloc(kHugePage, (bytes + kHugePage - 1) / kHugePage * kHugePage);
        if (!p) throw std::bad_alloc();
        adviseHugePages(p, bytes);
        return static_cast<T*>(p);
    }
    void deallocate(T* p, std::size_t n) noexcept {
        if (n * sizeof(T) < kHugeThreshold) {
            std::allocator<T>::deallocate(p, n);
        } else {
            std::free(p);
        }
    }
    template <typename U>
    void construct(U* p) noexcept(std::is_nothrow_default_constructible_v<U>) {
        ::new (static_cast<void*>(p)) U;  // default-, not value-initialization
    }
    template <typename U, typename... Args>
    void construct(U* p, Args&&... args) {
        ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
    }
};

template <typename T, typename U>
bool operator==(const DefaultInitAllocator<T>&, const DefaultInitAllocator<U>&) noexcept {
    return true;
}

/// @brief A vector whose resize() does not zero-fill (see DefaultInitAllocator); elements
/// added by push_back, insert or an initializer list are initialized as usual.
template <typename T>
using Buffer = std::vector<T, DefaultInitAllocator<T>>;

/// @brief Axis-aligned box in double precision; empty until the first expand().
struct BBoxd {
    Vec3d min{std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
              std::numeric_limits<double>::infinity()};
    Vec3d max{-std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(),
              -std::numeric_limits<double>::infinity()};

    bool empty() const { return min[0] > max[0]; }

    void expand(const Vec3d& p) {
        for (int a = 0; a < 3; ++a) {
            min[a] = std::min(min[a], p[a]);
            max[a] = std::max(max[a], p[a]);
        }
    }
};

}  // namespace vdbrecon
