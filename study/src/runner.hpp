#pragma once
// The local job pool: J processes at a time, each in its own process group, with per-case
// timeouts and a clean stop on Ctrl-C. A task is either a program run under a supervisor that
// holds its case folder's lock (engine_lock.hpp), or a wait for another process's lock.
// Knows nothing of sph or SQLite.
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace study {

struct Launch {
  std::vector<std::string> argv;
  std::filesystem::path stdout_path, stderr_path;
  double timeout_s = 0;  // 0: none
  // Non-empty: argv runs under a supervisor that holds FOLDER/engine.lock (noting `run_id`)
  // and writes FOLDER/engine.done when argv exits. The supervisor leads the process group, and
  // exits with argv's status (128 + signal when argv was killed).
  std::filesystem::path folder;
  long run_id = 0;
  // The supervisor sends SIGTERM to argv's group when the process that started it dies.
  bool die_with_parent = false;
  // Non-empty (and argv empty): wait until this folder's lock is free instead; exit 0.
  std::filesystem::path wait_for;
};

struct ProcResult {
  int exit_code = 0;      // the process's exit status, 128 + signal when killed
  bool timed_out = false;
  bool interrupted = false;  // stopped by Ctrl-C
  double wall_s = 0;
};

struct PoolHooks {
  // Called for each task in order when a slot is free; returns false to skip the task.
  std::function<bool(std::size_t task, Launch& launch)> start;
  std::function<void(std::size_t task, const ProcResult& result)> finish;
  // A one-line status after every change (counts and ETA), for the progress display.
  std::function<void(const std::string& line)> progress;
};

// Runs `n_tasks` tasks, `jobs` at a time. Returns false when Ctrl-C stopped it (the running
// tasks are then terminated and reported with interrupted = true; no new task starts).
bool run_pool(std::size_t n_tasks, int jobs, const PoolHooks& hooks);

// "1:05", "12 s": a short duration for the progress line.
std::string format_eta(double seconds);

// Installs the SIGINT/SIGTERM handler that run_pool watches.
void install_stop_handler();
bool stop_requested();

}  // namespace study
