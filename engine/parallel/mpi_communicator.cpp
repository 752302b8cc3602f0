#include "parallel/mpi_communicator.hpp"

#include <mpi.h>

#include <cstdlib>
#include <stdexcept>

namespace sph::parallel {

[[noreturn]] void SerialCommunicator::abort(int code) { std::exit(code); }

namespace {

// Times the enclosing scope into the communicator's total.
struct Timer {
  double& total;
  double t0 = MPI_Wtime();
  ~Timer() { total += MPI_Wtime() - t0; }
};

class MpiCommunicator final : public Communicator {
 public:
  explicit MpiCommunicator(MPI_Comm c) : comm_(c) {
    MPI_Comm_rank(comm_, &rank_);
    MPI_Comm_size(comm_, &size_);
  }
  int rank() const override { return rank_; }
  int size() const override { return size_; }

  void sum(std::span<double> v) override { reduce(v.data(), v.size(), MPI_DOUBLE, MPI_SUM); }
  void sum(std::span<std::int64_t> v) override { reduce(v.data(), v.size(), MPI_INT64_T, MPI_SUM); }
  void max(std::span<double> v) override { reduce(v.data(), v.size(), MPI_DOUBLE, MPI_MAX); }
  void min(std::span<double> v) override { reduce(v.data(), v.size(), MPI_DOUBLE, MPI_MIN); }

  std::vector<std::vector<double>> all_to_all(const std::vector<std::vector<double>>& send) override {
    Timer t{comm_seconds_};
    std::vector<long long> scount(size_), rcount(size_);
    for (int r = 0; r < size_; ++r) scount[r] = static_cast<long long>(send[r].size());
    MPI_Alltoall(scount.data(), 1, MPI_LONG_LONG, rcount.data(), 1, MPI_LONG_LONG, comm_);
    std::vector<std::vector<double>> recv(size_);
    std::vector<MPI_Request> req;
    req.reserve(2 * size_);
    for (int r = 0; r < size_; ++r) {
      recv[r].resize(rcount[r]);
      if (rcount[r]) post_recv(recv[r], r, req);
    }
    for (int r = 0; r < size_; ++r)
      if (scount[r]) post_send(send[r], r, req);
    MPI_Waitall(static_cast<int>(req.size()), req.data(), MPI_STATUSES_IGNORE);
    return recv;
  }

  void exchange(const std::vector<int>& to, const std::vector<std::vector<double>>& send,
                const std::vector<int>& from, std::vector<std::vector<double>>& recv) override {
    Timer t{comm_seconds_};
    std::vector<MPI_Request> req;
    req.reserve(to.size() + from.size());
    for (std::size_t k = 0; k < from.size(); ++k)
      if (!recv[k].empty()) post_recv(recv[k], from[k], req);
    for (std::size_t k = 0; k < to.size(); ++k)
      if (!send[k].empty()) post_send(send[k], to[k], req);
    MPI_Waitall(static_cast<int>(req.size()), req.data(), MPI_STATUSES_IGNORE);
  }

  std::vector<double> gather(const std::vector<double>& mine, int root) override {
    Timer t{comm_seconds_};
    const int n = static_cast<int>(mine.size());
    std::vector<int> counts(size_), displ(size_);
    MPI_Gather(&n, 1, MPI_INT, counts.data(), 1, MPI_INT, root, comm_);
    std::vector<double> all;
    if (rank_ == root) {
      long long total = 0;
      for (int r = 0; r < size_; ++r) {
        displ[r] = static_cast<int>(total);
        total += counts[r];
      }
      if (total > 2147483647LL) throw std::runtime_error("gather: more than 2^31 values");
      all.resize(total);
    }
    MPI_Gatherv(mine.data(), n, MPI_DOUBLE, all.data(), counts.data(), displ.data(), MPI_DOUBLE, root, comm_);
    return all;
  }

  void broadcast(std::vector<double>& data, int root) override {
    Timer t{comm_seconds_};
    long long n = static_cast<long long>(data.size());
    MPI_Bcast(&n, 1, MPI_LONG_LONG, root, comm_);
    data.resize(n);
    MPI_Bcast(data.data(), static_cast<int>(n), MPI_DOUBLE, root, comm_);
  }

  const void* native_handle() const override { return &comm_; }

  [[noreturn]] void abort(int code) override {
    MPI_Abort(comm_, code);
    std::exit(code);
  }

 private:
  void reduce(void* data, std::size_t n, MPI_Datatype type, MPI_Op op) {
    Timer t{comm_seconds_};
    MPI_Allreduce(MPI_IN_PLACE, data, static_cast<int>(n), type, op, comm_);
  }
  // Messages above 2^31 doubles would need chunking; the halo of one rank is far below that.
  void post_recv(std::vector<double>& buf, int r, std::vector<MPI_Request>& req) {
    req.emplace_back();
    MPI_Irecv(buf.data(), static_cast<int>(buf.size()), MPI_DOUBLE, r, kTag, comm_, &req.back());
  }
  void post_send(const std::vector<double>& buf, int r, std::vector<MPI_Request>& req) {
    req.emplace_back();
    MPI_Isend(buf.data(), static_cast<int>(buf.size()), MPI_DOUBLE, r, kTag, comm_, &req.back());
  }
  static constexpr int kTag = 17;
  MPI_Comm comm_;
  int rank_ = 0, size_ = 1;
};

}  // namespace

// Started by a launcher (mpirun, srun): its environment names the rank. Without one, MPI is
// not initialised at all (a singleton MPI_Init costs about a second here, on every `sph check`).
static bool launched_by_mpi() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK", "PMI_SIZE", "MPI_LOCALRANKID"})
    if (std::getenv(v)) return true;
  return false;
}

MpiSession::MpiSession(int& argc, char**& argv) {
  if (!launched_by_mpi()) {
    world_ = std::make_unique<SerialCommunicator>();
    return;
  }
  int provided = 0;
  MPI_Init_thread(&argc, &argv, MPI_THREAD_FUNNELED, &provided);
  world_ = std::make_unique<MpiCommunicator>(MPI_COMM_WORLD);
  initialised_ = true;
}

MpiSession::~MpiSession() {
  world_.reset();
  if (initialised_) MPI_Finalize();
}

Communicator& MpiSession::world() { return *world_; }

}  // namespace sph::parallel
