#pragma once
// The parallel layer's view of the ranks: the few collective operations the decomposition,
// the probes and the outputs need. MpiCommunicator (mpi_communicator.hpp) implements them
// over MPI; SerialCommunicator stands in for one process without MPI. Buffers are doubles:
// integers travel bit-cast (pack.hpp). Time spent inside the calls is accumulated, so that
// the share of communication in a step can be reported.
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace sph::parallel {

class Communicator {
 public:
  virtual ~Communicator() = default;
  virtual int rank() const = 0;
  virtual int size() const = 0;

  // In-place reductions over all ranks.
  virtual void sum(std::span<double> v) = 0;
  virtual void sum(std::span<std::int64_t> v) = 0;
  virtual void max(std::span<double> v) = 0;
  virtual void min(std::span<double> v) = 0;

  // Personalised all-to-all: send[r] goes to rank r; returns recv[r], what rank r sent here.
  virtual std::vector<std::vector<double>> all_to_all(const std::vector<std::vector<double>>& send) = 0;
  // Exchange with known partners: send[k] to rank to[k]; recv[k] (already sized) from from[k].
  virtual void exchange(const std::vector<int>& to, const std::vector<std::vector<double>>& send,
                        const std::vector<int>& from, std::vector<std::vector<double>>& recv) = 0;
  // Concatenation of every rank's `mine` on `root` (rank order); empty elsewhere.
  virtual std::vector<double> gather(const std::vector<double>& mine, int root) = 0;
  virtual void broadcast(std::vector<double>& data, int root) = 0;
  [[noreturn]] virtual void abort(int code) = 0;
  // The MPI_Comm behind this communicator (as const MPI_Comm*), for parallel HDF5 in the I/O
  // layer; null for the serial stand-in.
  virtual const void* native_handle() const { return nullptr; }

  double seconds_communicating() const { return comm_seconds_; }

  // Conveniences.
  double sum(double x) { sum(std::span<double>(&x, 1)); return x; }
  std::int64_t sum(std::int64_t x) { sum(std::span<std::int64_t>(&x, 1)); return x; }
  double max(double x) { max(std::span<double>(&x, 1)); return x; }
  double min(double x) { min(std::span<double>(&x, 1)); return x; }
  bool any(bool b) { return max(b ? 1.0 : 0.0) > 0.0; }
  std::string broadcast(const std::string& s, int root) {
    std::vector<double> d(s.begin(), s.end());
    broadcast(d, root);
    return std::string(d.begin(), d.end());
  }

 protected:
  double comm_seconds_ = 0.0;
};

class SerialCommunicator final : public Communicator {
 public:
  int rank() const override { return 0; }
  int size() const override { return 1; }
  void sum(std::span<double>) override {}
  void sum(std::span<std::int64_t>) override {}
  void max(std::span<double>) override {}
  void min(std::span<double>) override {}
  std::vector<std::vector<double>> all_to_all(const std::vector<std::vector<double>>& send) override {
    return send;
  }
  void exchange(const std::vector<int>&, const std::vector<std::vector<double>>& send,
                const std::vector<int>&, std::vector<std::vector<double>>& recv) override {
    recv = send;
  }
  std::vector<double> gather(const std::vector<double>& mine, int) override { return mine; }
  void broadcast(std::vector<double>&, int) override {}
  [[noreturn]] void abort(int code) override;
  using Communicator::sum;
  using Communicator::max;
  using Communicator::min;
};

}  // namespace sph::parallel
