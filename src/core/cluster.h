// The processes of the job this process belongs to — MPI ranks under `mpirun`/`srun`, or this
// process alone — behind a plain interface, so that only src/core/cluster.cc includes mpi.h and a
// build without MPI (RCVS_WITH_MPI=OFF) runs everything as one process.
//
// MPI is initialised only when a launcher started this process (its environment names a rank):
// `rcvs sweep` typed at a shell never needs an MPI runtime.  Every wait here sleeps between polls
// instead of spinning, because the ranks of a small job share cores with the ranks that compute
// (an MPI receive that busy-polls takes a core from the case running beside it).
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace rcvs {

class Cluster {
 public:
  /// The job of this process (MPI is initialised on the first call when launched by mpirun or
  /// srun and built with MPI; MPI_Finalize runs at process exit, after a sleeping barrier).
  static Cluster& Job();

  int rank() const { return rank_; }
  int size() const { return size_; }
  bool is_root() const { return rank_ == 0; }
  /// Ranks of this job on this host (this one included): the share of the cores.
  int ranks_on_node() const { return ranks_on_node_; }
  /// Launched by mpirun/srun (MPI initialised), even with one rank.
  bool launched() const { return mpi_; }
  /// "MPI (Open MPI 4.1.4)" or "single process".
  const std::string& backend() const { return backend_; }

  /// Sends a message to rank `to` (returns when the message may be reused; sleeps while waiting).
  void Send(int to, const std::string& message) const;
  /// A message from any rank if one has arrived: (source rank, message).
  std::optional<std::pair<int, std::string>> TryReceive() const;
  /// The next message from rank `from` (sleeps between polls).
  std::string Receive(int from) const;
  /// Every rank's `mine` in rank order on rank 0; an empty vector on the others.
  std::vector<std::string> Gather(const std::string& mine) const;
  /// Rank 0's `message` on every rank.
  std::string Broadcast(const std::string& message) const;
  /// Returns when every rank has called it.
  void Barrier() const;
  /// Ends the whole job at once (a fatal error on one rank must not leave the others waiting).
  [[noreturn]] void Abort(int exit_code) const;

  ~Cluster();
  Cluster(const Cluster&) = delete;
  Cluster& operator=(const Cluster&) = delete;

 private:
  Cluster();
  int rank_ = 0, size_ = 1, ranks_on_node_ = 1;
  bool mpi_ = false;
  std::string backend_ = "single process";
};

/// Whether this binary was built with MPI (RCVS_WITH_MPI).
bool BuiltWithMpi();

}  // namespace rcvs
