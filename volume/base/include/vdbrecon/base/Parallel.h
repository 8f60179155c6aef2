#pragma once
/// @file Parallel.h
/// @brief The parallel primitives every module uses: an arena of a given thread count, a
/// parallel-for over an index range that runs serially when a pass is asked to, and a stable
/// parallel counting (radix) sort.
/// Library passes run in the arena of their caller; results never depend on the thread
/// count (each pass writes disjoint output or combines in a fixed order).

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "vdbrecon/base/Error.h"
#include "vdbrecon/base/Memory.h"

namespace vdbrecon::detail {

/// The most worker threads a run may ask for. TBB fails (a crash, not an error) when an arena
/// asks for tens of thousands; no machine this runs on needs more than this.
inline constexpr int kMaxThreads = 1024;

/// Runs @p work in a task arena of @p threads threads (0: all cores). Library passes run in
/// the arena of their caller, so this sizes every pass inside @p work.
/// @throw InputError (setting "threads") unless 0 <= @p threads <= kMaxThreads.
inline void runWithThreads(int threads, const std::function<void()>& work) {
    if (threads < 0 || threads > kMaxThreads) {
        throw InputError::ofSetting(
            "threads", "the thread count must lie in 0 .. " + std::to_string(kMaxThreads) +
                           " (0: all cores), not " + std::to_string(threads));
    }
    tbb::task_arena arena(threads > 0 ? threads : tbb::task_arena::automatic);
    arena.execute(work);
}

/// Runs @p body over [0, n) in chunks of at least @p grain, in parallel in the caller's
/// arena, or in one serial call when @p threaded is false (the library's "threaded" settings).
template <typename Body>
void forRange(bool threaded, std::size_t n, std::size_t grain, const Body& body) {
    const tbb::blocked_range<std::size_t> all(0, n, grain);
    if (threaded) {
        tbb::parallel_for(all, body);
    } else {
        body(all);
    }
}

/// For a parallel counting sort: turns @p counts, laid out chunk-major (chunk c's count of key
/// k at c * keys + k), into each chunk's first output slot for each key, keys in order and
/// chunks in order within a key, so that the sort is stable and the same for any thread
/// count. Returns the total.
inline std::uint32_t chunkOffsets(std::uint32_t* counts, std::size_t chunks, std::size_t keys) {
    std::uint32_t total = 0;
    for (std::size_t k = 0; k < keys; ++k) {
        for (std::size_t c = 0; c < chunks; ++c) {
            const std::uint32_t count = counts[c * keys + k];
            counts[c * keys + k] = total;
            total += count;
        }
    }
    return total;
}

/// Sorts @p entries, whose points are in increasing order, by @p keyOf (keys of @p keyBits
/// bits), keeping equal keys in their order: a parallel least-significant-digit radix sort, an
/// even number of passes of at most 11 bits instead of n log n comparisons. A stable sort has
/// one result, so it does not depend on the threads. Needs as much scratch as @p entries.
template <typename Entry, typename KeyOf>
void radixSort(bool threaded, Buffer<Entry>& entries, int keyBits, const KeyOf& keyOf) {
    if (keyBits <= 0) return;  // one key: already in order
    const std::size_t n = entries.size();
    constexpr std::size_t kChunk = std::size_t(1) << 16;
    const std::size_t chunks = (n + kChunk - 1) / kChunk;
    auto chunkOf = [&](std::size_t c) {
        return std::pair(c * kChunk, std::min(n, (c + 1) * kChunk));
    };
    // An even number of passes leaves the result in `entries`.
    const int passes = 2 * ((keyBits + 21) / 22), digit = (keyBits + passes - 1) / passes;
    const std::size_t radix = std::size_t(1) << digit;
    Buffer<Entry> scratch(n);
    Entry* from = entries.data();
    Entry* to = scratch.data();
    std::vector<std::uint32_t> offsets(chunks * radix);
    for (int pass = 0; pass < passes; ++pass) {
        const int shift = pass * digit;
        auto digitOf = [&](const Entry& e) {
            return static_cast<std::size_t>(keyOf(e) >> shift) & (radix - 1);
        };
        std::fill(offsets.begin(), offsets.end(), 0u);
        forRange(threaded, chunks, 1, [&](const tbb::blocked_range<std::size_t>& r) {
            for (std::size_t c = r.begin(); c != r.end(); ++c) {
                const auto [first, last] = chunkOf(c);
                for (std::size_t i = first; i < last; ++i) ++offsets[c * radix + digitOf(from[i])];
            }
        });
        chunkOffsets(offsets.data(), chunks, radix);
        forRange(threaded, chunks, 1, [&](const tbb::blocked_range<std::size_t>& r) {
            for (std::size_t c = r.begin(); c != r.end(); ++c) {
                const auto [first, last] = chunkOf(c);
                for (std::size_t i = first; i < last; ++i)
                    to[offsets[c * radix + digitOf(from[i])]++] = from[i];
            }
        });
        std::swap(from, to);
    }
}

}  // namespace vdbrecon::detail
