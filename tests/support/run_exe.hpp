// run_exe.hpp — runs the spatia executable as a user would, for the CLI and viewer tests.
// Needs SPATIA_EXE and SPATIA_TEST_TMP defined by CMake.
#pragma once

#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace {

namespace fs = std::filesystem;

struct Outcome {
  int code = -1;
  std::string out;  // stdout
  std::string err;  // stderr
};

// Runs `command args` through the shell.
inline Outcome run_command(const std::string& command, const std::string& args) {
  fs::create_directories(SPATIA_TEST_TMP);
  // ctest runs each test in its own process, in parallel: one stderr file per process.
  const std::string err_path =
      std::string(SPATIA_TEST_TMP) + "/stderr." + std::to_string(getpid()) + ".txt";
  const std::string cmd = command + " " + args + " 2>" + err_path;
  Outcome r;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  std::array<char, 4096> buf{};
  std::size_t got;
  while ((got = fread(buf.data(), 1, buf.size(), p)) > 0) r.out.append(buf.data(), got);
  const int status = pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream e(err_path);
  std::stringstream ss;
  ss << e.rdbuf();
  r.err = ss.str();
  return r;
}

// Runs `prefix SPATIA_EXE args` through the shell.
inline Outcome run_with(const std::string& prefix, const std::string& args) {
  return run_command(prefix + std::string(SPATIA_EXE), args);
}

inline std::string write(const std::string& name, const std::string& text) {
  fs::create_directories(SPATIA_TEST_TMP);
  const std::string path = std::string(SPATIA_TEST_TMP) + "/" + std::to_string(getpid()) + "." + name;
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

inline Outcome run(const std::string& args) { return run_with("", args); }

}  // namespace
