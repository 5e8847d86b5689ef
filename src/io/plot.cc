#include "src/io/plot.h"

#include <plplot/plplot.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

#include "src/util/atomic_file.h"
#include "src/util/input_error.h"

namespace vsl::io {
namespace {

// A colour bar right of the viewport: the cmap1 gradient from vmin to vmax, labelled.
void ColourBar(const std::string& label, double vmin, double vmax) {
  PLFLT cw, ch;
  PLINT label_opts[] = {PL_COLORBAR_LABEL_RIGHT};
  const char* labels[] = {label.c_str()};
  const char* axis_opts[] = {"bcvtm"};
  PLFLT ticks[] = {0.0};
  PLINT sub_ticks[] = {0};
  PLINT n_values[] = {2};
  PLFLT v0[] = {vmin, vmax};
  const PLFLT* vals[] = {v0};
  plcolorbar(&cw, &ch, PL_COLORBAR_GRADIENT | PL_COLORBAR_LABEL_RIGHT,
             PL_POSITION_RIGHT | PL_POSITION_VIEWPORT, 0.02, 0.0, 0.03, 0.8, 0, 1, 0, 0.0, 0.0, 0,
             0.0, 1, label_opts, labels, 1, axis_opts, ticks, sub_ticks, n_values, vals);
}

// Opens a pngcairo page with a white background and black colour 1.
void BeginPage(const std::string& file, int w, int h) {
  plsdev("pngcairo");
  plsfnam(file.c_str());
  plspage(0, 0, w, h, 0, 0);
  plscolbg(255, 255, 255);
  plinit();
  plscol0(1, 0, 0, 0);
  pladv(0);
}

// Red (slow) -> yellow -> green (fast): the traffic-speed convention of INRIX heatmaps.
void SpeedColourMap() {
  PLFLT pos[] = {0.0, 0.25, 0.5, 0.75, 1.0};
  PLFLT r[] = {0.5, 1.0, 1.0, 0.5, 0.0};
  PLFLT g[] = {0.0, 0.3, 1.0, 0.9, 0.5};
  PLFLT b[] = {0.0, 0.0, 0.3, 0.2, 0.2};
  plscmap1n(256);
  plscmap1l(1, 5, pos, r, g, b, nullptr);
}

}  // namespace

void HeatmapOptions::Validate() const {
  if (!(value_max > value_min)) throw InputError("heatmap: value_max must exceed value_min");
  if (width_px < 100 || height_px < 100) throw InputError("heatmap: figure too small");
}

void WriteHeatmapPng(const std::string& path, const HeatmapOptions& opt,
                     const std::vector<double>& values, int nx, int ny, double x0, double x1,
                     double y0, double y1, const std::vector<std::vector<double>>& overlay_x,
                     const std::vector<std::vector<double>>& overlay_y) {
  opt.Validate();
  if (nx < 1 || ny < 1 || static_cast<int64_t>(values.size()) != int64_t{nx} * ny)
    throw std::invalid_argument("heatmap: values size does not match nx*ny");
  if (!(x1 > x0)) x1 = x0 + 1.0;
  if (!(y1 > y0)) y1 = y0 + 1.0;
  std::vector<PLFLT> buf(values.size());
  for (size_t i = 0; i < values.size(); ++i)
    buf[i] = std::isfinite(values[i]) ? std::clamp(values[i], opt.value_min, opt.value_max)
                                      : opt.value_min;
  std::vector<const PLFLT*> rows(nx);
  for (int i = 0; i < nx; ++i) rows[i] = &buf[static_cast<size_t>(i) * ny];

  util::AtomicOutput out(path);
  BeginPage(out.temp_path(), opt.width_px, opt.height_px);
  SpeedColourMap();
  plcol0(1);
  plvpor(0.1, 0.86, 0.12, 0.9);
  plwind(x0, x1, y0, y1);
  // plimagefr, not plimage: plimage scales the colours to the data's own min..max, so a map
  // whose slowest cell is 17 m/s drew it in the colour of 0 m/s; plimagefr maps
  // [value_min, value_max] onto the colour bar, the same scale on every figure.
  plimagefr(rows.data(), nx, ny, x0, x1, y0, y1, opt.value_min, opt.value_max, opt.value_min,
            opt.value_max, nullptr, nullptr);
  // Overlays (AV trajectories) in black, broken at NaN.
  for (size_t k = 0; k < overlay_x.size() && k < overlay_y.size(); ++k) {
    const auto& xs = overlay_x[k];
    const auto& ys = overlay_y[k];
    std::vector<PLFLT> sx, sy;
    auto flush = [&] {
      if (sx.size() > 1) plline(static_cast<PLINT>(sx.size()), sx.data(), sy.data());
      sx.clear();
      sy.clear();
    };
    for (size_t i = 0; i < xs.size() && i < ys.size(); ++i) {
      if (std::isfinite(xs[i]) && std::isfinite(ys[i])) {
        sx.push_back(xs[i]);
        sy.push_back(ys[i]);
      } else {
        flush();
      }
    }
    flush();
  }
  plbox("bcnst", 0, 0, "bcnstv", 0, 0);
  pllab(opt.x_label.c_str(), opt.y_label.c_str(), opt.title.c_str());

  ColourBar(opt.unit_label, opt.value_min, opt.value_max);
  plend();
  out.Commit();
}

void WriteLinePlotPng(const std::string& path, const LinePlotOptions& opt,
                      const std::vector<LineSeries>& series) {
  double xmin = std::numeric_limits<double>::infinity(), xmax = -xmin;
  double ymin = xmin, ymax = -xmin;
  for (const auto& s : series)
    for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      xmin = std::min(xmin, s.x[i]);
      xmax = std::max(xmax, s.x[i]);
      ymin = std::min(ymin, s.y[i]);
      ymax = std::max(ymax, s.y[i]);
    }
  if (!std::isfinite(xmin)) {
    xmin = 0;
    xmax = 1;
    ymin = 0;
    ymax = 1;
  }
  if (!(xmax > xmin)) xmax = xmin + 1;
  if (!(ymax > ymin)) ymax = ymin + 1;
  const double pad = 0.05 * (ymax - ymin);
  util::AtomicOutput out(path);
  BeginPage(out.temp_path(), opt.width_px, opt.height_px);
  // Distinct colours for up to 6 series (PLplot cmap0 indices set here).
  const int rgb[6][3] = {{31, 119, 180}, {214, 39, 40},   {44, 160, 44},
                         {255, 127, 14}, {148, 103, 189}, {23, 190, 207}};
  for (int i = 0; i < 6; ++i) plscol0(2 + i, rgb[i][0], rgb[i][1], rgb[i][2]);
  plcol0(1);
  plvpor(0.1, 0.95, 0.12, 0.9);
  plwind(xmin, xmax, ymin - pad, ymax + pad);
  plbox("bcnstg", 0, 0, "bcnstvg", 0, 0);
  pllab(opt.x_label.c_str(), opt.y_label.c_str(), opt.title.c_str());
  for (size_t k = 0; k < series.size(); ++k) {
    const auto& s = series[k];
    std::vector<PLFLT> sx, sy;
    for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i)
      if (std::isfinite(s.x[i]) && std::isfinite(s.y[i])) {
        sx.push_back(s.x[i]);
        sy.push_back(s.y[i]);
      }
    plcol0(2 + static_cast<int>(k % 6));
    plwidth(2.0);
    if (sx.size() > 1) plline(static_cast<PLINT>(sx.size()), sx.data(), sy.data());
    // Legend: label text in the series colour along the top of the plot.
    plmtex("t", -1.5 - 1.3 * static_cast<double>(k), 0.02, 0.0, s.label.c_str());
  }
  plwidth(1.0);
  plend();
  out.Commit();
}

void ScatterOptions::Validate() const {
  if (!(colour_max > colour_min)) throw InputError("scatter: colour_max must exceed colour_min");
  if (width_px < 100 || height_px < 100) throw InputError("scatter: figure too small");
}

void WriteScatterPng(const std::string& path, const ScatterOptions& opt,
                     const std::vector<double>& x, const std::vector<double>& y,
                     const std::vector<double>& colour) {
  opt.Validate();
  if (x.size() != y.size() || x.size() != colour.size())
    throw std::invalid_argument("scatter: x, y and colour sizes differ");
  double xmin = std::numeric_limits<double>::infinity(), xmax = -xmin;
  double ymin = xmin, ymax = -xmin;
  for (size_t i = 0; i < x.size(); ++i) {
    if (!std::isfinite(x[i]) || !std::isfinite(y[i])) continue;
    xmin = std::min(xmin, x[i]);
    xmax = std::max(xmax, x[i]);
    ymin = std::min(ymin, y[i]);
    ymax = std::max(ymax, y[i]);
  }
  if (!std::isfinite(xmin)) {
    xmin = ymin = 0.0;
    xmax = ymax = 1.0;
  }
  // Axes from 0: densities and flows are non-negative, and the origin anchors the FD.
  xmin = std::min(0.0, xmin);
  ymin = std::min(0.0, ymin);
  if (!(xmax > xmin)) xmax = xmin + 1.0;
  if (!(ymax > ymin)) ymax = ymin + 1.0;
  util::AtomicOutput out(path);
  BeginPage(out.temp_path(), opt.width_px, opt.height_px);
  SpeedColourMap();
  plcol0(1);
  plvpor(0.1, 0.86, 0.12, 0.9);
  plwind(xmin, 1.04 * xmax, ymin, 1.04 * ymax);
  plbox("bcnstg", 0, 0, "bcnstvg", 0, 0);
  pllab(opt.x_label.c_str(), opt.y_label.c_str(), opt.title.c_str());
  plssym(0.0, 0.6);
  for (size_t i = 0; i < x.size(); ++i) {
    if (!std::isfinite(x[i]) || !std::isfinite(y[i])) continue;
    const double c = std::isfinite(colour[i]) ? colour[i] : opt.colour_min;
    plcol1(std::clamp((c - opt.colour_min) / (opt.colour_max - opt.colour_min), 0.0, 1.0));
    PLFLT px = x[i], py = y[i];
    plpoin(1, &px, &py, 17);
  }
  plcol0(1);
  ColourBar(opt.colour_label, opt.colour_min, opt.colour_max);
  plend();
  out.Commit();
}

}  // namespace vsl::io
