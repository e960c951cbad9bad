#include "cider_bullet/scripted_operator.hpp"
#include "cider_bullet/tasks.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <functional>
#include <stdexcept>
#include <string>
#include <utility>

using namespace cider_bullet;

namespace {

using Image = std::vector<std::uint8_t>;

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "<no exception>";
}

// A 32x32 camera at the origin of an identity gripper looking along +y (image right = +x, up = +z).
RgbCameraConfig looking_along_y() {
  RgbCameraConfig c;
  c.width = c.height = 32;
  c.eye = Vec3::Zero();
  c.look_at = Vec3(0, 1, 0);
  c.background = Rgb{5, 6, 7};
  c.ambient = 0.2;
  return c;
}

Rgb pixel(const Image& img, int w, int h, int row, int col) {
  const std::size_t n = static_cast<std::size_t>(w) * h, i = static_cast<std::size_t>(row) * w + col;
  return Rgb{img[i], img[n + i], img[2 * n + i]};
}

bool same(Rgb a, Rgb b) { return a.r == b.r && a.g == b.g && a.b == b.b; }

// Share of the view's pixels painted `part`, read off a rendering with full ambient light.
double share(const TaskEnv& env, const RgbCameraConfig& view, Rgb part) {
  RgbCameraConfig flat = view;
  flat.ambient = 1.0;
  Image img;
  RgbCamera(flat).render(env.gripper_pose(), env.coloured_scene(), img);
  int count = 0;
  for (int r = 0; r < flat.height; ++r)
    for (int c = 0; c < flat.width; ++c) count += same(pixel(img, flat.width, flat.height, r, c), part);
  return static_cast<double>(count) / (flat.width * flat.height);
}

int differing_pixels(const Image& a, const Image& b) {
  REQUIRE(a.size() == b.size());
  const std::size_t n = a.size() / 3;
  int count = 0;
  for (std::size_t i = 0; i < n; ++i) count += a[i] != b[i] || a[n + i] != b[n + i] || a[2 * n + i] != b[2 * n + i];
  return count;
}

}  // namespace

TEST_CASE("RGB camera: a box in front colours exactly the pixels it covers, shaded by the light") {
  ColouredBoxes scene;
  scene.add({box(Vec3(0.1, 0.1, 0.1), Vec3(0, 0.5, 0))}, Rgb{200, 0, 100});
  // Its front face at y = 0.4 spans |x|, |z| <= 0.1, i.e. tan <= 0.25: pixels 12..19 of 32 at 90 degrees.
  for (const auto& [light, expected] : {std::pair{Vec3(0, -1, 0), Rgb{200, 0, 100}}, std::pair{Vec3(0, 0, 1), Rgb{40, 0, 20}}}) {
    RgbCameraConfig c = looking_along_y();
    c.light_direction = light;
    Image img;
    RgbCamera(c).render(Pose::Identity(), scene, img);
    REQUIRE(img.size() == 3u * 32 * 32);
    int covered = 0;
    for (int r = 0; r < 32; ++r)
      for (int col = 0; col < 32; ++col) {
        const bool inside = r >= 12 && r <= 19 && col >= 12 && col <= 19;
        const Rgb p = pixel(img, 32, 32, r, col);
        CAPTURE(r);
        CAPTURE(col);
        CHECK(same(p, inside ? expected : c.background));
        covered += inside && same(p, expected);
      }
    CHECK(covered == 64);
  }
}

TEST_CASE("RGB camera: image right is the camera's right, image up the gripper's +z; nearer boxes hide farther") {
  ColouredBoxes scene;
  scene.add({box(Vec3(0.05, 0.05, 0.05), Vec3(0.3, 0.5, 0.3))}, Rgb{0, 250, 0});   // up and to the right
  scene.add({box(Vec3(0.5, 0.01, 0.5), Vec3(0, 0.9, 0))}, Rgb{0, 0, 250});         // a wall behind it
  RgbCameraConfig c = looking_along_y();
  c.ambient = 1.0;
  Image img;
  RgbCamera(c).render(Pose::Identity(), scene, img);
  int green = 0, green_outside_top_right = 0;
  for (int r = 0; r < 32; ++r)
    for (int col = 0; col < 32; ++col) {
      const Rgb p = pixel(img, 32, 32, r, col);
      green += p.g == 250;
      green_outside_top_right += p.g == 250 && !(r < 16 && col >= 16);
    }
  CHECK(green > 10);
  CHECK(green_outside_top_right == 0);
  CHECK(same(pixel(img, 32, 32, 16, 16), Rgb{0, 0, 250}));  // the wall at the centre
  CHECK(same(pixel(img, 32, 32, 0, 0), c.background));      // beyond the wall's edge
}

TEST_CASE("RGB camera: rendering is deterministic, and the RGB mode's observations repeat per seed") {
  for (const TaskSpec& spec : all_tasks()) {
    CAPTURE(spec.name);
    TaskEnvConfig config;
    config.mode = ObservationMode::rgb;
    TaskEnv a(spec, config), b(spec, config);
    const Image first = a.reset(5).images[0];
    CHECK(b.reset(5).images[0] == first);
    CHECK(a.rgb_views() == a.rgb_views());
    for (int t = 0; t < 10; ++t) {
      const cider::Vector action = scripted_action(a);
      CHECK(a.step(action).observation.images == b.step(action).observation.images);
    }
  }
}

TEST_CASE("RGB mode: proprio state and two 3-channel wrist views that change when the gripper moves") {
  for (const TaskSpec& spec : all_tasks()) {
    CAPTURE(spec.name);
    TaskEnvConfig config;
    config.mode = ObservationMode::rgb;
    config.wrist_1.width = 48;
    config.wrist_1.height = 40;
    TaskEnv env(spec, config);
    const cider::ObservationSpec s = env.observation_spec();
    CHECK(s.state_dim == TaskEnv::kProprioDim);
    REQUIRE(s.cameras.size() == 2);
    CHECK(s.cameras[0].name == "wrist_1");
    CHECK(s.cameras[1].name == "wrist_2");
    CHECK(s.cameras[0].channels == 3);
    CHECK(s.cameras[0].pixels() == 3 * 48 * 40);
    CHECK(s.cameras[1].pixels() == 3 * 64 * 64);
    const cider::Observation start = env.reset(3);
    REQUIRE(start.images.size() == 2);
    CHECK(start.images[0].size() == 3u * 48 * 40);
    CHECK(start.images[1].size() == 3u * 64 * 64);
    cider::Vector sideways_and_turning = cider::Vector::Zero(6);
    sideways_and_turning[0] = 1;
    sideways_and_turning[5] = 1;
    cider::Observation moved;
    for (int t = 0; t < 5; ++t) moved = env.step(sideways_and_turning).observation;  // ~2.5 cm along +x, ~0.2 rad yaw
    // The object and the fingers move with the cameras; the table's edge and the fixture do not.
    CHECK(differing_pixels(start.images[0], moved.images[0]) > 48 * 40 / 50);
    CHECK(differing_pixels(start.images[1], moved.images[1]) > 64 * 64 / 50);
    CHECK(differing_pixels(moved.images[1], env.rgb_views()[1]) == 0);
  }
}

TEST_CASE("RGB views: the fixture and the held object are both in view when the operator nears the seat") {
  for (const TaskSpec& spec : all_tasks()) {
    CAPTURE(spec.name);
    TaskEnvConfig config;
    config.mode = ObservationMode::rgb;
    TaskEnv env(spec, config);
    env.reset(1);
    for (int t = 0; t < env.max_episode_steps() && env.goal_error().along > 0.5 * spec.entry; ++t)
      if (env.step(scripted_action(env)).success) break;
    for (const RgbCameraConfig& view : {config.wrist_1, config.wrist_2}) {
      CHECK(share(env, view, palette::fixture) > 0.02);
      CHECK(share(env, view, palette::held) > 0.01);
    }
  }
}

TEST_CASE("RGB camera: invalid configurations throw naming the field") {
  const auto message = [](const std::function<void(RgbCameraConfig&)>& spoil) {
    RgbCameraConfig c;
    spoil(c);
    return message_of([&] { RgbCamera camera(c); });
  };
  CHECK(message([](RgbCameraConfig& c) { c.width = 0; }).find("RgbCameraConfig.width") != std::string::npos);
  CHECK(message([](RgbCameraConfig& c) { c.height = 2000; }).find("RgbCameraConfig.height") != std::string::npos);
  CHECK(message([](RgbCameraConfig& c) { c.fov_deg = 180; }).find("RgbCameraConfig.fov_deg") != std::string::npos);
  CHECK(message([](RgbCameraConfig& c) { c.far = 0; }).find("RgbCameraConfig.far") != std::string::npos);
  CHECK(message([](RgbCameraConfig& c) { c.look_at = c.eye; }).find("RgbCameraConfig.look_at") != std::string::npos);
  CHECK(message([](RgbCameraConfig& c) { c.eye.x() = std::nan(""); }).find("RgbCameraConfig.eye") != std::string::npos);
  CHECK(message([](RgbCameraConfig& c) { c.light_direction.setZero(); }).find("RgbCameraConfig.light_direction") != std::string::npos);
  CHECK(message([](RgbCameraConfig& c) { c.ambient = 1.5; }).find("RgbCameraConfig.ambient") != std::string::npos);
  TaskEnvConfig config;
  config.wrist_2.width = -1;
  CHECK(message_of([&] { TaskEnv env(socket_insertion(), config); }).find("RgbCameraConfig.width") != std::string::npos);
  ColouredBoxes mismatched;
  mismatched.boxes.push_back(box(Vec3::Constant(0.1), Vec3(0, 0.5, 0)));
  Image img;
  CHECK_THROWS_AS(RgbCamera(RgbCameraConfig{}).render(Pose::Identity(), mismatched, img), std::invalid_argument);
}

TEST_CASE("cast_frame gives cast_ray's hits bit for bit on the task scenes, from every camera") {
  Rng rng(11);
  for (const TaskSpec& spec : all_tasks()) {
    CAPTURE(spec.name);
    TaskEnvConfig config;
    TaskEnv env(spec, config);
    for (int episode = 0; episode < 3; ++episode) {
      env.reset(episode);
      for (int t = 0; t < 40; ++t) env.step(scripted_action(env, 0.5, rng));
      const ColouredBoxes scene = env.coloured_scene();
      for (const PinholeGeometry& g : {config.camera.pinhole(), config.wrist_1.pinhole(), config.wrist_2.pinhole()}) {
        const PinholeRays rays(g);
        const Pose cam = rays.camera_pose(env.gripper_pose());
        std::vector<RayHit> hits;
        cast_frame(rays, cam, scene.boxes, 1.0, hits);
        REQUIRE(hits.size() == rays.rays().size());
        int mismatches = 0, hit_pixels = 0;
        for (std::size_t i = 0; i < hits.size(); ++i) {
          const RayHit one = cast_ray(cam.translation(), cam.linear() * rays.rays()[i], scene.boxes, 1.0);
          mismatches += one.box != hits[i].box || one.distance != hits[i].distance;
          hit_pixels += one.box >= 0;
        }
        CHECK(mismatches == 0);
        CHECK(hit_pixels > 0);
      }
    }
  }
}
