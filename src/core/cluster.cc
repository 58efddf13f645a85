// Cluster (core/cluster.h) on MPI when built with it, else the single process.  The only file of
// the project that includes mpi.h.  Messages are byte strings on one tag; the waits poll
// (MPI_Iprobe / MPI_Test) and sleep, so a waiting rank costs no CPU.
//
// Every call goes through the standard profiling names (PMPI_*): the sequential MUMPS that SDPA
// links (libdmumps_seq, libmumps_common_seq) exports dummy MPI_Init, MPI_Comm_rank and
// MPI_Finalize, which come first in the binary's symbol lookup — through them every rank was rank
// 0 and MPI was never finalised.  PMPI_* exist only in the real MPI library.
#include "core/cluster.h"

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <thread>

#ifdef RCVS_HAVE_MPI
#include <mpi.h>
#endif

namespace rcvs {

namespace {
constexpr int kTag = 7;
void Nap() { std::this_thread::sleep_for(std::chrono::milliseconds(2)); }

// mpirun (Open MPI), srun/PMI (Slurm, MPICH, Intel MPI) and PMIx launchers each leave a rank in
// the environment of the processes they start.
bool LaunchedByMpi() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK", "PMI_SIZE", "MV2_COMM_WORLD_SIZE"}) {
    if (std::getenv(v) != nullptr) return true;
  }
  return false;
}
}  // namespace

bool BuiltWithMpi() {
#ifdef RCVS_HAVE_MPI
  return true;
#else
  return false;
#endif
}

Cluster& Cluster::Job() {
  static Cluster job;
  return job;
}

#ifdef RCVS_HAVE_MPI

Cluster::Cluster() {
  if (!LaunchedByMpi()) return;
  int provided = 0;
  // Only the main thread of a rank calls MPI (the sweep's case workers never do).
  PMPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided);
  mpi_ = true;
  PMPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  PMPI_Comm_size(MPI_COMM_WORLD, &size_);
  MPI_Comm node;
  PMPI_Comm_split_type(MPI_COMM_WORLD, MPI_COMM_TYPE_SHARED, rank_, MPI_INFO_NULL, &node);
  PMPI_Comm_size(node, &ranks_on_node_);
  PMPI_Comm_free(&node);
  char version[MPI_MAX_LIBRARY_VERSION_STRING];
  int len = 0;
  PMPI_Get_library_version(version, &len);
  std::string v(version, static_cast<size_t>(len));
  if (const auto cut = v.find(','); cut != std::string::npos) v.resize(cut);
  backend_ = "MPI (" + v + ")";
}

Cluster::~Cluster() {
  if (!mpi_) return;
  int finalized = 0;
  PMPI_Finalized(&finalized);
  if (finalized) return;
  Barrier();  // MPI_Finalize's own synchronisation may spin; arrive together first
  PMPI_Finalize();
}

void Cluster::Send(int to, const std::string& message) const {
  if (!mpi_) throw std::logic_error("Cluster::Send: a single process has no other rank");
  MPI_Request req;
  PMPI_Isend(message.data(), static_cast<int>(message.size()), MPI_CHAR, to, kTag, MPI_COMM_WORLD, &req);
  for (int done = 0;;) {
    PMPI_Test(&req, &done, MPI_STATUS_IGNORE);
    if (done) return;
    Nap();
  }
}

std::optional<std::pair<int, std::string>> Cluster::TryReceive() const {
  if (!mpi_) return std::nullopt;
  int flag = 0;
  MPI_Status st;
  PMPI_Iprobe(MPI_ANY_SOURCE, kTag, MPI_COMM_WORLD, &flag, &st);
  if (!flag) return std::nullopt;
  int count = 0;
  PMPI_Get_count(&st, MPI_CHAR, &count);
  std::string msg(static_cast<size_t>(count), '\0');
  PMPI_Recv(msg.data(), count, MPI_CHAR, st.MPI_SOURCE, kTag, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
  return std::make_pair(st.MPI_SOURCE, std::move(msg));
}

std::string Cluster::Receive(int from) const {
  if (!mpi_) throw std::logic_error("Cluster::Receive: a single process has no other rank");
  for (;;) {
    int flag = 0;
    MPI_Status st;
    PMPI_Iprobe(from, kTag, MPI_COMM_WORLD, &flag, &st);
    if (flag) {
      int count = 0;
      PMPI_Get_count(&st, MPI_CHAR, &count);
      std::string msg(static_cast<size_t>(count), '\0');
      PMPI_Recv(msg.data(), count, MPI_CHAR, from, kTag, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
      return msg;
    }
    Nap();
  }
}

void Cluster::Barrier() const {
  if (!mpi_) return;
  MPI_Request req;
  PMPI_Ibarrier(MPI_COMM_WORLD, &req);
  for (int done = 0;;) {
    PMPI_Test(&req, &done, MPI_STATUS_IGNORE);
    if (done) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

void Cluster::Abort(int exit_code) const {
  if (mpi_) PMPI_Abort(MPI_COMM_WORLD, exit_code);
  std::exit(exit_code);
}

#else  // one process: the job is this process

Cluster::Cluster() = default;
Cluster::~Cluster() = default;

void Cluster::Send(int, const std::string&) const {
  throw std::logic_error("Cluster::Send: a single process has no other rank");
}
std::optional<std::pair<int, std::string>> Cluster::TryReceive() const { return std::nullopt; }
std::string Cluster::Receive(int) const {
  throw std::logic_error("Cluster::Receive: a single process has no other rank");
}
void Cluster::Barrier() const {}
void Cluster::Abort(int exit_code) const { std::exit(exit_code); }

#endif

// Point-to-point in rank order: the messages are few and the gathered records modest, and it
// keeps every wait a sleeping poll.
std::vector<std::string> Cluster::Gather(const std::string& mine) const {
  if (size_ == 1) return {mine};
  if (!is_root()) {
    Send(0, mine);
    return {};
  }
  std::vector<std::string> all(static_cast<size_t>(size_));
  all[0] = mine;
  for (int r = 1; r < size_; ++r) all[static_cast<size_t>(r)] = Receive(r);
  return all;
}

std::string Cluster::Broadcast(const std::string& message) const {
  if (size_ == 1) return message;
  if (is_root()) {
    for (int r = 1; r < size_; ++r) Send(r, message);
    return message;
  }
  return Receive(0);
}

}  // namespace rcvs
