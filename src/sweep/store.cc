#include "sweep/store.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <atomic>
#include <set>
#include <thread>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/io.h"
#include "core/log.h"

namespace rcvs::sweep {

namespace fs = std::filesystem;

std::string_view to_string(StageSource s) {
  switch (s) {
    case StageSource::kRan: return "ran";
    case StageSource::kShared: return "shared";
    case StageSource::kCached: return "cached";
  }
  return "?";
}

namespace {

// flock on its own open file description: it excludes other threads of this process as well
// as other processes, and the kernel drops it when the holder dies (a killed sweep leaves no
// stale lock, only an empty lock file).
class FileLock {
 public:
  explicit FileLock(const fs::path& path) {
    fd_ = ::open(path.c_str(), O_CREAT | O_RDWR | O_CLOEXEC, 0644);
    if (fd_ < 0) throw RunError("sweep store: cannot open lock file '" + path.string() + "'");
    while (::flock(fd_, LOCK_EX) != 0) {
      if (errno != EINTR) throw RunError("sweep store: cannot lock '" + path.string() + "'");
    }
  }
  ~FileLock() {
    ::flock(fd_, LOCK_UN);
    ::close(fd_);
  }
  FileLock(const FileLock&) = delete;
  FileLock& operator=(const FileLock&) = delete;

 private:
  int fd_ = -1;
};

// Hard links (no copy, no extra space); a copy where the file system refuses links.
void LinkTree(const fs::path& from, const fs::path& to) {
  if (fs::is_directory(from)) {
    fs::create_directories(to);
    for (const auto& e : fs::directory_iterator(from)) LinkTree(e.path(), to / e.path().filename());
    return;
  }
  std::error_code ec;
  fs::create_hard_link(from, to, ec);
  if (ec) fs::copy_file(from, to, fs::copy_options::overwrite_existing);
}

void Replace(const fs::path& from, const fs::path& to) {
  fs::remove_all(to);
  if (to.has_parent_path()) fs::create_directories(to.parent_path());
  LinkTree(from, to);
}

std::string UniqueSuffix() {
  static std::atomic<int> counter{0};
  return std::to_string(::getpid()) + "." + std::to_string(++counter);
}

}  // namespace

std::vector<std::string> ArtifactStore::Outputs(const StageDef& def) {
  std::vector<std::string> out;
  for (const auto& a : def.artifacts) {
    const std::string top = fs::path(a).begin()->string();
    if (std::find(out.begin(), out.end(), top) == out.end()) out.push_back(top);
  }
  return out;
}

void ArtifactStore::RemoveIncomplete() const {
  if (!fs::exists(root_)) return;
  for (const auto& stage : fs::directory_iterator(root_)) {
    if (!stage.is_directory()) continue;
    for (const auto& e : fs::directory_iterator(stage.path())) {
      const std::string n = e.path().filename().string();
      // "<hash>.tmp.<pid>.<n>": publishing was interrupted; an entry without entry.json likewise.
      if (n.find(".tmp.") != std::string::npos ||
          (e.is_directory() && !fs::exists(e.path() / "entry.json"))) {
        fs::remove_all(e.path());
      }
    }
  }
}

StoreOutcome ArtifactStore::Run(const StageRunner& runner, const StageDef& def, const RunContext& ctx) const {
  Stopwatch clock;
  StoreOutcome out;
  if (!ctx.force && runner.IsCurrent(def, ctx)) {
    out.source = StageSource::kCached;
    out.status = 0;
    out.seconds = clock.Seconds();
    return out;
  }
  const std::string hash = runner.InputHash(def, ctx);
  const fs::path dir = root_ / def.name;
  fs::create_directories(dir);
  const FileLock lock(dir / (hash + ".lock"));
  const fs::path entry = dir / hash;
  const std::vector<std::string> outputs = Outputs(def);
  if (fs::exists(entry / "entry.json")) {
    for (const auto& o : outputs) {
      if (fs::exists(entry / o)) Replace(entry / o, ctx.out_dir / o);
    }
    runner.WriteStamp(def, ctx, hash, 0.0);
    if (runner.IsCurrent(def, ctx)) {
      out.source = StageSource::kShared;
      out.status = 0;
      out.seconds = clock.Seconds();
      return out;
    }
    // The entry does not reproduce the stamp (edited or damaged): drop it and run the stage.
    spdlog::warn("sweep store: entry {} of stage {} is damaged; running the stage", hash, def.name);
    fs::remove_all(entry);
  }
  const StageOutcome o = runner.Run(def.name, ctx);
  out.source = StageSource::kRan;
  out.status = o.status;
  if (o.status == 0) {
    // Publish under a temporary name, then rename: an entry either is complete or is not there.
    const fs::path tmp = dir / (hash + ".tmp." + UniqueSuffix());
    fs::create_directories(tmp);
    for (const auto& a : outputs) {
      if (fs::exists(ctx.out_dir / a)) LinkTree(ctx.out_dir / a, tmp / a);
    }
    const nlohmann::json info = {{"stage", def.name}, {"input_hash", hash}, {"from", ctx.out_dir.string()},
                                 {"seconds", o.seconds}};
    WriteFileAtomic(tmp / "entry.json", info.dump(2) + "\n");
    fs::rename(tmp, entry);
  }
  out.seconds = clock.Seconds();
  return out;
}

}  // namespace rcvs::sweep
