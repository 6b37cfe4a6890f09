// The reference node's per-cloud core (Gunreben et al. 2025, windrow_centerline_centroid_node),
// step for step as that node runs it, without ROS and PCL: the cloud copied into 16-byte points
// (as pcl::fromROSMsg), the whole cloud transformed with a float matrix (as
// pcl::transformPointCloud), the grid of per-cell height vectors, the per-row percentile
// threshold and height-weighted centroid, the shrinking moving average and the ridge points
// (every point of the cloud tested against every centerline point). windrow_centerline_benchmark
// builds it -O2 and times it beside the numpy core on the same points.
//
// Input (a file named on the command line, native byte order): int32 point count, int32 repeats,
// 16 float64 (the sensor-to-target matrix, row-major), 11 float64 (x_min, x_max, y_min, y_max,
// x_grid_resolution, y_grid_resolution, ridge_keep_percent, use_median, min_points_per_cell,
// smoothing_window, height_threshold_percentile), then the points as float32 x, y, z.
// Output: "ms" and the milliseconds of each repeat, "line" and x y z of each centerline point,
// "ridge" and the number of ridge points.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <vector>

namespace {

struct Point {  // pcl::PointXYZ: x, y, z and one float of padding
  float x, y, z, pad;
};

struct Settings {
  double x_min, x_max, y_min, y_max, x_res, y_res, ridge_keep_percent;
  bool use_median;
  int min_points, smoothing_window;
  double percentile;
};

struct Cell {
  std::vector<float> z;
  double sum_z = 0.0;
  int count = 0;

  double median() const {
    if (z.empty()) return 0.0;
    std::vector<float> sorted = z;
    std::sort(sorted.begin(), sorted.end());
    size_t n = sorted.size();
    return n % 2 == 0 ? (sorted[n / 2 - 1] + sorted[n / 2]) / 2.0 : sorted[n / 2];
  }
  double mean() const { return count > 0 ? sum_z / count : 0.0; }
  double height(bool use_median) const { return use_median ? median() : mean(); }
  float top_percent_floor(double percent) const {  // lowest z of the highest percent
    std::vector<float> sorted = z;
    std::sort(sorted.rbegin(), sorted.rend());
    size_t keep = std::max(1, static_cast<int>(z.size() * percent / 100.0));
    keep = std::min(keep, sorted.size());
    return sorted[keep - 1];
  }
};

struct LinePoint {
  double x, y, z;
};

struct Result {
  std::vector<LinePoint> line;
  size_t ridge_points = 0;
};

Result run_core(const std::vector<float>& xyz, const float m[16], const Settings& s) {
  const size_t n = xyz.size() / 3;
  std::vector<Point> cloud(n);  // fromROSMsg
  for (size_t i = 0; i < n; ++i) cloud[i] = {xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2], 1.0f};
  for (auto& p : cloud) {  // transformPointCloud, in place
    float x = p.x, y = p.y, z = p.z;
    p.x = m[0] * x + m[1] * y + m[2] * z + m[3];
    p.y = m[4] * x + m[5] * y + m[6] * z + m[7];
    p.z = m[8] * x + m[9] * y + m[10] * z + m[11];
  }
  const int x_cells = static_cast<int>((s.x_max - s.x_min) / s.x_res) + 1;
  const int y_cells = static_cast<int>((s.y_max - s.y_min) / s.y_res) + 1;
  std::vector<std::vector<Cell>> grid(x_cells, std::vector<Cell>(y_cells));
  for (const auto& p : cloud) {
    if (p.x < s.x_min || p.x > s.x_max || p.y < s.y_min || p.y > s.y_max) continue;
    int xi = std::max(0, std::min(static_cast<int>((p.x - s.x_min) / s.x_res), x_cells - 1));
    int yi = std::max(0, std::min(static_cast<int>((p.y - s.y_min) / s.y_res), y_cells - 1));
    Cell& cell = grid[xi][yi];
    cell.z.push_back(p.z);
    cell.sum_z += p.z;
    cell.count++;
  }
  Result result;
  for (int yi = 0; yi < y_cells; ++yi) {
    std::vector<double> heights;
    for (int xi = 0; xi < x_cells; ++xi)
      if (grid[xi][yi].count >= s.min_points) heights.push_back(grid[xi][yi].height(s.use_median));
    if (heights.empty()) continue;
    std::sort(heights.begin(), heights.end());
    size_t at = std::min(static_cast<size_t>(heights.size() * s.percentile), heights.size() - 1);
    double threshold = heights[at];
    double sum_xw = 0.0, sum_w = 0.0, sum_zw = 0.0;
    for (int xi = 0; xi < x_cells; ++xi) {
      const Cell& cell = grid[xi][yi];
      if (cell.count < s.min_points) continue;
      double h = cell.height(s.use_median);
      if (h > threshold) {
        double w = h - threshold;
        sum_xw += (s.x_min + xi * s.x_res + s.x_res / 2.0) * w;
        sum_zw += h * w;
        sum_w += w;
      }
    }
    if (sum_w > 0) result.line.push_back({sum_xw / sum_w, s.y_min + yi * s.y_res + s.y_res / 2.0, sum_zw / sum_w});
  }
  if (result.line.size() >= 3) {
    int window = std::max(1, s.smoothing_window);
    if (window % 2 == 0) window += 1;
    const int half = window / 2, count = static_cast<int>(result.line.size());
    std::vector<LinePoint> smoothed = result.line;
    for (int i = 0; i < count; ++i) {
      int lo = std::max(0, i - half), hi = std::min(count - 1, i + half);
      double sum = 0.0;
      for (int j = lo; j <= hi; ++j) sum += result.line[j].x;
      smoothed[i].x = sum / (hi - lo + 1);
    }
    result.line = smoothed;
  }
  std::vector<Point> ridge;
  const double radius = std::min(s.x_res, s.y_res) * 0.7;
  for (const auto& c : result.line) {
    int xi = static_cast<int>((c.x - s.x_min) / s.x_res), yi = static_cast<int>((c.y - s.y_min) / s.y_res);
    if (xi < 0 || xi >= x_cells || yi < 0 || yi >= y_cells || grid[xi][yi].z.empty()) continue;
    float z_floor = grid[xi][yi].top_percent_floor(s.ridge_keep_percent);
    for (const auto& p : cloud) {
      double dx = p.x - c.x, dy = p.y - c.y;
      if (std::sqrt(dx * dx + dy * dy) <= radius && p.z >= z_floor) ridge.push_back(p);
    }
  }
  result.ridge_points = ridge.size();
  return result;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: reference_core INPUT\n";
    return 2;
  }
  std::ifstream in(argv[1], std::ios::binary);
  int32_t n = 0, repeats = 0;
  double matrix[16], values[11];
  in.read(reinterpret_cast<char*>(&n), 4).read(reinterpret_cast<char*>(&repeats), 4);
  in.read(reinterpret_cast<char*>(matrix), sizeof matrix).read(reinterpret_cast<char*>(values), sizeof values);
  std::vector<float> xyz(static_cast<size_t>(std::max(n, 0)) * 3);
  in.read(reinterpret_cast<char*>(xyz.data()), static_cast<std::streamsize>(xyz.size() * sizeof(float)));
  if (!in || n < 0 || repeats < 1) {
    std::cerr << "reference_core: " << argv[1] << " is not a complete input file\n";
    return 2;
  }
  float m[16];
  for (int i = 0; i < 16; ++i) m[i] = static_cast<float>(matrix[i]);  // T.cast<float>()
  Settings s{values[0], values[1], values[2], values[3], values[4], values[5], values[6],
             values[7] != 0.0, static_cast<int>(values[8]), static_cast<int>(values[9]), values[10]};
  Result result;
  std::printf("ms");
  for (int r = 0; r < repeats; ++r) {
    auto start = std::chrono::steady_clock::now();
    result = run_core(xyz, m, s);
    std::chrono::duration<double, std::milli> took = std::chrono::steady_clock::now() - start;
    std::printf(" %.6f", took.count());
  }
  std::printf("\nline");
  for (const auto& c : result.line) std::printf(" %.9f %.9f %.9f", c.x, c.y, c.z);
  std::printf("\nridge %zu\n", result.ridge_points);
  return 0;
}
