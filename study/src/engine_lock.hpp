#pragma once
// The lock of a case folder. While an engine runs in DIR, its supervisor (the process study
// starts in place of mpirun: it leads the engine's process group) holds an exclusive flock on
// DIR/engine.lock, and the engine inherits it; the lock is free once every process of the
// engine has exited, however it ended. The file's text names the holder. When the engine
// exits, the supervisor writes DIR/engine.done ("CODE WALL_S RUN_ID HOW") before it lets go,
// so that a later study can record a run whose study died.
#include <filesystem>
#include <optional>
#include <string>

namespace study {

// Who holds a case folder's lock, as its file says.
struct LockHolder {
  std::string host;
  long pid = 0;        // the supervisor: the engine's process group
  long study_pid = 0;  // the study that started it
  long run_id = 0;     // its row in runs
  std::string started; // UTC, ISO 8601
};

// How an engine ended, from DIR/engine.done.
struct EngineDone {
  int exit_code = 0;  // the engine's, 128 + signal when killed
  double wall_s = 0;
  long run_id = 0;
  std::string how;    // "exited"; "stopped" (SIGTERM, SIGINT or SIGHUP to its group); "study-died"
};

inline const char* lock_file = "engine.lock";
inline const char* done_file = "engine.done";

// The holder when a live process holds DIR's lock; nullopt when it is free (or there is none).
// Its fields are empty when the holder has not yet written them.
std::optional<LockHolder> lock_holder(const std::filesystem::path& dir);

// DIR/engine.done, nullopt when absent or unreadable.
std::optional<EngineDone> engine_done(const std::filesystem::path& dir);

// Takes DIR's lock and writes `holder` into it; returns the descriptor (kept open, and
// inherited, for as long as the lock is to be held), or -1 when another process holds it.
int take_lock(const std::filesystem::path& dir, const LockHolder& holder);

// Writes DIR/engine.done atomically.
void write_done(const std::filesystem::path& dir, const EngineDone& done);

// Blocks until DIR's lock is free (the engine has exited).
void wait_for_lock(const std::filesystem::path& dir);

std::string host_name();
bool pid_alive(long pid);
std::string now_utc();

}  // namespace study
