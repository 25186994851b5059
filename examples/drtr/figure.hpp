// Figures the drtr program writes (PNG, via cairo): image panels, world maps, paths, plots.
// Map panels draw the simulator's world frame W (x east, y south) north-up: screen x = W x and
// screen y = W y, scaled to fit.
#pragma once

#include <cairo.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/scan_image.hpp"
#include "drtr/io/atomic_file.hpp"

namespace drtr::cli {

struct Rgb {
  double r, g, b;
};

/// A drawing canvas made of panels; save() writes the PNG atomically.
class Figure {
 public:
  Figure(int width, int height)
      : surface_(cairo_image_surface_create(CAIRO_FORMAT_RGB24, width, height)),
        cr_(cairo_create(surface_)) {
    cairo_set_source_rgb(cr_, 1, 1, 1);
    cairo_paint(cr_);
  }
  ~Figure() {
    cairo_destroy(cr_);
    cairo_surface_destroy(surface_);
  }
  Figure(const Figure&) = delete;
  Figure& operator=(const Figure&) = delete;

  cairo_t* cr() { return cr_; }

  void title(double x, double y, const std::string& text, double size = 16) {
    draw_text(x, y, text, size, CAIRO_FONT_WEIGHT_BOLD, 0.0);
  }

  void text(double x, double y, const std::string& text, double size = 12) {
    draw_text(x, y, text, size, CAIRO_FONT_WEIGHT_NORMAL, 0.1);
  }

  /// Draws a grayscale image into the box (x, y, w, h), mapping [lo, hi] to black..white with a
  /// gamma (< 1 brightens faint returns, as radar viewers do).
  void image(const ImageX<float>& img, double x, double y, double w, double h, float lo, float hi,
             double gamma = 1.0) {
    const int rows = static_cast<int>(img.rows()), cols = static_cast<int>(img.cols());
    cairo_surface_t* s = cairo_image_surface_create(CAIRO_FORMAT_RGB24, cols, rows);
    cairo_surface_flush(s);
    unsigned char* data = cairo_image_surface_get_data(s);
    const int stride = cairo_image_surface_get_stride(s);
    const float span = hi > lo ? hi - lo : 1.0f;
    for (int i = 0; i < rows; ++i) {
      auto* row = reinterpret_cast<std::uint32_t*>(data + static_cast<std::ptrdiff_t>(i) * stride);
      for (int j = 0; j < cols; ++j) {
        const double v = std::clamp((img(i, j) - lo) / span, 0.0f, 1.0f);
        const auto g = static_cast<std::uint32_t>(std::lround(255.0 * std::pow(v, gamma)));
        row[j] = (g << 16) | (g << 8) | g;
      }
    }
    cairo_surface_mark_dirty(s);
    cairo_save(cr_);
    cairo_rectangle(cr_, x, y, w, h);
    cairo_clip(cr_);
    cairo_translate(cr_, x, y);
    cairo_scale(cr_, w / cols, h / rows);
    cairo_set_source_surface(cr_, s, 0, 0);
    cairo_pattern_set_filter(cairo_get_source(cr_), CAIRO_FILTER_GOOD);
    cairo_paint(cr_);
    cairo_restore(cr_);
    cairo_surface_destroy(s);
  }

  void save(const std::string& path) {
    std::vector<std::uint8_t> bytes;
    cairo_surface_flush(surface_);
    const cairo_status_t status = cairo_surface_write_to_png_stream(
        surface_,
        [](void* closure, const unsigned char* data, unsigned int length) {
          auto* out = static_cast<std::vector<std::uint8_t>*>(closure);
          out->insert(out->end(), data, data + length);
          return CAIRO_STATUS_SUCCESS;
        },
        &bytes);
    if (status != CAIRO_STATUS_SUCCESS)
      throw Error(ErrorCode::kIo, path + ": cairo could not encode the figure: " +
                                      cairo_status_to_string(status));
    write_file_atomically(path, bytes);
  }

 private:
  void draw_text(double x, double y, const std::string& text, double size,
                 cairo_font_weight_t weight, double gray) {
    cairo_set_source_rgb(cr_, gray, gray, gray);
    cairo_select_font_face(cr_, "sans-serif", CAIRO_FONT_SLANT_NORMAL, weight);
    cairo_set_font_size(cr_, size);
    cairo_move_to(cr_, x, y);
    cairo_show_text(cr_, text.c_str());
  }

  cairo_surface_t* surface_;
  cairo_t* cr_;
};

/// Maps world coordinates [m] in a bounding box to a screen box, keeping the aspect ratio.
class MapView {
 public:
  MapView(Figure& figure, double x, double y, double w, double h, Eigen::Vector2d min_corner,
          Eigen::Vector2d max_corner)
      : figure_(figure), x_(x), y_(y), w_(w), h_(h), min_(min_corner) {
    const Eigen::Vector2d size = (max_corner - min_corner).cwiseMax(Eigen::Vector2d(1e-6, 1e-6));
    scale_ = std::min(w / size.x(), h / size.y());
    offset_ = Eigen::Vector2d((w - scale_ * size.x()) / 2, (h - scale_ * size.y()) / 2);
    cairo_t* cr = figure_.cr();
    cairo_set_source_rgb(cr, 0.97, 0.97, 0.97);
    cairo_rectangle(cr, x, y, w, h);
    cairo_fill(cr);
  }

  double scale() const { return scale_; }

  Eigen::Vector2d screen(const Eigen::Vector2d& p) const {
    return Eigen::Vector2d(x_ + offset_.x() + scale_ * (p.x() - min_.x()),
                           y_ + offset_.y() + scale_ * (p.y() - min_.y()));
  }

  void line(const Eigen::Vector2d& a, const Eigen::Vector2d& b, Rgb c, double width) {
    cairo_t* cr = figure_.cr();
    const auto sa = screen(a), sb = screen(b);
    cairo_set_source_rgb(cr, c.r, c.g, c.b);
    cairo_set_line_width(cr, width);
    cairo_move_to(cr, sa.x(), sa.y());
    cairo_line_to(cr, sb.x(), sb.y());
    cairo_stroke(cr);
  }

  void polyline(const std::vector<Eigen::Vector2d>& points, Rgb c, double width) {
    if (points.size() < 2) return;
    cairo_t* cr = figure_.cr();
    cairo_set_source_rgb(cr, c.r, c.g, c.b);
    cairo_set_line_width(cr, width);
    cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
    auto s = screen(points[0]);
    cairo_move_to(cr, s.x(), s.y());
    for (std::size_t i = 1; i < points.size(); ++i) {
      s = screen(points[i]);
      cairo_line_to(cr, s.x(), s.y());
    }
    cairo_stroke(cr);
  }

  void dot(const Eigen::Vector2d& p, double radius_px, Rgb c, double alpha = 1.0) {
    cairo_t* cr = figure_.cr();
    const auto s = screen(p);
    cairo_set_source_rgba(cr, c.r, c.g, c.b, alpha);
    cairo_arc(cr, s.x(), s.y(), radius_px, 0, 2 * M_PI);
    cairo_fill(cr);
  }

  /// A pose marker: a dot with a short line along the heading (angle clockwise from +x in W).
  void pose(const Eigen::Vector2d& p, double heading, double length_m, Rgb c) {
    dot(p, 3.0, c);
    line(p, p + length_m * Eigen::Vector2d(std::cos(heading), std::sin(heading)), c, 2.0);
  }

 private:
  Figure& figure_;
  double x_, y_, w_, h_;
  Eigen::Vector2d min_;
  double scale_ = 1;
  Eigen::Vector2d offset_;
};

}  // namespace drtr::cli
