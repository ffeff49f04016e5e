// Eigen matrices and vectors in JSON reports and files, one form everywhere: a matrix is an
// array of rows (`[[r00, r01], [r10, r11]]`), a vector a flat array.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>
#include <string>

namespace vdbscan {

/// Rows of `m` as a JSON array of arrays.
template <typename Derived>
nlohmann::json matrixJson(const Eigen::MatrixBase<Derived>& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index c = 0; c < m.cols(); ++c) row.push_back(double(m(r, c)));
    rows.push_back(std::move(row));
  }
  return rows;
}

/// The 4x4 matrix of a transform.
template <typename S, int Mode>
nlohmann::json matrixJson(const Eigen::Transform<S, 3, Mode>& t) {
  return matrixJson(Eigen::Matrix<S, 4, 4>(t.matrix()));
}

/// The entries of `v` as one flat JSON array.
template <typename Derived>
nlohmann::json vectorJson(const Eigen::MatrixBase<Derived>& v) {
  nlohmann::json out = nlohmann::json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) out.push_back(double(v(i)));
  return out;
}

/// A rows x cols matrix from `j` (an array of `rows` arrays of `cols` finite numbers);
/// InputError naming `what` otherwise.
Eigen::MatrixXd matrixFromJson(const nlohmann::json& j, Eigen::Index rows, Eigen::Index cols,
                               const std::string& what);

}  // namespace vdbscan
