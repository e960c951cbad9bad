#include "cider_bullet/render_svg.hpp"

#include <cider/tools/svg.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>

namespace cider_bullet {

namespace {

using P2 = Eigen::Vector2d;

std::array<Vec3, 8> corners(const Box& b) {
  std::array<Vec3, 8> c;
  for (int i = 0; i < 8; ++i) {
    const Vec3 s((i & 1) ? 1 : -1, (i & 2) ? 1 : -1, (i & 4) ? 1 : -1);
    c[i] = b.pose * Vec3(s.cwiseProduct(b.half));
  }
  return c;
}

// Andrew's monotone chain.
std::vector<P2> hull(std::vector<P2> p) {
  std::sort(p.begin(), p.end(), [](const P2& a, const P2& b) { return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y()); });
  auto cross = [](const P2& o, const P2& a, const P2& b) {
    return (a.x() - o.x()) * (b.y() - o.y()) - (a.y() - o.y()) * (b.x() - o.x());
  };
  std::vector<P2> h(2 * p.size());
  std::size_t k = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    while (k >= 2 && cross(h[k - 2], h[k - 1], p[i]) <= 0) --k;
    h[k++] = p[i];
  }
  for (std::size_t i = p.size() - 1, t = k + 1; i > 0; --i) {
    while (k >= t && cross(h[k - 2], h[k - 1], p[i - 1]) <= 0) --k;
    h[k++] = p[i - 1];
  }
  h.resize(k > 1 ? k - 1 : k);
  return h;
}

struct View {
  int u, v;          // world axes shown right and up
  int depth_axis;    // painter's order: larger value drawn later
  double depth_sign;
  std::string name;
};

}  // namespace

std::string render_svg(const std::string& title, const std::vector<SvgLayer>& layers,
                       const std::vector<SvgDepthImage>& depth_images) {
  for (const SvgDepthImage& depth : depth_images)
    if (static_cast<int>(depth.pixels.size()) != depth.width * depth.height)
      throw std::invalid_argument("render_svg: depth image '" + depth.label + "' has " +
                                  std::to_string(depth.pixels.size()) + " pixels, expected " +
                                  std::to_string(depth.width * depth.height));
  const std::array<View, 2> views{View{0, 1, 2, 1.0, "top (x right, y up)"}, View{0, 2, 1, -1.0, "side (x right, z up)"}};
  Vec3 lo = Vec3::Constant(1e9), hi = -lo;
  for (const SvgLayer& l : layers)
    for (const Box& b : l.boxes)
      for (const Vec3& c : corners(b)) {
        lo = lo.cwiseMin(c);
        hi = hi.cwiseMax(c);
      }
  const double panel = 360, pad = 20, span = std::max({hi.x() - lo.x(), hi.y() - lo.y(), hi.z() - lo.z(), 1e-3}) * 1.1;
  const double scale = panel / span, image_panel = 150;
  const double width = 2 * (panel + pad) + image_panel + 60 + 2 * pad;
  const double height = std::max(panel + 90, 40 + depth_images.size() * (image_panel + 30) + 20 * layers.size() + 20);
  cider::svg::Canvas s(width, height);
  s.text(pad, 18, title, 15);
  for (std::size_t vi = 0; vi < views.size(); ++vi) {
    const View& v = views[vi];
    const double ox = pad + vi * (panel + pad), oy = 40;
    const Vec3 mid = 0.5 * (lo + hi);
    auto map = [&](const Vec3& p) {
      return P2(ox + panel / 2 + (p[v.u] - mid[v.u]) * scale, oy + panel / 2 - (p[v.v] - mid[v.v]) * scale);
    };
    s.rect(ox, oy, panel, panel, "none", "stroke=\"#ccc\"");
    s.text(ox, oy + panel + 15, v.name + ", scale bar 5 cm", 12);
    s.line(ox + 5, oy + panel - 8, ox + 5 + 0.05 * scale, oy + panel - 8, "black", 2);
    struct Item {
      double key;
      std::vector<P2> poly;
      const SvgLayer* layer;
    };
    std::vector<Item> items;
    for (const SvgLayer& l : layers)
      for (const Box& b : l.boxes) {
        std::vector<P2> pts;
        double key = -1e9;
        for (const Vec3& c : corners(b)) {
          pts.push_back(map(c));
          key = std::max(key, v.depth_sign * c[v.depth_axis]);
        }
        items.push_back({key, hull(pts), &l});
      }
    std::stable_sort(items.begin(), items.end(), [](const Item& a, const Item& b) { return a.key < b.key; });
    for (const Item& it : items) {
      std::vector<std::pair<double, double>> points;
      for (const P2& p : it.poly) points.emplace_back(p.x(), p.y());
      s.polygon(points, it.layer->fill, "fill-opacity=\"" + std::to_string(it.layer->opacity) + "\" stroke=\"#333\" stroke-width=\"0.5\"");
    }
  }
  const double ix = pad + 2 * (panel + pad);
  double iy = 40;
  for (const SvgDepthImage& depth : depth_images) {
    if (depth.width <= 0 || depth.height <= 0) continue;
    const double cell = image_panel / std::max(depth.width, depth.height);
    for (int r = 0; r < depth.height; ++r)
      for (int c = 0; c < depth.width; ++c) {
        const std::string g = std::to_string(int(depth.pixels[r * depth.width + c]));
        s.rect(ix + c * cell, iy + r * cell, cell + 0.05, cell + 0.05, "rgb(" + g + ',' + g + ',' + g + ")");
      }
    s.text(ix, iy + depth.height * cell + 14, depth.label, 12);
    iy += depth.height * cell + 30;
  }
  double ly = iy + 10;
  for (const SvgLayer& l : layers) {
    if (l.label.empty()) continue;
    s.rect(ix, ly - 10, 12, 12, l.fill, "fill-opacity=\"" + std::to_string(l.opacity) + "\" stroke=\"#333\"");
    s.text(ix + 18, ly, l.label, 12);
    ly += 18;
  }
  return s.document();
}

}  // namespace cider_bullet
