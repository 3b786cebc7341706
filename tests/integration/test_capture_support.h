// Helpers for the acquisition integration tests: a loopback address per test
// (Aravis serves one camera per address, and tests run in parallel), and a
// background process that a test can kill.
#pragma once

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <string>
#include <thread>
#include <vector>

#include "hw_sim/camera/sim_camera.h"
#include "tests/support/test_support.h"

extern char** environ;

namespace blurmatch::test {

// Ok if `address` can serve a camera; adds it to lo when it is missing and we
// may (root: `ip addr add A/8 dev lo`, harmless, all of 127/8 is loopback).
// Returns the reason otherwise (the test then skips).
inline std::string prepareLoopbackAddress(const std::string& address) {
  if (hwsim::checkServableAddress(address)) return "";
  if (::geteuid() == 0) runProgram({"ip", "addr", "add", address + "/8", "dev", "lo"});
  Status s = hwsim::checkServableAddress(address);
  return s ? "" : s.message();
}

inline bool programExists(const std::string& name) {
  return runProgram({"sh", "-c", "command -v " + name + " >/dev/null"}).exitCode == 0;
}

// A child process, killed (SIGKILL) when the object dies.
class Child {
 public:
  explicit Child(const std::vector<std::string>& argv) {
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&actions, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
    std::vector<char*> args;
    for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    if (posix_spawnp(&pid_, args[0], &actions, nullptr, args.data(), environ) != 0) pid_ = -1;
    posix_spawn_file_actions_destroy(&actions);
  }
  ~Child() { kill(SIGKILL); }
  bool started() const { return pid_ > 0; }
  // Sends `sig` and waits; returns the wait status (-1 when there was no child).
  int kill(int sig) {
    if (pid_ <= 0) return -1;
    ::kill(pid_, sig);
    int status = 0;
    ::waitpid(pid_, &status, 0);
    pid_ = -1;
    return status;
  }

 private:
  pid_t pid_ = -1;
};

// Waits until `deviceIdOrAddress` answers discovery (the camera is up), at most `timeoutS`.
inline bool waitForCamera(const std::string& address, double timeoutS) {
  // GVCP discovery straight to the address (what Aravis does), every 100 ms.
  auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeoutS);
  while (std::chrono::steady_clock::now() < until) {
    int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
    sockaddr_in to{};
    to.sin_family = AF_INET;
    to.sin_port = htons(3956);
    inet_pton(AF_INET, address.c_str(), &to.sin_addr);
    unsigned char cmd[8] = {0x42, 0x11, 0x00, 0x02, 0x00, 0x00, 0x00, 0x01};
    ::sendto(fd, cmd, sizeof cmd, 0, reinterpret_cast<sockaddr*>(&to), sizeof to);
    pollfd p{fd, POLLIN, 0};
    bool ok = ::poll(&p, 1, 100) > 0;
    ::close(fd);
    if (ok) return true;
  }
  return false;
}


}  // namespace blurmatch::test
