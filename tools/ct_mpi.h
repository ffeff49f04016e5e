// `mpirun -np N vdbscan ct ...`: the MPI session of a distributed CT run (docs/scaling.md,
// "Many machines"). The library's distributed streaming (ct/ct_stream.h) talks through a
// SlabCommunicator; this file gives it one over MPI_COMM_WORLD. Built with MPI when CMake finds
// it (option VDBSCAN_MPI); without it a run started by mpirun with more than one rank is
// refused (every rank would write the same output).
#pragma once

#include <memory>

#include "vdbscan/ct/ct_stream.h"

namespace vdbscan::cli {

/// Ranks in the environment mpirun / mpiexec sets (OpenMPI, MPICH, PMIx); 0 when the process
/// was not started by one.
int mpiLaunchRanks();
/// This process's rank in that environment; 0 when not started by mpirun.
int mpiLaunchRank();

/// MPI_Init on construction (MPI_THREAD_SERIALIZED: only the thread that calls the library
/// talks to MPI), MPI_Finalize on destruction.
class MpiSession {
 public:
  /// Throws InputError when this vdbscan was built without MPI.
  MpiSession();
  ~MpiSession();
  MpiSession(const MpiSession&) = delete;
  MpiSession& operator=(const MpiSession&) = delete;
  SlabCommunicator& communicator() { return *comm_; }

 private:
  std::unique_ptr<SlabCommunicator> comm_;
};

}  // namespace vdbscan::cli
