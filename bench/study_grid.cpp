// study_grid — the baseline the CPU target is stated against: a straightforward
// list-of-cells grid as in the study, timed on this machine.
//
// The study's CPU grid keeps a fixed number of particle slots per cell (4), clears and
// refills the grid every substep, visits the cells column by column and each particle in a
// cell against every particle of the 3x3 cells around it, pushing both particles of an
// overlapping pair at once (one Gauss-Seidel pass a substep), and then moves every particle
// (Verlet, gravity) and clamps it into the box. This program does that on the lattice scene
// (the same start as `spatia particles bench --scene lattice`), with spatia's constants (dt,
// substeps, gravity, damping, speed limit, response 1), on one thread, and prints the same
// figures as the bench: ms a frame (median), particle-substeps per second, and the overlap
// of the state after the settling frames (mean and max penetration / diameter over all
// contacts). Particles that find their cell full are counted, as the study did not.
//
//   study_grid [n=100000] [settle_frames=300] [frames=10] [grid=300]
//
// Not a backend: nothing else uses it; it exists so that "the study's method on this
// machine" is a measurement, not a figure carried over from another machine.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "spatia/particles/world.hpp"
#include "spatia_scenes/particles.hpp"

namespace {

using namespace spatia;

constexpr int kSlots = 4;  // the study's cell capacity

struct Cell {
  std::uint32_t count;
  std::uint32_t ids[kSlots];
};

struct StudyGrid {
  int cols, rows;
  float lo_x, lo_y, inv_w, inv_h;
  std::vector<Cell> cells;
  std::size_t overflow = 0;  // particles that found their cell full, all substeps together

  int col(float x) const { return std::clamp(static_cast<int>((x - lo_x) * inv_w), 0, cols - 1); }
  int row(float y) const { return std::clamp(static_cast<int>((y - lo_y) * inv_h), 0, rows - 1); }
  Cell& at(int cx, int cy) { return cells[static_cast<std::size_t>(cx) * rows + cy]; }

  void fill(const std::vector<float>& x, const std::vector<float>& y) {
    for (Cell& c : cells) c.count = 0;
    for (std::uint32_t i = 0; i < x.size(); ++i) {
      Cell& c = at(col(x[i]), row(y[i]));
      if (c.count < kSlots) {
        c.ids[c.count++] = i;
      } else {
        ++overflow;
      }
    }
  }
};

struct State {
  std::vector<float> x, y, px, py, r;
};

void solve_pair(State& s, std::uint32_t i, std::uint32_t j, float response) {
  const float dx = s.x[i] - s.x[j];
  const float dy = s.y[i] - s.y[j];
  const float rr = s.r[i] + s.r[j];
  const float d2 = dx * dx + dy * dy;
  if (d2 >= rr * rr || d2 <= 0.0f) return;
  const float d = std::sqrt(d2);
  const float ri2 = s.r[i] * s.r[i], rj2 = s.r[j] * s.r[j];
  const float k = response * (rr - d) / (d * (ri2 + rj2));
  s.x[i] += dx * k * rj2;
  s.y[i] += dy * k * rj2;
  s.x[j] -= dx * k * ri2;
  s.y[j] -= dy * k * ri2;
}

void substep(State& s, StudyGrid& g, const particles::WorldDef& d) {
  const float h = d.dt / static_cast<float>(d.substeps);
  const float keep = 1.0f / (1.0f + d.damping * h);
  const float vmax = d.max_speed * h;
  const std::size_t n = s.x.size();
  // Verlet with gravity and the speed limit.
  for (std::size_t i = 0; i < n; ++i) {
    float vx = (s.x[i] - s.px[i]) * keep, vy = (s.y[i] - s.py[i]) * keep;
    const float v = std::sqrt(vx * vx + vy * vy);
    if (v > vmax) vx *= vmax / v, vy *= vmax / v;
    s.px[i] = s.x[i];
    s.py[i] = s.y[i];
    s.x[i] += vx + d.gravity.x * h * h;
    s.y[i] += vy + d.gravity.y * h * h;
  }
  // Collisions: the grid refilled, cells column by column, 3x3 neighbourhoods.
  g.fill(s.x, s.y);
  for (int cx = 0; cx < g.cols; ++cx) {
    for (int cy = 0; cy < g.rows; ++cy) {
      const Cell& c = g.at(cx, cy);
      for (std::uint32_t a = 0; a < c.count; ++a) {
        const std::uint32_t i = c.ids[a];
        for (int nx = std::max(cx - 1, 0); nx <= std::min(cx + 1, g.cols - 1); ++nx) {
          for (int ny = std::max(cy - 1, 0); ny <= std::min(cy + 1, g.rows - 1); ++ny) {
            const Cell& o = g.at(nx, ny);
            for (std::uint32_t b = 0; b < o.count; ++b)
              if (o.ids[b] != i) solve_pair(s, i, o.ids[b], d.response);
          }
        }
      }
    }
  }
  // The box.
  const Box2& bx = d.bounds;
  for (std::size_t i = 0; i < n; ++i) {
    s.x[i] = std::clamp(s.x[i], bx.lo.x + s.r[i], bx.hi.x - s.r[i]);
    s.y[i] = std::clamp(s.y[i], bx.lo.y + s.r[i], bx.hi.y - s.r[i]);
  }
}

// Mean and max penetration / diameter over all contacts (every pair once, by the grid).
void overlap(const State& s, StudyGrid& g, std::size_t& contacts, double& mean, double& mx) {
  // A grid with unbounded cells for the measurement: particles sorted by cell.
  const std::size_t n = s.x.size();
  std::vector<std::uint32_t> order(n);
  for (std::uint32_t i = 0; i < n; ++i) order[i] = i;
  auto key = [&](std::uint32_t i) { return g.col(s.x[i]) * g.rows + g.row(s.y[i]); };
  std::sort(order.begin(), order.end(), [&](auto a, auto b) { return key(a) < key(b); });
  std::vector<std::uint32_t> start(static_cast<std::size_t>(g.cols) * g.rows + 1, 0);
  for (std::uint32_t i : order) ++start[key(i) + 1];
  for (std::size_t c = 1; c < start.size(); ++c) start[c] += start[c - 1];
  contacts = 0;
  mean = mx = 0.0;
  for (std::uint32_t i = 0; i < n; ++i) {
    const int cx = g.col(s.x[i]), cy = g.row(s.y[i]);
    for (int nx = std::max(cx - 1, 0); nx <= std::min(cx + 1, g.cols - 1); ++nx) {
      for (int ny = std::max(cy - 1, 0); ny <= std::min(cy + 1, g.rows - 1); ++ny) {
        const std::size_t c = static_cast<std::size_t>(nx) * g.rows + ny;
        for (std::uint32_t k = start[c]; k < start[c + 1]; ++k) {
          const std::uint32_t j = order[k];
          if (j <= i) continue;
          const double dx = s.x[i] - s.x[j], dy = s.y[i] - s.y[j];
          const double rr = double{s.r[i]} + s.r[j];
          const double dist = std::sqrt(dx * dx + dy * dy);
          if (dist >= rr) continue;
          const double pen = (rr - dist) / rr;
          ++contacts;
          mean += pen;
          mx = std::max(mx, pen);
        }
      }
    }
  }
  if (contacts > 0) mean /= static_cast<double>(contacts);
}

}  // namespace

int main(int argc, char** argv) {
  auto arg = [&](int i, long fallback) { return argc > i ? std::atol(argv[i]) : fallback; };
  const long n = arg(1, 100000), settle = arg(2, 300), frames = arg(3, 10), grid = arg(4, 300);
  if (n <= 0 || settle < 0 || frames <= 0 || grid <= 0 || grid > 20000) {
    std::fprintf(stderr, "usage: study_grid [n>0] [settle_frames>=0] [frames>0] [grid 1..20000]\n");
    return 2;
  }
  particles::WorldDef d = particles::default_world_def();
  scenes::ParticleSceneDef sd;
  sd.scene = scenes::ParticleScene::lattice;
  sd.n = static_cast<std::size_t>(n);
  auto scene = scenes::make_particle_scene(sd, d);
  if (!scene.ok()) {
    std::fprintf(stderr, "study_grid: %s\n", scene.error().message.c_str());
    return 2;
  }
  const particles::ParticleArrays& p = scene->world.particles();
  State s{p.x, p.y, p.px, p.py, p.r};
  StudyGrid g{static_cast<int>(grid),
              static_cast<int>(grid),
              d.bounds.lo.x,
              d.bounds.lo.y,
              static_cast<float>(grid) / d.bounds.width(),
              static_cast<float>(grid) / d.bounds.height(),
              {},
              0};
  g.cells.resize(static_cast<std::size_t>(grid) * static_cast<std::size_t>(grid));
  for (long f = 0; f < settle; ++f)
    for (int k = 0; k < d.substeps; ++k) substep(s, g, d);
  std::size_t contacts = 0;
  double mean = 0, mx = 0;
  overlap(s, g, contacts, mean, mx);
  std::vector<double> ms;
  for (long f = 0; f < frames; ++f) {
    const auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < d.substeps; ++k) substep(s, g, d);
    ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(ms.begin(), ms.end());
  const double med = ms[ms.size() / 2];
  std::printf(
      "study grid (%d slots a cell, one pass a substep), lattice n %ld, grid %ldx%ld, "
      "%ld settling frames, 1 thread\n",
      kSlots, n, grid, grid, settle);
  std::printf("ms a frame (median of %ld): %.2f  particle-substeps/s: %.3g\n", frames, med,
              static_cast<double>(n) * d.substeps / (med / 1000.0));
  std::printf("after settling: contacts %zu  mean pen/d %.4f  max pen/d %.4f  cell overflows %zu\n",
              contacts, mean, mx, g.overflow);
  return 0;
}
