#include "vdbscan/turntable/silhouettes.h"

#include "vdbscan/core/error.h"
#include "vdbscan/io/image_io.h"

namespace vdbscan {

SilhouetteInputs loadSilhouettes(const Dataset& dataset, const SilhouetteInputOptions& options,
                                 Progress* progress) {
  options.validate();
  SilhouetteInputs in;
  if (options.good_views_only) {
    in.views = dataset.goodViews();
  } else {
    for (std::size_t i = 0; i < dataset.size(); ++i) in.views.push_back(static_cast<int>(i));
  }
  if (in.views.empty()) throw InputError(dataset.folder + ": no view to carve with");
  const bool read_images = options.keep_images || !dataset.hasMasks();
  {
    ProgressStage stage(progress, "reading");
    for (std::size_t k = 0; k < in.views.size(); ++k) {
      const int i = in.views[k];
      in.cameras.push_back(dataset.cameras[i]);
      if (read_images) in.images.push_back(readImage(dataset.image_paths[i]));
      if (dataset.hasMasks()) in.masks.push_back(readMask(dataset.mask_paths[i]));
      stage.update(double(k + 1) / double(in.views.size()));
    }
  }
  if (dataset.hasMasks()) {
    in.masks_source = "files";
  } else {
    SegmentOptions so = options.segmentation;
    so.parallelism = options.parallelism;
    in.masks = segmentImages(in.images, so, &in.segmentation, progress);
    in.masks_source = toString(options.segmentation.method);
    if (!options.keep_images) in.images.clear();
  }
  std::vector<std::string> names;
  for (const auto& cam : in.cameras) names.push_back(cam.name());
  for (const auto& m : in.masks) in.foreground_fraction.push_back(foregroundFraction(m));
  if (dataset.hasMasks()) {
    // The user's masks: implausible ones are reported, never refused.
    SegmentSummary given;
    const SegmentOptions& so = options.segmentation;
    for (std::size_t i = 0; i < in.masks.size(); ++i) {
      const double f = in.foreground_fraction[i];
      if (f < so.min_foreground || f > so.max_foreground) given.implausible.push_back(static_cast<int>(i));
    }
    given.foreground_fraction = in.foreground_fraction;
    try {
      in.warnings = checkSegmentation(given, so, names);
    } catch (const InputError& e) {
      in.warnings = {std::string(e.what()) + " (masks read from files)"};
    }
  } else {
    in.warnings = checkSegmentation(in.segmentation, options.segmentation, names);
  }
  return in;
}

}  // namespace vdbscan
