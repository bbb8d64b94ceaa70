#include "spatia/particles/world.hpp"

#include <fmt/format.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>

#include "cpu_steps.hpp"
#include "solver.hpp"
#include "spatia/core/timer.hpp"

namespace spatia::particles {

WorldDef default_world_def() {
  WorldDef d;
  d.grid_cols = 300;
  d.grid_rows = 300;
  return d;
}

namespace {

bool finite(float v) {
  return std::isfinite(v);
}

Result<std::unique_ptr<Solver>> make_solver(Backend b, bool reference) {
  switch (b) {
    case Backend::naive:
      return make_naive_solver(reference);
    case Backend::grid:
      return make_grid_solver();
    default:
      return make_gpu_solver(b);
  }
}

// Grid size that a world uses: the user's, or cells of one largest diameter.
void resolve_grid(const WorldDef& def, float max_radius, int& cols, int& rows) {
  cols = def.grid_cols;
  rows = def.grid_rows;
  if (cols > 0 && rows > 0) return;
  const float cell = std::max(2.0f * max_radius, 1e-6f);
  const double c = std::floor(static_cast<double>(def.bounds.width()) / cell);
  const double r = std::floor(static_cast<double>(def.bounds.height()) / cell);
  // Keep the automatic grid within the cell budget (cells only grow, which stays correct).
  const double scale = std::max(1.0, std::sqrt(c * r / static_cast<double>(World::kMaxGridCells)));
  cols = static_cast<int>(std::clamp(c / scale, 1.0, 1e9));
  rows = static_cast<int>(std::clamp(r / scale, 1.0, 1e9));
}

GridSpec grid_spec(const WorldDef& def, float max_radius) {
  int cols, rows;
  resolve_grid(def, max_radius, cols, rows);
  return GridSpec::make(def.bounds, cols, rows);
}

Status check_grid(const WorldDef& def, int cols, int rows, float max_radius) {
  if (cols < 0 || rows < 0 || (cols == 0) != (rows == 0)) {
    return invalid_input(
        fmt::format("grid {}x{}: both sizes must be positive, or both 0 (automatic)", cols, rows));
  }
  if (cols == 0) return {};
  const long long cells = static_cast<long long>(cols) * rows;
  if (cells > World::kMaxGridCells) {
    return invalid_input(fmt::format(
        "grid {}x{} has {} cells; at most {} fit the grid's memory budget ({} MiB of cell "
        "starts)",
        cols, rows, cells, World::kMaxGridCells, (World::kMaxGridCells * 4) >> 20));
  }
  const float cw = def.bounds.width() / static_cast<float>(cols);
  const float ch = def.bounds.height() / static_cast<float>(rows);
  if (std::min(cw, ch) < 2.0f * max_radius) {
    return invalid_input(fmt::format(
        "grid {}x{} has cells of {:.6g}x{:.6g}, smaller than the largest particle diameter "
        "{:.6g}; use a coarser grid (at most {}x{}) or 0x0 for automatic",
        cols, rows, cw, ch, 2.0f * max_radius,
        static_cast<int>(def.bounds.width() / (2.0f * max_radius)),
        static_cast<int>(def.bounds.height() / (2.0f * max_radius))));
  }
  return {};
}

}  // namespace

Status check_particle_count(std::size_t n) {
  const long pages = sysconf(_SC_PHYS_PAGES);
  const long page = sysconf(_SC_PAGE_SIZE);
  if (pages <= 0 || page <= 0) return {};  // unknown: let the allocations decide
  const double have = static_cast<double>(pages) * static_cast<double>(page);
  const double need = static_cast<double>(n) * static_cast<double>(kBytesPerParticle);
  if (need <= have) return {};
  return invalid_input(fmt::format(
      "{} particles need about {:.1f} GiB ({} bytes each), more than this machine's {:.1f} GiB "
      "of memory",
      n, need / 1073741824.0, kBytesPerParticle, have / 1073741824.0));
}

Status validate(const WorldDef& d) {
  auto bad = [](std::string what) { return Status(invalid_input(std::move(what))); };
  if (!finite(d.bounds.lo.x) || !finite(d.bounds.lo.y) || !finite(d.bounds.hi.x) ||
      !finite(d.bounds.hi.y) || !(d.bounds.width() > 0.0f) || !(d.bounds.height() > 0.0f)) {
    return bad("bounds: must be finite with lo < hi on both axes");
  }
  if (!finite(d.gravity.x) || !finite(d.gravity.y)) return bad("gravity: must be finite");
  if (!(d.dt > 0.0f) || !finite(d.dt)) return bad(fmt::format("dt: {} must be > 0", d.dt));
  if (d.substeps < 1 || d.substeps > 1000) {
    return bad(fmt::format("substeps: {} must be in 1..1000", d.substeps));
  }
  if (!(d.response > 0.0f && d.response <= 1.0f)) {
    return bad(fmt::format("response: {} must be in (0, 1]", d.response));
  }
  if (!(d.max_speed > 0.0f) || !finite(d.max_speed)) {
    return bad(fmt::format("max_speed: {} must be > 0", d.max_speed));
  }
  if (!(d.damping >= 0.0f) || !finite(d.damping)) {
    return bad(fmt::format("damping: {} must be >= 0", d.damping));
  }
  if (d.iterations < 1 || d.iterations > 100) {
    return bad(fmt::format("iterations: {} must be in 1..100", d.iterations));
  }
  if (d.gpu_block_size < 1 || d.gpu_block_size > 1024) {
    return bad(fmt::format("gpu_block_size: {} must be in 1..1024", d.gpu_block_size));
  }
  if (d.slot_capacity < 1 || d.slot_capacity > 1024) {
    return bad(fmt::format("slot_capacity: {} must be in 1..1024", d.slot_capacity));
  }
  return check_grid(d, d.grid_cols, d.grid_rows, 0.0f);
}

bool inside_container(const WorldDef& d, Vec2 c, float r, float slack) {
  const Box2& b = d.bounds;
  if (d.container == Container::circle) {
    const float dx = c.x - 0.5f * (b.lo.x + b.hi.x);
    const float dy = c.y - 0.5f * (b.lo.y + b.hi.y);
    const float lim = 0.5f * std::min(b.width(), b.height()) - r + slack;
    return lim >= 0.0f && dx * dx + dy * dy <= lim * lim;
  }
  return c.x >= b.lo.x + r - slack && c.x <= b.hi.x - r + slack && c.y >= b.lo.y + r - slack &&
         c.y <= b.hi.y - r + slack;
}

World::World() = default;
World::World(World&&) noexcept = default;
World& World::operator=(World&&) noexcept = default;
World::~World() = default;

Result<World> World::create(const WorldDef& def) {
  if (Status s = validate(def); !s) return s.error();
  World w;
  w.def_ = def;
  if (Status s = w.set_backend(def.backend); !s) return s.error();
  return w;
}

Status World::set_backend(Backend backend) {
  auto solver = make_solver(backend, def_.reference_kernels);
  if (!solver) return solver.error();
  if (Status s = sync(); !s) return s;  // the old backend's state, if it kept it
  solver_ = std::move(*solver);
  def_.backend = backend;
  on_device_ = 0;
  host_stale_ = false;
  return {};
}

const ParticleArrays& World::particles() const {
  // A failed copy leaves the last state that reached the host; step() reports the error.
  (void)sync();
  return p_;
}

ParticleArrays& World::particles_mut() {
  (void)sync();
  on_device_ = 0;  // the caller may change anything: send it all again
  return p_;
}

Status World::sync() const {
  if (!host_stale_) return {};
  if (Status s = solver_->download(p_); !s) return s;
  host_stale_ = false;
  return {};
}

std::size_t World::device_bytes() const {
  return solver_ ? solver_->device_bytes() : 0;
}

Status World::set_grid(int cols, int rows) {
  if (Status s = check_grid(def_, cols, rows, max_radius_); !s) return s;
  def_.grid_cols = cols;
  def_.grid_rows = rows;
  return {};
}

Status World::set_params(const WorldDef& def) {
  WorldDef next = def;
  next.bounds = def_.bounds;  // the container does not change under live particles
  next.container = def_.container;
  if (Status s = validate(next); !s) return s;
  if (Status s = check_grid(next, next.grid_cols, next.grid_rows, max_radius_); !s) return s;
  const Backend backend = next.backend;
  const bool new_solver =
      backend != def_.backend || next.reference_kernels != def_.reference_kernels;
  next.backend = def_.backend;
  // Verlet keeps velocity as the displacement over one substep: when the substep length
  // changes, rescale it so that every particle keeps its velocity.
  const float ratio = (next.dt / static_cast<float>(next.substeps)) / h();
  if (ratio != 1.0f) {
    if (Status s = sync(); !s) return s;
    on_device_ = 0;
    for (std::size_t i = 0; i < p_.size(); ++i) {
      p_.px[i] = p_.x[i] - (p_.x[i] - p_.px[i]) * ratio;
      p_.py[i] = p_.y[i] - (p_.y[i] - p_.py[i]) * ratio;
    }
  }
  def_ = next;
  if (new_solver) return set_backend(backend);
  return {};
}

int World::grid_cols() const {
  int c, r;
  resolve_grid(def_, max_radius_, c, r);
  return c;
}

int World::grid_rows() const {
  int c, r;
  resolve_grid(def_, max_radius_, c, r);
  return r;
}

Status World::add(Vec2 pos, float radius, Vec2 velocity) {
  if (!finite(pos.x) || !finite(pos.y) || !finite(velocity.x) || !finite(velocity.y) ||
      !finite(radius)) {
    return invalid_input(fmt::format("particle ({}, {}) r={} v=({}, {}): values must be finite",
                                     pos.x, pos.y, radius, velocity.x, velocity.y));
  }
  if (Status s = check_radius(radius); !s) return s;
  if (!inside_container(def_, pos, 0.0f)) {
    const Box2& b = def_.bounds;
    return invalid_input(fmt::format(
        "particle at ({}, {}) is outside the world [{}, {}] x [{}, {}]{}", pos.x, pos.y, b.lo.x,
        b.hi.x, b.lo.y, b.hi.y, def_.container == Container::circle ? " (circle container)" : ""));
  }
  const float hh = h();
  p_.x.push_back(pos.x);
  p_.y.push_back(pos.y);
  p_.px.push_back(pos.x - velocity.x * hh);
  p_.py.push_back(pos.y - velocity.y * hh);
  p_.ax.push_back(0.0f);
  p_.ay.push_back(0.0f);
  p_.r.push_back(radius);
  max_radius_ = std::max(max_radius_, radius);
  return {};
}

Status World::check_radius(float radius) const {
  if (!(radius > 0.0f) || !finite(radius)) {
    return invalid_input(fmt::format("radius {} must be > 0 and finite", radius));
  }
  // The contact's mass split divides by (ra² + rb²) times the distance; below this their
  // product underflows to 0 in single precision (two coincident circles of radius 1e-30
  // became NaN) and the pushes are no longer finite.
  if (radius < kMinRadius) {
    return invalid_input(fmt::format(
        "radius {} is below {}, the smallest the single-precision contact arithmetic resolves "
        "(scale the world up instead)",
        radius, kMinRadius));
  }
  const Box2& b = def_.bounds;
  const float half_min = 0.5f * std::min(b.width(), b.height());
  if (radius > half_min) {
    return invalid_input(fmt::format("radius {} does not fit in the container", radius));
  }
  if (radius > max_radius_) return check_grid(def_, def_.grid_cols, def_.grid_rows, radius);
  return {};
}

void World::clear() {
  p_ = ParticleArrays{};
  max_radius_ = 0.0f;
  host_stale_ = false;
  on_device_ = 0;
  if (solver_->owns_state()) (void)solver_->upload(p_, 0);  // drops its state; cannot fail
}

void World::reserve(std::size_t n) {
  for (auto* v : {&p_.x, &p_.y, &p_.px, &p_.py, &p_.ax, &p_.ay, &p_.r}) v->reserve(n);
}

double World::bytes_per_particle() const {
  if (p_.size() == 0) return 0.0;
  std::size_t bytes = 0;
  for (const auto* v : {&p_.x, &p_.y, &p_.px, &p_.py, &p_.ax, &p_.ay, &p_.r})
    bytes += v->capacity() * sizeof(float);
  if (solver_) bytes += solver_->heap_bytes();
  return static_cast<double>(bytes) / static_cast<double>(p_.size());
}

Status World::step(ThreadPool& pool) {
  stats_ = StepStats{};
  if (solver_->owns_state()) return run_on_device(def_.substeps, pool);
  for (int s = 0; s < def_.substeps; ++s) substep_impl(pool);
  return {};
}

Status World::substep(ThreadPool& pool) {
  stats_ = StepStats{};
  if (solver_->owns_state()) return run_on_device(1, pool);
  substep_impl(pool);
  return {};
}

Status World::run_on_device(int substeps, ThreadPool& pool) {
  if (on_device_ != p_.size()) {
    if (Status s = solver_->upload(p_, on_device_); !s) return s;
    on_device_ = p_.size();
  }
  Status s = solver_->run_substeps(def_, grid_spec(def_, max_radius_), substeps, profiling_, stats_,
                                   pool, p_);
  host_stale_ = true;
  return s;
}

void World::substep_impl(ThreadPool& pool) {
  const SubstepParams sp = make_substep_params(def_);
  Stopwatch sw;
  integrate_all(p_, sp, pool);
  stats_.integrate_s += sw.seconds();
  solver_->collide(p_, def_, grid_spec(def_, max_radius_), pool, stats_);
  sw.reset();
  boundary_all(p_, sp, pool);
  stats_.boundary_s += sw.seconds();
}

}  // namespace spatia::particles
