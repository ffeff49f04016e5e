#include "vdbscan/geometry/eigen_json.h"

#include <cmath>

#include "vdbscan/core/error.h"

namespace vdbscan {

Eigen::MatrixXd matrixFromJson(const nlohmann::json& j, Eigen::Index rows, Eigen::Index cols,
                               const std::string& what) {
  const std::string shape = std::to_string(rows) + "x" + std::to_string(cols);
  if (!j.is_array() || Eigen::Index(j.size()) != rows)
    throw InputError(what + ": expected a " + shape + " matrix (an array of " + std::to_string(rows) +
                     " rows)");
  Eigen::MatrixXd m(rows, cols);
  for (Eigen::Index r = 0; r < rows; ++r) {
    const auto& row = j[std::size_t(r)];
    if (!row.is_array() || Eigen::Index(row.size()) != cols)
      throw InputError(what + ": row " + std::to_string(r) + " of the " + shape + " matrix does not have " +
                       std::to_string(cols) + " entries");
    for (Eigen::Index c = 0; c < cols; ++c) {
      const auto& v = row[std::size_t(c)];
      if (!v.is_number() || !std::isfinite(v.get<double>()))
        throw InputError(what + ": entry (" + std::to_string(r) + ", " + std::to_string(c) +
                         ") of the matrix is not a finite number");
      m(r, c) = v.get<double>();
    }
  }
  return m;
}

}  // namespace vdbscan
