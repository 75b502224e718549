#include "train/local_ranks.h"

#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <iterator>
#include <set>
#include <stdexcept>
#include <thread>

#include <fmt/format.h>

extern char** environ;

namespace posefree {

int free_local_port() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) throw std::runtime_error(fmt::format("free_local_port: socket: {}", std::strerror(errno)));
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof(a);
  const bool ok = bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)) == 0 &&
                  getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) == 0;
  close(fd);
  if (!ok) throw std::runtime_error(fmt::format("free_local_port: no port on 127.0.0.1: {}", std::strerror(errno)));
  return ntohs(a.sin_port);
}

std::vector<std::string> own_command_line() {
  std::ifstream in("/proc/self/cmdline", std::ios::binary);
  const std::string all{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  std::vector<std::string> argv;
  for (size_t start = 0; start < all.size();) {
    const size_t end = all.find('\0', start);
    argv.push_back(all.substr(start, end == std::string::npos ? std::string::npos : end - start));
    if (end == std::string::npos) break;
    start = end + 1;
  }
  if (argv.empty()) throw std::runtime_error("own_command_line: /proc/self/cmdline is unreadable");
  argv[0] = "/proc/self/exe";
  return argv;
}

RankExits run_local_ranks(const std::vector<std::string>& argv, int world, const std::vector<std::string>& extra_env,
                          std::optional<int> port, std::optional<std::chrono::seconds> deadline) {
  if (argv.empty() || world < 1) throw std::invalid_argument("run_local_ranks: no command, or no rank");
  const int master_port = port ? *port : free_local_port();
  const auto start = std::chrono::steady_clock::now();
  std::vector<pid_t> pids;
  for (int rank = 0; rank < world; ++rank) {
    // torchrun's variables and extra_env replace any of the same name this process has.
    std::vector<std::string> env{fmt::format("RANK={}", rank), fmt::format("LOCAL_RANK={}", rank),
                                 fmt::format("WORLD_SIZE={}", world), "MASTER_ADDR=127.0.0.1",
                                 fmt::format("MASTER_PORT={}", master_port)};
    env.insert(env.end(), extra_env.begin(), extra_env.end());
    const auto name_of = [](const std::string& v) { return v.substr(0, v.find('=')); };
    std::set<std::string> replaced;
    for (const auto& v : env) replaced.insert(name_of(v));
    for (char** e = environ; *e; ++e)
      if (!replaced.count(name_of(*e))) env.emplace_back(*e);
    std::vector<char*> envp, args;
    for (auto& s : env) envp.push_back(s.data());
    envp.push_back(nullptr);
    std::vector<std::string> argv_copy = argv;
    for (auto& s : argv_copy) args.push_back(s.data());
    args.push_back(nullptr);
    pid_t pid = 0;
    if (const int err = posix_spawn(&pid, argv[0].c_str(), nullptr, nullptr, args.data(), envp.data()); err != 0) {
      for (pid_t p : pids) kill(p, SIGKILL);
      throw std::runtime_error(fmt::format("could not start rank {} ({}): {}", rank, argv[0], std::strerror(err)));
    }
    pids.push_back(pid);
  }
  RankExits r;
  r.codes.assign(size_t(world), -1);
  for (size_t left = pids.size(); left > 0;) {
    for (size_t i = 0; i < pids.size(); ++i) {
      int status = 0;
      if (pids[i] == 0 || waitpid(pids[i], &status, WNOHANG) != pids[i]) continue;
      r.codes[i] = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      pids[i] = 0;
      --left;
    }
    if (deadline && std::chrono::steady_clock::now() - start > *deadline)
      for (pid_t p : pids)
        if (p) kill(p, SIGKILL);
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return r;
}

}  // namespace posefree
