#pragma once
/// Child processes for integration tests: run a command to completion with captured output, or
/// keep a server (fogrig-mock) in the background, wait for its readiness line on stdout (no
/// sleeps), and kill it by process id when the test ends, whatever happens.
#include <sys/types.h>

#include <chrono>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace fogrig::test {

/// Directory of the built executables (fogrig, fogrig-mock), from the build system.
std::string bin_dir();
/// bin_dir() + "/" + name.
std::string bin(const std::string& name);

struct RunResult {
  int exit_code = -1;  ///< exit status, or 128 + signal, or -1 on timeout (the child is killed)
  std::string out;
  std::string err;
};

/// Runs argv[0] (a path) with args, feeding `input` on stdin; waits at most `timeout`.
RunResult run(const std::vector<std::string>& argv,
              std::chrono::milliseconds timeout = std::chrono::seconds(120),
              const std::string& input = {});

/// A background process with its stdout on a pipe (read line by line) and stderr to a file.
class Child {
 public:
  /// Starts argv. stderr goes to `stderr_path` (or is inherited when empty).
  static Child spawn(const std::vector<std::string>& argv, const std::string& stderr_path = {},
                     bool pipe_stdin = false);
  Child(Child&& other) noexcept;
  Child& operator=(Child&& other) noexcept;
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;
  /// Kills the process (SIGKILL) if it still runs and reaps it.
  ~Child();

  [[nodiscard]] pid_t pid() const noexcept { return pid_; }
  /// Reads stdout until a line starting with `prefix` arrives; returns it, or nullopt on EOF or
  /// timeout.
  std::optional<std::string> wait_for_line(const std::string& prefix,
                                           std::chrono::milliseconds timeout);
  /// Everything read from stdout so far (lines consumed by wait_for_line included).
  [[nodiscard]] const std::string& stdout_text() const noexcept { return out_; }
  /// Writes to the child's stdin (spawn with pipe_stdin).
  bool write_stdin(const std::string& text);
  void close_stdin();
  /// Sends a signal.
  void signal(int sig) const;
  /// Waits for exit; returns the status as RunResult::exit_code, or nullopt on timeout.
  std::optional<int> wait(std::chrono::milliseconds timeout);
  [[nodiscard]] bool running();

 private:
  Child() = default;
  void reap_blocking_kill() noexcept;
  pid_t pid_ = -1;
  int out_fd_ = -1;
  int in_fd_ = -1;
  std::string out_;
  std::size_t consumed_ = 0;
  std::optional<int> status_;
};

/// A fresh temporary directory, removed (recursively) on destruction.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  [[nodiscard]] const std::string& path() const noexcept { return path_; }
  [[nodiscard]] std::string file(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

std::string read_file(const std::string& path);
/// The lines of `text`, without their '\n'.
std::vector<std::string> split_lines(const std::string& text);
void write_file(const std::string& path, const std::string& data);

/// Splits "k=v k=v" into a map (values as numbers; words without '=' are skipped), e.g. the
/// mock's `STATS ...` line.
std::map<std::string, double> parse_kv(const std::string& line);

}  // namespace fogrig::test
