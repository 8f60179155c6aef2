#include <sys/mman.h>

#include "vdbrecon/volume/Types.h"

namespace vdbrecon {

void adviseHugePages(void* p, std::size_t bytes) noexcept {
#ifdef MADV_HUGEPAGE
    ::madvise(p, bytes, MADV_HUGEPAGE);
#else
    (void)p;
    (void)bytes;
#endif
}

}  // namespace vdbrecon
