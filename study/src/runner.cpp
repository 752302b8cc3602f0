#include "runner.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cstring>
#include <map>
#include <thread>

#include <fmt/format.h>

#include "engine_lock.hpp"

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

// The supervisor's view of the signals to its process group, and of its parent's death.
volatile std::sig_atomic_t g_group_stopped = 0, g_parent_died = 0;
void on_group_stop(int) { g_group_stopped = 1; }
void on_parent_death(int) { g_parent_died = 1; }

void default_signals() {
  for (int s : {SIGINT, SIGTERM, SIGHUP, SIGUSR1}) signal(s, SIG_DFL);
}

// In a forked child: stdin from /dev/null, stdout and stderr to the launch's files.
void redirect(const Launch& l) {
  const int out = open(l.stdout_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  const int err = open(l.stderr_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  const int in = open("/dev/null", O_RDONLY);
  if (out < 0 || err < 0 || in < 0) _exit(126);
  dup2(in, 0);
  dup2(out, 1);
  dup2(err, 2);
}

[[noreturn]] void exec(const Launch& l) {
  std::vector<char*> argv;
  for (const auto& a : l.argv) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  execvp(argv[0], argv.data());
  const std::string msg = fmt::format("study: cannot start {}: {}\n", l.argv[0], std::strerror(errno));
  [[maybe_unused]] auto w = write(2, msg.data(), msg.size());
  _exit(127);
}

// The supervisor (a forked child, leader of its own process group): holds the folder's lock,
// runs argv in its group, and writes engine.done with argv's status. A signal to the group
// reaches argv directly; the supervisor only notes it. When its parent dies and the launch asks
// for it, it stops argv as the pool would (SIGTERM, SIGKILL 30 s later).
[[noreturn]] void supervise(const Launch& l, pid_t parent) {
  struct sigaction sa {};
  sigemptyset(&sa.sa_mask);
  sa.sa_handler = on_group_stop;
  for (int s : {SIGINT, SIGTERM, SIGHUP}) sigaction(s, &sa, nullptr);
  sa.sa_handler = on_parent_death;
  sigaction(SIGUSR1, &sa, nullptr);
  if (l.die_with_parent) {
    prctl(PR_SET_PDEATHSIG, SIGUSR1);
    if (getppid() != parent) g_parent_died = 1;
  }
  redirect(l);
  const LockHolder holder{host_name(), getpid(), parent, l.run_id, now_utc()};
  int lock = take_lock(l.folder, holder);
  for (int tries = 0; lock < 0 && tries < 20; ++tries) {  // a reader's brief shared lock
    usleep(50000);
    lock = take_lock(l.folder, holder);
  }
  if (lock < 0) {
    const std::string msg = fmt::format("study: {} is locked by another engine\n", l.folder.string());
    [[maybe_unused]] auto w = write(2, msg.data(), msg.size());
    _exit(75);
  }
  const auto start = Clock::now();
  const pid_t engine = fork();
  if (engine < 0) _exit(126);
  if (engine == 0) {
    default_signals();
    exec(l);
  }
  int status = 0;
  bool stopping = false;
  Clock::time_point stop_at{};
  while (waitpid(engine, &status, WNOHANG) != engine) {
    if (g_parent_died && !stopping) {
      stopping = true;
      stop_at = Clock::now();
      kill(-getpgrp(), SIGTERM);
    } else if (stopping && Clock::now() - stop_at > std::chrono::seconds(30)) {
      write_done(l.folder, {128 + SIGKILL, std::chrono::duration<double>(Clock::now() - start).count(), l.run_id,
                            "study-died"});
      kill(-getpgrp(), SIGKILL);
    }
    usleep(50000);
  }
  const int code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  write_done(l.folder, {code, std::chrono::duration<double>(Clock::now() - start).count(), l.run_id,
                        g_parent_died ? "study-died" : g_group_stopped ? "stopped" : "exited"});
  _exit(code);
}

pid_t spawn(const Launch& l) {
  const pid_t parent = getpid();
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error(fmt::format("fork: {}", std::strerror(errno)));
  if (pid == 0) {
    setpgid(0, 0);
    default_signals();
    if (!l.wait_for.empty()) {
      wait_for_lock(l.wait_for);
      _exit(0);
    }
    if (!l.folder.empty()) supervise(l, parent);
    redirect(l);
    exec(l);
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
