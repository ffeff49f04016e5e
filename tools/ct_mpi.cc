#include "ct_mpi.h"

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include "vdbscan/core/error.h"

#ifdef VDBSCAN_HAVE_MPI
#include <mpi.h>
#endif

namespace vdbscan::cli {

int mpiLaunchRanks() {
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_SIZE", "MPI_LOCALNRANKS"}) {
    if (const char* v = std::getenv(name)) return std::max(1, std::atoi(v));
  }
  return 0;
}

int mpiLaunchRank() {
  for (const char* name : {"OMPI_COMM_WORLD_RANK", "PMI_RANK", "PMIX_RANK"}) {
    if (const char* v = std::getenv(name)) return std::max(0, std::atoi(v));
  }
  return 0;
}

#ifdef VDBSCAN_HAVE_MPI
namespace {

void check(int code, const char* what) {
  if (code == MPI_SUCCESS) return;
  char text[MPI_MAX_ERROR_STRING];
  int n = 0;
  MPI_Error_string(code, text, &n);
  throw Error(std::string("MPI: ") + what + ": " + std::string(text, std::size_t(n)));
}

/// Messages larger than an int count go in pieces of 1 GiB.
constexpr std::size_t kPiece = std::size_t(1) << 30;
constexpr int kTag = 22;

class MpiCommunicator : public SlabCommunicator {
 public:
  MpiCommunicator() {
    check(MPI_Comm_rank(MPI_COMM_WORLD, &rank_), "rank");
    check(MPI_Comm_size(MPI_COMM_WORLD, &size_), "size");
  }
  int rank() const override { return rank_; }
  int size() const override { return size_; }
  void sum(std::vector<std::uint64_t>& v) override {
    check(MPI_Allreduce(MPI_IN_PLACE, v.data(), int(v.size()), MPI_UINT64_T, MPI_SUM, MPI_COMM_WORLD),
          "allreduce");
  }
  void min(std::vector<double>& v) override {
    check(MPI_Allreduce(MPI_IN_PLACE, v.data(), int(v.size()), MPI_DOUBLE, MPI_MIN, MPI_COMM_WORLD),
          "allreduce");
  }
  void max(std::vector<double>& v) override {
    check(MPI_Allreduce(MPI_IN_PLACE, v.data(), int(v.size()), MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD),
          "allreduce");
  }
  void broadcast(std::vector<std::uint8_t>& bytes, int root) override {
    std::uint64_t n = bytes.size();
    check(MPI_Bcast(&n, 1, MPI_UINT64_T, root, MPI_COMM_WORLD), "broadcast");
    bytes.resize(std::size_t(n));
    for (std::size_t at = 0; at < bytes.size(); at += kPiece) {
      const int count = int(std::min(kPiece, bytes.size() - at));
      check(MPI_Bcast(bytes.data() + at, count, MPI_BYTE, root, MPI_COMM_WORLD), "broadcast");
    }
  }
  void send(int to, const std::vector<std::uint8_t>& bytes) override {
    std::uint64_t n = bytes.size();
    check(MPI_Send(&n, 1, MPI_UINT64_T, to, kTag, MPI_COMM_WORLD), "send");
    for (std::size_t at = 0; at < bytes.size(); at += kPiece) {
      const int count = int(std::min(kPiece, bytes.size() - at));
      check(MPI_Send(bytes.data() + at, count, MPI_BYTE, to, kTag, MPI_COMM_WORLD), "send");
    }
  }
  std::vector<std::uint8_t> receive(int from) override {
    std::uint64_t n = 0;
    check(MPI_Recv(&n, 1, MPI_UINT64_T, from, kTag, MPI_COMM_WORLD, MPI_STATUS_IGNORE), "receive");
    std::vector<std::uint8_t> bytes(static_cast<std::size_t>(n));
    for (std::size_t at = 0; at < bytes.size(); at += kPiece) {
      const int count = int(std::min(kPiece, bytes.size() - at));
      check(MPI_Recv(bytes.data() + at, count, MPI_BYTE, from, kTag, MPI_COMM_WORLD, MPI_STATUS_IGNORE),
            "receive");
    }
    return bytes;
  }

 private:
  int rank_ = 0, size_ = 1;
};

}  // namespace

MpiSession::MpiSession() {
  int provided = 0;
  check(MPI_Init_thread(nullptr, nullptr, MPI_THREAD_SERIALIZED, &provided), "init");
  // Errors come back as codes (check() turns them into exceptions the ranks agree on) instead
  // of aborting the job from inside MPI.
  MPI_Comm_set_errhandler(MPI_COMM_WORLD, MPI_ERRORS_RETURN);
  comm_ = std::make_unique<MpiCommunicator>();
}

MpiSession::~MpiSession() {
  comm_.reset();
  MPI_Finalize();
}

#else

MpiSession::MpiSession() {
  throw InputError(
      "this vdbscan was built without MPI (CMake option VDBSCAN_MPI, Debian packages libopenmpi-dev "
      "openmpi-bin): run it without mpirun, or rebuild");
}

MpiSession::~MpiSession() = default;

#endif

}  // namespace vdbscan::cli
