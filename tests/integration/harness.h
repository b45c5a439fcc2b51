// Real processes on loopback for integration tests: start testbed-server and
// testbed-robot daemons with ports chosen at run time, talk to the HTTP API, and stop
// (or kill) every process a test started. Waits are bounded hang guards, never
// timing assertions. A sanitizer report on a child's stderr (./testbed test --sanitize,
// --tsan) fails the test that started it.
#pragma once

#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <regex>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace testbed::it {

namespace fs = std::filesystem;

inline std::string bin(const std::string& name) {
  return std::string(TESTBED_BINARY_DIR) + "/bin/" + name;
}
inline std::string source(const std::string& rel) {
  return std::string(TESTBED_SOURCE_DIR) + "/" + rel;
}

// The first sanitizer report in a process's stderr (AddressSanitizer, LeakSanitizer,
// UndefinedBehaviorSanitizer, ThreadSanitizer), with the lines after it; "" if none.
inline std::string sanitizer_report(const std::string& err) {
  std::size_t at = std::string::npos;
  for (const char* marker : {"ERROR: AddressSanitizer", "ERROR: LeakSanitizer", "runtime error:",
                             "WARNING: ThreadSanitizer", "ERROR: ThreadSanitizer"})
    at = std::min(at, err.find(marker));
  if (at == std::string::npos) return "";
  const std::size_t line = err.rfind('\n', at);
  return err.substr(line == std::string::npos ? 0 : line + 1, 4000);
}

// A child process with stdout and stderr in files.
class Process {
 public:
  Process(const std::vector<std::string>& argv, const fs::path& dir, const std::string& tag)
      : out_(dir / (tag + ".out")), err_(dir / (tag + ".err")) {
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, out_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_addopen(&fa, 2, err_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    std::vector<char*> args;
    for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    if (posix_spawn(&pid_, args[0], &fa, nullptr, args.data(), environ) != 0)
      throw std::runtime_error("cannot start " + argv[0]);
    posix_spawn_file_actions_destroy(&fa);
  }
  // Kills the process if it still runs, and fails the current test if the process's
  // stderr holds a sanitizer report.
  ~Process() {
    kill_now();
    if (const std::string report = sanitizer_report(err()); !report.empty())
      ADD_FAILURE() << err_.filename().string() << " has a sanitizer report:\n" << report;
  }
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;

  pid_t pid() const { return pid_; }
  bool running() {
    if (pid_ <= 0) return false;
    int st = 0;
    const pid_t r = waitpid(pid_, &st, WNOHANG);
    if (r == pid_) {
      status_ = st;
      pid_ = -1;
      return false;
    }
    return true;
  }
  void signal(int sig) {
    if (pid_ > 0) ::kill(pid_, sig);
  }
  // Waits for exit up to `guard`; returns the exit code, or -1 (still running: killed).
  int wait_exit(std::chrono::milliseconds guard = std::chrono::seconds(10)) {
    const auto end = std::chrono::steady_clock::now() + guard;
    while (running() && std::chrono::steady_clock::now() < end)
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    if (running()) {
      kill_now();
      return -1;
    }
    return WIFEXITED(status_) ? WEXITSTATUS(status_) : 128 + WTERMSIG(status_);
  }
  // SIGTERM, then SIGKILL if it has not exited within `guard`: a process that exits by
  // itself also runs LeakSanitizer's check at exit.
  // Returns what wait_exit returns.
  int stop(std::chrono::milliseconds guard = std::chrono::seconds(5)) {
    signal(SIGTERM);
    return wait_exit(guard);
  }
  void kill_now() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      int st = 0;
      waitpid(pid_, &st, 0);
      status_ = st;
      pid_ = -1;
    }
  }
  std::string out() const { return slurp(out_); }
  std::string err() const { return slurp(err_); }
  // Waits (hang guard) until stdout matches `re`; returns the match.
  std::smatch wait_for_output(const std::regex& re,
                              std::chrono::milliseconds guard = std::chrono::seconds(10)) {
    const auto end = std::chrono::steady_clock::now() + guard;
    for (;;) {
      static thread_local std::string text;
      text = out();
      std::smatch m;
      if (std::regex_search(text, m, re)) return m;
      if (!running() || std::chrono::steady_clock::now() > end)
        throw std::runtime_error("no output matching the pattern; stderr: " + err());
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  }

 private:
  static std::string slurp(const fs::path& p) {
    std::ifstream f(p);
    std::stringstream ss;
    ss << f.rdbuf();
    return ss.str();
  }
  pid_t pid_ = -1;
  int status_ = 0;
  fs::path out_, err_;
};

struct HttpResult {
  int status = 0;
  nlohmann::json body;  // parsed (discarded if not JSON)
  std::string text;     // as received
  std::string content_type;
};

using HttpHeaders = std::vector<std::pair<std::string, std::string>>;

// One blocking HTTP request to 127.0.0.1:port, with extra `headers` (harness.cpp: Beast
// is compiled there once, not in every test file).
HttpResult http(unsigned short port, const std::string& method, const std::string& target,
                const std::string& body = "", const HttpHeaders& headers = {});

// Polls `f` (hang guard `guard`) until it returns true.
inline bool eventually(const std::function<bool()>& f,
                       std::chrono::milliseconds guard = std::chrono::seconds(30),
                       std::chrono::milliseconds every = std::chrono::milliseconds(10)) {
  const auto end = std::chrono::steady_clock::now() + guard;
  while (std::chrono::steady_clock::now() < end) {
    if (f()) return true;
    std::this_thread::sleep_for(every);
  }
  return f();
}

// A testbed: one server and its daemons, all stopped when it goes.
class Testbed {
 public:
  explicit Testbed(const std::string& name)
      : dir_(fs::temp_directory_path() / ("testbed_it_" + name + "_" + std::to_string(getpid()))) {
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  // Stops the server (it commands the daemons to stop), then the daemons; each gets
  // SIGTERM and a few seconds before SIGKILL.
  ~Testbed() {
    if (server_) server_->stop();
    for (auto& d : daemons_)
      if (d) d->stop();
    for (auto& d : daemons_) d.reset();
    server_.reset();
    fs::remove_all(dir_);
  }
  const fs::path& dir() const { return dir_; }

  // Starts the server on free ports (or the UDP port given, to restart it where its
  // daemons look for it); extra args appended. Its token (testbed.token beside the
  // database, or the --token-file given) is read once it has started.
  void start_server(const std::vector<std::string>& extra = {}, unsigned short udp_port = 0) {
    std::vector<std::string> argv = {bin("testbed-server"),
                                     "--udp-port",
                                     std::to_string(udp_port),
                                     "--http-port",
                                     "0",
                                     "--db",
                                     (dir_ / "testbed.db").string()};
    argv.insert(argv.end(), extra.begin(), extra.end());
    server_ = std::make_unique<Process>(argv, dir_, "server");
    const std::smatch m = server_->wait_for_output(
        std::regex(R"(UDP 127\.0\.0\.1:(\d+), HTTP http://127\.0\.0\.1:(\d+)/)"));
    udp_port_ = static_cast<unsigned short>(std::stoi(m[1]));
    http_port_ = static_cast<unsigned short>(std::stoi(m[2]));
    fs::path token_file = dir_ / "testbed.token";
    for (std::size_t i = 0; i + 1 < extra.size(); ++i)
      if (extra[i] == "--token-file") token_file = extra[i + 1];
    std::ifstream in(token_file);
    std::getline(in, token_);
    if (token_.empty())
      throw std::runtime_error("the server started without a token in " + token_file.string());
  }
  // A daemon of the server, or of whatever listens on `server_port` (testbed-netem).
  Process& start_daemon(const std::string& name, const std::vector<std::string>& extra = {},
                        unsigned short server_port = 0) {
    const unsigned short port = server_port ? server_port : udp_port_;
    std::vector<std::string> argv = {bin("testbed-robot"), "--name", name, "--server",
                                     "127.0.0.1:" + std::to_string(port)};
    argv.insert(argv.end(), extra.begin(), extra.end());
    daemons_.push_back(std::make_unique<Process>(
        argv, dir_, "robot_" + name + "_" + std::to_string(daemons_.size())));
    return *daemons_.back();
  }
  Process& server() { return *server_; }
  std::vector<std::unique_ptr<Process>>& daemons() { return daemons_; }
  unsigned short http_port() const { return http_port_; }
  unsigned short udp_port() const { return udp_port_; }
  // The server's token, and the header that sends it.
  const std::string& token() const { return token_; }
  HttpHeaders authorization() const { return {{"Authorization", "Bearer " + token_}}; }
  // Reads go without the token (open on loopback); changes carry it.
  HttpResult get(const std::string& target) { return http(http_port_, "GET", target); }
  HttpResult post(const std::string& target, const std::string& body = "") {
    return http(http_port_, "POST", target, body, authorization());
  }
  HttpResult patch(const std::string& target, const std::string& body) {
    return http(http_port_, "PATCH", target, body, authorization());
  }
  // Writes a scenario file into the test's folder.
  std::string write_scenario(const std::string& file, const nlohmann::json& j) {
    const fs::path p = dir_ / file;
    std::ofstream(p) << j.dump(2);
    return p.string();
  }

 private:
  fs::path dir_;
  std::unique_ptr<Process> server_;
  std::vector<std::unique_ptr<Process>> daemons_;
  unsigned short udp_port_ = 0, http_port_ = 0;
  std::string token_;
};

inline nlohmann::json load_json(const std::string& path) {
  std::ifstream f(path);
  return nlohmann::json::parse(f);
}

// The named robot's entry in GET /api/robots (null if absent).
inline nlohmann::json robot(const nlohmann::json& robots, const std::string& name) {
  for (const auto& r : robots)
    if (r["name"] == name) return r;
  return nullptr;
}

}  // namespace testbed::it
