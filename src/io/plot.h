// PNG figures a person would rather look at than read: time-space heatmaps (like the
// paper's data-processing figure) and line plots (learning curves). Rendered with PLplot's
// pngcairo driver into a temporary file that is renamed into place (atomic output).
// PLplot keeps global state: call from one thread at a time.
#ifndef VSL_SRC_IO_PLOT_H_
#define VSL_SRC_IO_PLOT_H_

#include <string>
#include <vector>

namespace vsl::io {

struct HeatmapOptions {
  std::string title;
  std::string x_label = "time (min)";
  std::string y_label = "position (m)";
  std::string unit_label = "m/s";
  double value_min = 0.0;  // colour scale
  double value_max = 30.0;
  int width_px = 1000;
  int height_px = 520;
  void Validate() const;
};

// values: row-major (nx, ny) with x = time axis (nx samples over [x0, x1]) and y = space
// (ny samples over [y0, y1]). NaN cells are drawn at the bottom of the scale.
// overlay_x/overlay_y: optional trajectories drawn as black lines (e.g. AVs), one vector
// per trajectory, NaN breaks a line.
void WriteHeatmapPng(const std::string& path, const HeatmapOptions& opt,
                     const std::vector<double>& values, int nx, int ny, double x0, double x1,
                     double y0, double y1,
                     const std::vector<std::vector<double>>& overlay_x = {},
                     const std::vector<std::vector<double>>& overlay_y = {});

struct LineSeries {
  std::string label;
  std::vector<double> x;
  std::vector<double> y;
};

struct LinePlotOptions {
  std::string title;
  std::string x_label;
  std::string y_label;
  int width_px = 900;
  int height_px = 500;
};

void WriteLinePlotPng(const std::string& path, const LinePlotOptions& opt,
                      const std::vector<LineSeries>& series);

// Scatter plot of (x[i], y[i]) with each point coloured by colour[i] on the heatmap's
// colour scale [colour_min, colour_max] (e.g. the paper's density-throughput scatter of
// Edie cells coloured by AV share). Points with a non-finite coordinate are skipped; a
// non-finite colour is drawn at colour_min.
struct ScatterOptions {
  std::string title;
  std::string x_label;
  std::string y_label;
  std::string colour_label;
  double colour_min = 0.0;
  double colour_max = 1.0;
  int width_px = 900;
  int height_px = 600;
  void Validate() const;
};

void WriteScatterPng(const std::string& path, const ScatterOptions& opt,
                     const std::vector<double>& x, const std::vector<double>& y,
                     const std::vector<double>& colour);

}  // namespace vsl::io

#endif  // VSL_SRC_IO_PLOT_H_
