#pragma once
// Private: the one place that decides how many threads the engine's parallel passes use.

#include <tbb/task_arena.h>

#include <functional>

namespace vdbrecon::detail {

/// Runs @p work in a task arena of @p threads threads (0: all cores). Library passes run in
/// the arena of their caller, so this sizes every pass inside @p work.
inline void runWithThreads(int threads, const std::function<void()>& work) {
    tbb::task_arena arena(threads > 0 ? threads : tbb::task_arena::automatic);
    arena.execute(work);
}

}  // namespace vdbrecon::detail
