// How an iterative solver stopped. Every solver's Summary has a `termination` field of this
// type (and a `message` with the details), so callers and reports test one thing.
#pragma once

#include <cstdint>
#include <utility>

#include "vdbscan/core/enum_names.h"

namespace vdbscan {

enum class Termination : std::uint8_t {
  Converged,       ///< the stopping rule on the change of the estimate or the cost was met
  IterationLimit,  ///< the iteration cap was reached first: the result may not be an optimum
  NoProgress,      ///< the solver could not improve the cost any more (e.g. a line search failed)
  Failed           ///< the solver gave up (degenerate or non-finite problem)
};

/// True for Converged only.
inline bool converged(Termination t) { return t == Termination::Converged; }

/// The Termination of a Ceres solve, from its ceres::Solver::Summary (a template, so that core
/// needs no Ceres headers; the one mapping of every Ceres solver): CONVERGENCE and USER_SUCCESS
/// are Converged, NO_CONVERGENCE (the iteration or time limit) IterationLimit, FAILURE and
/// USER_FAILURE Failed. The summary's `message` says more.
template <typename CeresSummary>
Termination terminationOfCeres(const CeresSummary& summary) {
  using Type = decltype(summary.termination_type);
  if (summary.termination_type == Type::CONVERGENCE || summary.termination_type == Type::USER_SUCCESS)
    return Termination::Converged;
  if (summary.termination_type == Type::NO_CONVERGENCE) return Termination::IterationLimit;
  return Termination::Failed;
}

template <>
struct EnumNames<Termination> {
  static constexpr const char* what = "termination";
  static constexpr std::pair<Termination, const char*> table[] = {
      {Termination::Converged, "converged"},
      {Termination::IterationLimit, "iteration-limit"},
      {Termination::NoProgress, "no-progress"},
      {Termination::Failed, "failed"}};
};

}  // namespace vdbscan
