#include "vdbscan/core/parallel.h"

#include <tbb/info.h>

namespace vdbscan {

int hardwareThreads() { return tbb::info::default_concurrency(); }

}  // namespace vdbscan
