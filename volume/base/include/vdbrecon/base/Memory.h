#pragma once
/// @file Memory.h
/// @brief Memory the library manages itself: buffers that are not zero-filled, transparent
/// huge pages for large blocks, the machine's physical memory and byte counts as people
/// write them ("4G").

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <new>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace vdbrecon {

inline constexpr std::size_t kHugePage = std::size_t{2} << 20;
inline constexpr std::size_t kHugeThreshold = std::size_t{4} << 20;

/// @brief Asks the kernel to back [p, p + bytes) with transparent huge pages (Linux; a no-op
/// elsewhere or when refused).
void adviseHugePages(void* p, std::size_t bytes) noexcept;

/// @brief Allocator whose resize() leaves new elements of trivial types uninitialized.
///
/// Parallel passes size their output once and then write every element from the worker
/// threads; zero-filling it first would cost a serial pass, and all its page faults, for
/// nothing.
///
/// Blocks of kHugeThreshold bytes and up are also 2 MiB aligned and advised as transparent
/// huge pages where the system offers them: the first touch of fresh output then takes one
/// page fault per 2 MiB instead of per 4 KiB.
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

/// @brief Parses a byte count such as "4G", "512M", "1.5T", "1000000" (K, M, G, T: powers of
/// 1024; a trailing B is allowed).
/// @throw InputError for anything else.
std::uint64_t parseByteSize(const std::string& text);

/// @brief Bytes of physical memory (0 where unknown).
std::uint64_t physicalMemoryBytes();

}  // namespace vdbrecon
