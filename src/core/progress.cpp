#include "spatia/core/progress.hpp"

#include <unistd.h>

#include <chrono>

namespace spatia {

namespace {
double now_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}
}  // namespace

Progress::Progress(std::string label, std::size_t total, bool enabled)
    : label_(std::move(label)), total_(total), enabled_(enabled), tty_(isatty(2) != 0) {}

Progress::~Progress() { finish(); }

void Progress::set(std::size_t done) {
  done_ = done > total_ ? total_ : done;
  draw(false);
}

void Progress::set_label(std::string label) {
  label_ = std::move(label);
  if (tty_) draw(true);  // logs get a line per 10% only
}

void Progress::finish() {
  if (finished_ || !enabled_) return;
  done_ = total_;
  draw(true);
  if (tty_) std::fputc('\n', stderr);
  finished_ = true;
}

void Progress::draw(bool force) {
  if (!enabled_ || finished_) return;
  const double frac = total_ == 0 ? 1.0 : static_cast<double>(done_) / static_cast<double>(total_);
  if (tty_) {
    const double t = now_seconds();
    if (!force && t - last_draw_ < 0.1 && done_ != total_) return;
    last_draw_ = t;
    constexpr int kWidth = 30;
    const int filled = static_cast<int>(frac * kWidth);
    std::string bar(static_cast<std::size_t>(filled), '#');
    bar.append(static_cast<std::size_t>(kWidth - filled), '.');
    std::fprintf(stderr, "\r%s [%s] %zu/%zu\x1b[K", label_.c_str(), bar.c_str(), done_, total_);
  } else {
    const int decile = static_cast<int>(frac * 10.0);
    if (!force && decile == last_decile_) return;
    last_decile_ = decile;
    std::fprintf(stderr, "%s %3d%% (%zu/%zu)\n", label_.c_str(), decile * 10, done_, total_);
  }
  std::fflush(stderr);
}

}  // namespace spatia
