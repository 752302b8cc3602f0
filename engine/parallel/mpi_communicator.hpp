#pragma once
// The MPI implementation of Communicator, and the MPI session of the sph executable. This
// header does not include <mpi.h>: only mpi_communicator.cpp does.
#include <memory>

#include "parallel/communicator.hpp"

namespace sph::parallel {

// Initialises MPI (thread level "funneled": only the master thread of each rank calls MPI)
// and finalises it on destruction; world() is MPI_COMM_WORLD. A process that no MPI launcher
// started runs alone: world() is then the serial communicator and MPI is left alone.
class MpiSession {
 public:
  MpiSession(int& argc, char**& argv);
  ~MpiSession();
  MpiSession(const MpiSession&) = delete;
  MpiSession& operator=(const MpiSession&) = delete;
  Communicator& world();

 private:
  std::unique_ptr<Communicator> world_;
  bool initialised_ = false;
};

}  // namespace sph::parallel
