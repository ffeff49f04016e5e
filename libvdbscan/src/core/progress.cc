#include "vdbscan/core/progress.h"

#include "vdbscan/core/error.h"

namespace vdbscan {

void reportOrThrow(Progress* progress, double fraction) {
  if (progress && !progress->update(fraction)) throw Cancelled();
}

ProgressStage::ProgressStage(Progress* progress, const std::string& stage) : progress_(progress) {
  if (progress_) progress_->begin(stage);
}

ProgressStage::~ProgressStage() {
  if (progress_) progress_->end();
}

}  // namespace vdbscan
