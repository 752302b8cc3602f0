#include "runner.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cstring>
#include <map>
#include <thread>

#include <fmt/format.h>

namespace study {
namespace {

volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

using Clock = std::chrono::steady_clock;

struct Running {
  std::size_t task;
  Clock::time_point start;
  double timeout_s;
  bool timed_out = false, interrupted = false;
  Clock::time_point killed_at{};
};

pid_t spawn(const Launch& l) {
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error(fmt::format("fork: {}", std::strerror(errno)));
  if (pid == 0) {
    setpgid(0, 0);
    signal(SIGINT, SIG_DFL);
    signal(SIGTERM, SIG_DFL);
    const int out = open(l.stdout_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int err = open(l.stderr_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int in = open("/dev/null", O_RDONLY);
    if (out < 0 || err < 0 || in < 0) _exit(126);
    dup2(in, 0);
    dup2(out, 1);
    dup2(err, 2);
    std::vector<char*> argv;
    for (const auto& a : l.argv) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execvp(argv[0], argv.data());
    const std::string msg = fmt::format("study: cannot start {}: {}\n", l.argv[0], std::strerror(errno));
    [[maybe_unused]] auto w = write(2, msg.data(), msg.size());
    _exit(127);
  }
  setpgid(pid, pid);
  return pid;
}

}  // namespace

void install_stop_handler() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

bool stop_requested() { return g_stop != 0; }

std::string format_eta(double s) {
  if (!(s >= 0)) return "?";
  const long t = static_cast<long>(s + 0.5);
  if (t < 60) return fmt::format("{} s", t);
  if (t < 3600) return fmt::format("{}:{:02}", t / 60, t % 60);
  return fmt::format("{}:{:02}:{:02}", t / 3600, (t / 60) % 60, t % 60);
}

bool run_pool(std::size_t n_tasks, int jobs, const PoolHooks& hooks) {
  std::map<pid_t, Running> running;
  std::size_t next = 0, done = 0, failed = 0, skipped = 0;
  double busy_wall = 0;  // summed wall time of the tasks that ran to the end
  std::size_t timed = 0;
  const auto report = [&] {
    if (!hooks.progress) return;
    const std::size_t left = n_tasks - next + running.size();
    std::string eta = "?";
    if (timed > 0) eta = format_eta(busy_wall / static_cast<double>(timed) * static_cast<double>(left) /
                                    std::max(1, jobs));
    else if (left == 0) eta = "0 s";
    hooks.progress(fmt::format("{} done, {} running, {} failed, {} skipped, {} pending of {}; ETA {}", done,
                               running.size(), failed, skipped, n_tasks - next, n_tasks, eta));
  };
  while (true) {
    while (!g_stop && running.size() < static_cast<std::size_t>(std::max(1, jobs)) && next < n_tasks) {
      const std::size_t task = next++;
      Launch l;
      if (!hooks.start(task, l)) {
        ++skipped;
        if (next == n_tasks && running.empty()) report();
        continue;
      }
      running[spawn(l)] = Running{task, Clock::now(), l.timeout_s};
      report();
    }
    if (running.empty()) break;
    const auto now = Clock::now();
    for (auto& [pid, r] : running) {
      const double age = std::chrono::duration<double>(now - r.start).count();
      if (!r.timed_out && !r.interrupted && (g_stop || (r.timeout_s > 0 && age > r.timeout_s))) {
        (g_stop ? r.interrupted : r.timed_out) = true;
        r.killed_at = now;
        kill(-pid, SIGTERM);
      } else if ((r.timed_out || r.interrupted) && now - r.killed_at > std::chrono::seconds(30)) {
        // sph stops at the next step and writes its checkpoint: 30 s is time for a large one.
        kill(-pid, SIGKILL);
      }
    }
    int status = 0;
    const pid_t pid = waitpid(-1, &status, WNOHANG);
    if (pid <= 0) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
      continue;
    }
    const auto it = running.find(pid);
    if (it == running.end()) continue;
    const Running r = it->second;
    running.erase(it);
    kill(-pid, SIGKILL);  // leftovers of the group, if any
    ProcResult res;
    res.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    res.timed_out = r.timed_out;
    res.interrupted = r.interrupted;
    res.wall_s = std::chrono::duration<double>(Clock::now() - r.start).count();
    if (!res.interrupted) {
      busy_wall += res.wall_s;
      ++timed;
      (res.exit_code == 0 && !res.timed_out ? done : failed) += 1;
    }
    hooks.finish(r.task, res);
    report();
  }
  return !g_stop;
}

}  // namespace study
