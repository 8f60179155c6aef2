#include "vdbrecon/base/Memory.h"

#include <sys/mman.h>
#include <unistd.h>

#include <cmath>
#include <exception>

#include "vdbrecon/base/Error.h"

namespace vdbrecon {

void adviseHugePages(void* p, std::size_t bytes) noexcept {
#ifdef MADV_HUGEPAGE
    ::madvise(p, bytes, MADV_HUGEPAGE);
#else
    (void)p;
    (void)bytes;
#endif
}

std::uint64_t parseByteSize(const std::string& text) {
    std::size_t used = 0;
    double v = 0.0;
    try {
        v = std::stod(text, &used);
    } catch (const std::exception&) {
        used = 0;
    }
    double unit = 1.0;
    std::string rest = text.substr(used);
    if (!rest.empty() && (rest.back() == 'B' || rest.back() == 'b') && rest.size() <= 2)
        rest.pop_back();
    if (rest == "K" || rest == "k")
        unit = 1024.0;
    else if (rest == "M" || rest == "m")
        unit = 1024.0 * 1024.0;
    else if (rest == "G" || rest == "g")
        unit = 1024.0 * 1024.0 * 1024.0;
    else if (rest == "T" || rest == "t")
        unit = 1024.0 * 1024.0 * 1024.0 * 1024.0;
    else if (!rest.empty())
        used = 0;
    if (used == 0 || !(v > 0) || !std::isfinite(v * unit)) {
        throw InputError("expected a size such as 4G, 512M or 1000000 bytes, got '" + text + "'");
    }
    return static_cast<std::uint64_t>(v * unit);
}

std::uint64_t physicalMemoryBytes() {
    const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGE_SIZE);
    return pages > 0 && page > 0
               ? static_cast<std::uint64_t>(pages) * static_cast<std::uint64_t>(page)
               : 0;
}

}  // namespace vdbrecon
