// Writes the two wrist RGB views of each Bullet task as one PPM sheet per task: top row at reset,
// bottom row when the scripted operator has driven the object halfway from the fixture's entrance
// to its seat (or at success, if sooner); left wrist_1, right wrist_2, each pixel scaled up to a
// square of --scale pixels. Prints which share of each view shows the fixture and the object.
//   cider_render_rgb_views [--out DIR] [--seed N] [--scale K]
//   for f in DIR/*.ppm; do convert "$f" "${f%.ppm}.png"; done

#include "cider_bullet/scripted_operator.hpp"
#include "cider_bullet/tasks.hpp"

#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <string>

using namespace cider_bullet;

namespace {

using Image = std::vector<std::uint8_t>;  // 3 x h x w, channel-major

// Share of the view's pixels painted `part` (exact colours: rendered with full ambient light).
double share(const TaskEnv& env, int view, Rgb part) {
  RgbCameraConfig flat = view == 0 ? env.config().wrist_1 : env.config().wrist_2;
  flat.ambient = 1.0;
  Image img;
  RgbCamera(flat).render(env.gripper_pose(), env.coloured_scene(), img);
  const std::size_t n = img.size() / 3;
  std::size_t count = 0;
  for (std::size_t i = 0; i < n; ++i) count += img[i] == part.r && img[n + i] == part.g && img[2 * n + i] == part.b;
  return static_cast<double>(count) / static_cast<double>(n);
}

void report(const TaskEnv& env, const char* when) {
  std::cout << "  " << std::setw(10) << std::left << when << std::fixed << std::setprecision(1);
  for (int v = 0; v < 2; ++v)
    std::cout << "  wrist_" << v + 1 << ": fixture " << std::setw(5) << std::right << 100 * share(env, v, palette::fixture)
              << " %, object " << std::setw(5) << 100 * share(env, v, palette::held) << " %" << std::left;
  std::cout << '\n';
}

// A 2 x 2 sheet of 3 x h x w images with a 2-pixel gap (scaled), as binary PPM.
void write_sheet(const std::string& path, const Image (&views)[2][2], int w, int h, int scale) {
  const int gap = 2, W = (2 * w + gap) * scale, H = (2 * h + gap) * scale;
  std::vector<std::uint8_t> rgb(static_cast<std::size_t>(W) * H * 3, 255);
  const std::size_t n = static_cast<std::size_t>(w) * h;
  for (int row = 0; row < 2; ++row)
    for (int col = 0; col < 2; ++col)
      for (int y = 0; y < h * scale; ++y)
        for (int x = 0; x < w * scale; ++x) {
          const std::size_t src = static_cast<std::size_t>(y / scale) * w + x / scale;
          const std::size_t dst = (static_cast<std::size_t>(row * (h + gap) * scale + y) * W + col * (w + gap) * scale + x) * 3;
          for (int c = 0; c < 3; ++c) rgb[dst + c] = views[row][col][c * n + src];
        }
  std::ofstream f(path, std::ios::binary);
  f << "P6\n" << W << ' ' << H << "\n255\n";
  f.write(reinterpret_cast<const char*>(rgb.data()), static_cast<std::streamsize>(rgb.size()));
  if (!f) throw std::runtime_error("cannot write " + path);
}

}  // namespace

int main(int argc, char** argv) {
  std::string out = ".";
  std::uint64_t seed = 1;
  int scale = 3;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (i + 1 < argc && a == "--out") out = argv[++i];
    else if (i + 1 < argc && a == "--seed") seed = std::strtoull(argv[++i], nullptr, 10);
    else if (i + 1 < argc && a == "--scale") scale = std::atoi(argv[++i]);
    else {
      std::cerr << "usage: cider_render_rgb_views [--out DIR] [--seed N] [--scale K]\n";
      return 2;
    }
  }
  try {
    if (scale < 1 || scale > 16) throw std::invalid_argument("--scale must be in [1, 16]");
    for (const TaskSpec& spec : all_tasks()) {
      TaskEnvConfig config;
      config.mode = ObservationMode::rgb;
      TaskEnv env(spec, config);
      Image views[2][2];
      const cider::Observation& start = env.reset(seed);
      views[0][0] = start.images[0];
      views[0][1] = start.images[1];
      std::cout << spec.name << " (seed " << seed << ")\n";
      report(env, "reset");
      int steps = 0;
      bool success = false;
      while (steps < env.max_episode_steps() && !success && env.goal_error().along > 0.5 * spec.entry) {
        success = env.step(scripted_action(env)).success;
        ++steps;
      }
      const std::vector<Image> near = env.rgb_views();
      views[1][0] = near[0];
      views[1][1] = near[1];
      report(env, ("step " + std::to_string(steps)).c_str());
      write_sheet(out + "/" + spec.name + ".ppm", views, config.wrist_1.width, config.wrist_1.height, scale);
    }
  } catch (const std::exception& e) {
    std::cerr << "cider_render_rgb_views: " << e.what() << '\n';
    return 1;
  }
  return 0;
}
