// detail::radixSort against std::stable_sort: the same order, equal keys kept in their order,
// for key widths that need two, four and six passes, and for one thread and several.
#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cstdint>
#include <random>

#include "vdbrecon/base/Memory.h"
#include "vdbrecon/base/Parallel.h"

namespace vdbrecon {
namespace {

struct Entry {
    std::uint64_t key;
    std::uint32_t index;
    bool operator==(const Entry&) const = default;
};

Buffer<Entry> randomEntries(std::size_t n, int keyBits, std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    const std::uint64_t mask = keyBits >= 64 ? ~0ull : (std::uint64_t(1) << keyBits) - 1;
    Buffer<Entry> entries(n);
    for (std::size_t i = 0; i < n; ++i) {
        // Few distinct keys in the low half of the entries, so that equal keys abound.
        const std::uint64_t key = i < n / 2 ? rng() % 97 : rng() & mask;
        entries[i] = {key & mask, static_cast<std::uint32_t>(i)};
    }
    return entries;
}

TEST(RadixSort, MatchesAStableSortForAnyKeyWidthAndThreadCount) {
    for (const int keyBits : {1, 7, 22, 23, 40, 61}) {
        // More than one chunk of 2^16 entries, and a partial last chunk.
        const Buffer<Entry> input = randomEntries(200'003, keyBits, 17 + keyBits);
        Buffer<Entry> expected = input;
        std::stable_sort(expected.begin(), expected.end(),
                         [](const Entry& a, const Entry& b) { return a.key < b.key; });
        const auto key = [](const Entry& e) { return e.key; };
        Buffer<Entry> serial = input, parallel = input;
        detail::radixSort(false, serial, keyBits, key);
        tbb::task_arena(4).execute([&] { detail::radixSort(true, parallel, keyBits, key); });
        EXPECT_TRUE(serial == expected) << keyBits << " bits";
        EXPECT_TRUE(parallel == expected) << keyBits << " bits";
    }
}

TEST(RadixSort, NoKeyBitsLeavesTheOrder) {
    Buffer<Entry> entries = randomEntries(1000, 1, 3);
    const Buffer<Entry> before = entries;
    detail::radixSort(false, entries, 0, [](const Entry& e) { return e.key; });
    EXPECT_TRUE(entries == before);
}

}  // namespace
}  // namespace vdbrecon
