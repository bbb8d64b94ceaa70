// spatia/core/progress.hpp — a progress bar on stderr for long CLI jobs.
#pragma once

#include <cstddef>
#include <cstdio>
#include <string>

namespace spatia {

/// Draws "label [#####.....] 42/100" on one stderr line, redrawn at most ~10 times a second
/// when stderr is a terminal, and once per 10% otherwise (so logs stay short).
class Progress {
 public:
  Progress(std::string label, std::size_t total, bool enabled = true);
  ~Progress();
  void set(std::size_t done);
  void set_label(std::string label);
  void finish();

 private:
  void draw(bool force);
  std::string label_;
  std::size_t total_;
  std::size_t done_ = 0;
  bool enabled_;
  bool tty_;
  bool finished_ = false;
  int last_decile_ = -1;
  double last_draw_ = -1.0;
};

}  // namespace spatia
