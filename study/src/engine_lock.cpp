#include "engine_lock.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <ctime>
#include <fstream>
#include <sstream>

#include <fmt/format.h>

namespace study {

std::string host_name() {
  char buf[256] = {};
  gethostname(buf, sizeof buf - 1);
  return buf;
}

bool pid_alive(long pid) { return pid > 0 && (kill(static_cast<pid_t>(pid), 0) == 0 || errno == EPERM); }

std::string now_utc() {
  char buf[32];
  const std::time_t t = std::time(nullptr);
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

std::optional<LockHolder> lock_holder(const std::filesystem::path& dir) {
  const int fd = open((dir / lock_file).c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return std::nullopt;
  // A shared lock is refused only while someone holds the exclusive one.
  if (flock(fd, LOCK_SH | LOCK_NB) == 0) {
    close(fd);
    return std::nullopt;
  }
  std::string text(4096, '\0');
  const ssize_t n = pread(fd, text.data(), text.size(), 0);
  close(fd);
  text.resize(n > 0 ? static_cast<std::size_t>(n) : 0);
  LockHolder h;
  std::istringstream in(text);
  for (std::string key; in >> key;) {
    if (key == "host") in >> h.host;
    else if (key == "pid") in >> h.pid;
    else if (key == "study_pid") in >> h.study_pid;
    else if (key == "run") in >> h.run_id;
    else if (key == "started") in >> h.started;
    else in.ignore(4096, '\n');
  }
  return h;
}

std::optional<EngineDone> engine_done(const std::filesystem::path& dir) {
  std::ifstream in(dir / done_file);
  EngineDone d;
  if (!(in >> d.exit_code >> d.wall_s >> d.run_id >> d.how)) return std::nullopt;
  return d;
}

int take_lock(const std::filesystem::path& dir, const LockHolder& h) {
  const int fd = open((dir / lock_file).c_str(), O_RDWR | O_CREAT, 0644);
  if (fd < 0) return -1;
  if (flock(fd, LOCK_EX | LOCK_NB) != 0) {
    close(fd);
    return -1;
  }
  const std::string text = fmt::format("host {}\npid {}\nstudy_pid {}\nrun {}\nstarted {}\n", h.host, h.pid,
                                       h.study_pid, h.run_id, h.started);
  if (ftruncate(fd, 0) != 0 || pwrite(fd, text.data(), text.size(), 0) != static_cast<ssize_t>(text.size())) {
    close(fd);
    return -1;
  }
  return fd;
}

void write_done(const std::filesystem::path& dir, const EngineDone& d) {
  const auto tmp = dir / fmt::format("{}.tmp{}", done_file, getpid());
  {
    std::ofstream out(tmp);
    out << fmt::format("{} {} {} {}\n", d.exit_code, d.wall_s, d.run_id, d.how);
  }
  std::error_code ec;
  std::filesystem::rename(tmp, dir / done_file, ec);
}

void wait_for_lock(const std::filesystem::path& dir) {
  const int fd = open((dir / lock_file).c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return;
  while (flock(fd, LOCK_SH) != 0 && errno == EINTR) {
  }
  close(fd);
}

}  // namespace study
