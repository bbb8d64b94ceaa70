// iso_scene.cpp — a NIfTI volume's isosurface in the viewer: File->Open (a path field), the
// study's camera (WASD to move, right-drag to look) plus orbit (left-drag) and zoom (wheel),
// keys I (interpolation), Q/E (threshold down/up), O (write STL), a threshold slider that
// re-extracts live (into a reused mesh, on all cores), lit shading from the vertex normals.
#include <fmt/format.h>
#include <imgui.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <glm/glm.hpp>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/type_ptr.hpp>
#include <memory>
#include <string>
#include <vector>

#include "../gl_util.hpp"
#include "../viewer.hpp"
#include "spatia/core/thread_pool.hpp"
#include "spatia/core/timer.hpp"
#include "spatia/iso/marching_cubes.hpp"
#include "spatia/iso/mesh_io.hpp"
#include "spatia/iso/volume.hpp"

namespace spatia::viewer {
namespace {

constexpr const char* kVertex = R"(#version 330 core
layout(location = 0) in vec3 pos;
layout(location = 1) in vec3 nrm;
uniform mat4 mvp;
out vec3 v_n;
void main() {
  v_n = nrm;
  gl_Position = mvp * vec4(pos, 1.0);
}
)";

constexpr const char* kFragment = R"(#version 330 core
in vec3 v_n;
uniform vec3 light;      // direction towards the light (from the camera)
out vec4 colour;
void main() {
  vec3 n = normalize(gl_FrontFacing ? v_n : -v_n);
  float diffuse = max(dot(n, light), 0.0);
  vec3 base = gl_FrontFacing ? vec3(0.86, 0.80, 0.72) : vec3(0.45, 0.30, 0.30);
  colour = vec4(base * (0.22 + 0.78 * diffuse), 1.0);
}
)";

class IsoScene final : public Scene {
 public:
  void add_options(CLI::App& cmd) override {
    cmd.add_option("file", path_, "NIfTI volume (.nii, .nii.gz, .hdr/.img)");
    cmd.add_option("--level", level255_, "Threshold on the study's 0..255 scale (by the maximum)")
        ->capture_default_str();
    cmd.add_flag("--no-interp", no_interp_, "Vertices at edge midpoints");
    cmd.add_flag("--close", close_borders_, "Close the surface where the volume's border cuts it");
    cmd.add_option("--browse", browse_dir_, "Start with File -> Open showing this directory");
  }

  Status init() override {
    pool_ = std::make_unique<ThreadPool>(hardware_threads());
    auto program = make_program("iso", kVertex, kFragment);
    if (!program) return program.error();
    program_ = Program(*program);
    vao_ = make_vertex_array();
    vbo_ = make_buffer();
    ebo_ = make_buffer();
    interpolate_ = !no_interp_;
    std::snprintf(path_edit_, sizeof path_edit_, "%s", path_.c_str());
    if (!path_.empty()) {
      if (Status s = open(path_); !s) return s;  // a bad file on the command line is an error
    }
    if (!browse_dir_.empty()) {
      dir_ = browse_dir_;
      list_dir();
      show_browser_ = true;
    }
    return {};
  }

  void frame(const FrameInfo& f) override {
    camera(f);
    if (mesh_.triangles.empty()) return;
    glEnable(GL_DEPTH_TEST);
    glClear(GL_DEPTH_BUFFER_BIT);
    const float aspect = static_cast<float>(f.width) / static_cast<float>(f.height);
    const glm::mat4 proj = glm::perspective(glm::radians(45.0f), aspect, 0.01f * radius_, 20.0f * radius_);
    const glm::mat4 mvp = proj * view_matrix();
    glUseProgram(program_.get());
    glUniformMatrix4fv(glGetUniformLocation(program_.get(), "mvp"), 1, GL_FALSE, glm::value_ptr(mvp));
    const glm::vec3 light = glm::normalize(-forward() + 0.3f * up_dir() + 0.2f * right_dir());
    glUniform3f(glGetUniformLocation(program_.get(), "light"), light.x, light.y, light.z);
    glBindVertexArray(vao_.get());
    glDrawElements(GL_TRIANGLES, static_cast<GLsizei>(mesh_.triangles.size() * 3), GL_UNSIGNED_INT, nullptr);
    glBindVertexArray(0);
    glDisable(GL_DEPTH_TEST);
  }

  void menu() override {
    if (ImGui::BeginMenu("File")) {
      if (ImGui::MenuItem("Open...")) open_browser();
      if (ImGui::MenuItem("Write STL", "O", false, !mesh_.triangles.empty())) report(write_stl());
      ImGui::EndMenu();
    }
  }

  void panel() override {
    browser();
    ImGui::InputText("file", path_edit_, sizeof path_edit_);
    ImGui::SameLine();
    if (ImGui::Button("Open")) report(open(path_edit_));
    if (!vol_) {
      ImGui::TextWrapped("File -> Open... picks a .nii, .nii.gz or .hdr volume (or type its path above).");
    } else {
      ImGui::Text("%d x %d x %d voxels, %s, values %g .. %g", vol_->nx, vol_->ny, vol_->nz, vol_->datatype.c_str(),
                  vol_->min_value, vol_->max_value);
      float l = static_cast<float>(level255_);
      if (ImGui::SliderFloat("threshold (0..255)", &l, 0.5f, 254.5f, "%.1f")) {
        level255_ = l;
        report(extract());
      }
      if (ImGui::Checkbox("interpolate (I)", &interpolate_)) report(extract());
      ImGui::SameLine();
      if (ImGui::Checkbox("close at the borders (C)", &close_borders_)) report(extract());
      ImGui::Text("%zu triangles, %zu vertices; extracted in %.1f ms", mesh_.triangles.size(), mesh_.positions.size(),
                  extract_ms_);
      if (ImGui::Button("write STL (O)")) report(write_stl());
    }
    if (!message_.empty()) ImGui::TextWrapped("%s", message_.c_str());
  }

  std::vector<std::string> help() const override {
    return {"W A S D      move (the study's camera); right drag to look",
            "Left drag    orbit around the surface;  wheel: zoom",
            "Q / E        threshold down / up",
            "I            interpolation on / off",
            "C            close the surface where the volume's border cuts it (on / off)",
            "O            write the surface as STL (beside the current directory)",
            "R            reset the camera"};
  }

  void key(int k) override {
    switch (k) {
      case 'Q':
        level255_ = std::max(0.5, level255_ - 2.0);
        report(extract());
        break;
      case 'E':
        level255_ = std::min(254.5, level255_ + 2.0);
        report(extract());
        break;
      case 'I':
        interpolate_ = !interpolate_;
        report(extract());
        break;
      case 'C':
        close_borders_ = !close_borders_;
        report(extract());
        break;
      case 'O':
        report(write_stl());
        break;
      case 'R':
        reset_camera();
        break;
      default:
        break;
    }
  }

  void release() override {
    program_ = Program();
    vao_ = VertexArray();
    vbo_ = Buffer();
    ebo_ = Buffer();
  }

  nlohmann::json summary() const override {
    return {{"file", path_},
            {"level255", level255_},
            {"interpolate", interpolate_},
            {"close_borders", close_borders_},
            {"triangles", mesh_.triangles.size()},
            {"vertices", mesh_.positions.size()},
            {"browser_entries", show_browser_ ? entries_.size() : 0},
            {"message", message_}};
  }

 private:
  void report(const Status& s) { message_ = s ? message_ : s.error().message; }

  // ---- File -> Open: a small browser over directories and NIfTI files ----
  void open_browser() {
    std::error_code ec;
    dir_ = path_.empty() ? std::filesystem::current_path(ec) : std::filesystem::absolute(path_, ec).parent_path();
    if (ec || dir_.empty()) dir_ = "/";
    list_dir();
    show_browser_ = true;
  }

  void list_dir() {
    entries_.clear();
    std::error_code ec;
    for (auto it = std::filesystem::directory_iterator(dir_, std::filesystem::directory_options::skip_permission_denied, ec);
         !ec && it != std::filesystem::directory_iterator() && entries_.size() < 5000; it.increment(ec)) {
      const auto& e = *it;
      const std::string name = e.path().filename().string();
      const bool is_dir = e.is_directory(ec);
      auto ends = [&](const char* x) {
        const std::size_t n = std::strlen(x);
        return name.size() >= n && name.compare(name.size() - n, n, x) == 0;
      };
      if (is_dir || ends(".nii") || ends(".nii.gz") || ends(".hdr")) entries_.push_back({name, is_dir});
    }
    std::sort(entries_.begin(), entries_.end(), [](const Entry& a, const Entry& b) {
      return a.dir != b.dir ? a.dir : a.name < b.name;
    });
  }

  void browser() {
    if (!show_browser_) return;
    ImGui::SetNextWindowSize(ImVec2(520, 420), ImGuiCond_FirstUseEver);
    if (ImGui::Begin("Open a NIfTI volume", &show_browser_)) {
      ImGui::TextWrapped("%s", dir_.string().c_str());
      if (ImGui::Button("..")) {
        dir_ = dir_.parent_path();
        list_dir();
      }
      ImGui::BeginChild("entries");
      for (const Entry& e : entries_) {
        const std::string label = e.dir ? "[" + e.name + "]" : e.name;
        if (ImGui::Selectable(label.c_str())) {
          if (e.dir) {
            dir_ /= e.name;
            list_dir();
          } else {
            const std::string p = (dir_ / e.name).string();
            std::snprintf(path_edit_, sizeof path_edit_, "%s", p.c_str());
            report(open(p));
            show_browser_ = false;
          }
          break;  // the list changed
        }
      }
      ImGui::EndChild();
    }
    ImGui::End();
  }

  Status open(const std::string& path) {
    auto v = iso::load_nifti(path);
    if (!v) return v.error();
    vol_ = std::make_unique<iso::Volume>(std::move(*v));
    path_ = path;
    message_.clear();
    if (Status s = extract(); !s) return s;
    reset_camera();
    return {};
  }

  Status extract() {
    if (!vol_) return {};
    auto level = iso::level_from_normalized(*vol_, level255_);
    if (!level) return level.error();
    iso::ExtractOptions o;
    o.level = *level;
    o.interpolate = interpolate_;
    o.close_borders = close_borders_;
    Stopwatch sw;
    if (Status s = iso::extract_isosurface(*vol_, o, *pool_, mesh_); !s) return s;
    extract_ms_ = sw.seconds() * 1e3;
    upload();
    message_.clear();
    return {};
  }

  void upload() {
    interleaved_.resize(mesh_.positions.size() * 6);
    for (std::size_t i = 0; i < mesh_.positions.size(); ++i) {
      std::copy(mesh_.positions[i].begin(), mesh_.positions[i].end(), &interleaved_[i * 6]);
      std::copy(mesh_.normals[i].begin(), mesh_.normals[i].end(), &interleaved_[i * 6 + 3]);
    }
    glBindVertexArray(vao_.get());
    glBindBuffer(GL_ARRAY_BUFFER, vbo_.get());
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(interleaved_.size() * sizeof(float)), interleaved_.data(),
                 GL_DYNAMIC_DRAW);
    glEnableVertexAttribArray(0);
    glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 6 * sizeof(float), nullptr);
    glEnableVertexAttribArray(1);
    glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, 6 * sizeof(float), reinterpret_cast<void*>(3 * sizeof(float)));
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, ebo_.get());
    glBufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(mesh_.triangles.size() * 3 * sizeof(std::uint32_t)),
                 mesh_.triangles.data(), GL_DYNAMIC_DRAW);
    glBindVertexArray(0);
  }

  Status write_stl() {
    if (mesh_.triangles.empty()) return invalid_input("no surface to write");
    const std::string stem = std::filesystem::path(path_).filename().string();
    const std::string out = fmt::format("{}_level{:.0f}.stl", stem.substr(0, stem.find('.')), level255_);
    if (Status s = iso::write_mesh(mesh_, out, iso::MeshFormat::stl); !s) return s;
    message_ = "wrote " + out;
    return {};
  }

  // ---- camera: position + yaw/pitch (the study's fly camera); orbit turns about target_ ----
  // z is up (scanner coordinates: z superior); yaw 0 looks along +y (anterior).
  glm::vec3 forward() const {
    return {std::cos(pitch_) * std::sin(yaw_), std::cos(pitch_) * std::cos(yaw_), std::sin(pitch_)};
  }
  glm::vec3 right_dir() const { return glm::normalize(glm::cross(forward(), glm::vec3(0, 0, 1))); }
  glm::vec3 up_dir() const { return glm::cross(right_dir(), forward()); }
  glm::mat4 view_matrix() const { return glm::lookAt(eye_, eye_ + forward(), glm::vec3(0, 0, 1)); }

  void reset_camera() {
    glm::vec3 lo(1e30f), hi(-1e30f);
    for (const auto& p : mesh_.positions) {
      lo = glm::min(lo, glm::vec3(p[0], p[1], p[2]));
      hi = glm::max(hi, glm::vec3(p[0], p[1], p[2]));
    }
    if (mesh_.positions.empty()) lo = hi = glm::vec3(0);
    target_ = 0.5f * (lo + hi);
    radius_ = std::max(0.5f * glm::length(hi - lo), 1.0f);
    // Looking at the face (scanner +y is anterior), slightly from above.
    yaw_ = 3.14159265f;
    pitch_ = -0.15f;
    eye_ = target_ - forward() * (2.6f * radius_);
  }

  void camera(const FrameInfo& f) {
    const float dt = static_cast<float>(std::min(f.dt, 0.1));
    const double dx = f.mouse_x - last_x_, dy = f.mouse_y - last_y_;
    const bool dragging = (f.left || f.right) && had_mouse_;
    last_x_ = f.mouse_x;
    last_y_ = f.mouse_y;
    had_mouse_ = f.left || f.right;
    if (dragging && f.right) {  // look around
      yaw_ += static_cast<float>(dx) * 0.005f;
      pitch_ = std::clamp(pitch_ - static_cast<float>(dy) * 0.005f, -1.5f, 1.5f);
    } else if (dragging && f.left) {  // orbit about the target
      const float dist = glm::length(target_ - eye_);
      yaw_ += static_cast<float>(dx) * 0.005f;
      pitch_ = std::clamp(pitch_ - static_cast<float>(dy) * 0.005f, -1.5f, 1.5f);
      eye_ = target_ - forward() * dist;
    }
    if (f.scroll != 0.0f) {
      const float dist = glm::length(target_ - eye_) * std::pow(0.88f, f.scroll);
      eye_ = target_ - forward() * std::max(dist, 0.05f * radius_);
    }
    if (!ImGui::GetIO().WantCaptureKeyboard) {
      const float speed = radius_ * 0.8f * dt;
      if (ImGui::IsKeyDown('W')) eye_ += forward() * speed;
      if (ImGui::IsKeyDown('S')) eye_ -= forward() * speed;
      if (ImGui::IsKeyDown('A')) eye_ -= right_dir() * speed;
      if (ImGui::IsKeyDown('D')) eye_ += right_dir() * speed;
    }
  }

  struct Entry {
    std::string name;
    bool dir = false;
  };
  bool show_browser_ = false;
  std::string browse_dir_;
  std::filesystem::path dir_;
  std::vector<Entry> entries_;
  std::string path_;
  char path_edit_[1024] = {};
  double level255_ = 100.0;
  bool no_interp_ = false;
  bool interpolate_ = true;
  bool close_borders_ = false;
  std::unique_ptr<iso::Volume> vol_;
  std::unique_ptr<ThreadPool> pool_;
  Mesh mesh_;
  std::vector<float> interleaved_;
  double extract_ms_ = 0.0;
  std::string message_;
  glm::vec3 eye_{0, -3, 0}, target_{0, 0, 0};
  float yaw_ = 0.0f, pitch_ = 0.0f, radius_ = 1.0f;
  double last_x_ = 0.0, last_y_ = 0.0;
  bool had_mouse_ = false;
  Program program_;
  VertexArray vao_;
  Buffer vbo_, ebo_;
};

}  // namespace

SPATIA_REGISTER_SCENE(IsoScene, "iso", "NIfTI volume isosurface (marching cubes)");

}  // namespace spatia::viewer
