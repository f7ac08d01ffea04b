// Reference for the planner benchmark: Dijkstra with a binary heap (std::priority_queue,
// lazy deletion) on the implicit grid, compiled with -O3. Reads
//   rows cols ndir target repeats, then offsets (2*ndir*2 int32), then weights (rows*cols float64)
// from a binary file and prints "<best seconds> <distance checksum>".
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <limits>
#include <queue>
#include <utility>
#include <vector>

int main(int argc, char** argv) {
  if (argc != 3) { std::fprintf(stderr, "usage: grid_dijkstra INPUT ORIGIN\n"); return 2; }
  FILE* f = std::fopen(argv[1], "rb");
  if (!f) { std::perror("open"); return 2; }
  int32_t hdr[5];
  if (std::fread(hdr, sizeof(int32_t), 5, f) != 5) return 2;
  const int rows = hdr[0], cols = hdr[1], ndir = hdr[2], target = hdr[3], repeats = hdr[4];
  std::vector<int32_t> off(2 * ndir * 2);
  if (std::fread(off.data(), sizeof(int32_t), off.size(), f) != off.size()) return 2;
  const int64_t n = int64_t(rows) * cols;
  std::vector<double> w(n);
  if (std::fread(w.data(), sizeof(double), n, f) != size_t(n)) return 2;
  std::fclose(f);
  const int64_t origin = std::atoll(argv[2]);
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> dist(n);
  double best = inf, check = 0.0;
  for (int rep = 0; rep < repeats; ++rep) {
    auto t0 = std::chrono::steady_clock::now();
    std::fill(dist.begin(), dist.end(), inf);
    using Item = std::pair<double, int64_t>;
    std::priority_queue<Item, std::vector<Item>, std::greater<Item>> pq;
    dist[target] = 0.0;
    pq.push({0.0, target});
    while (!pq.empty()) {
      auto [d, u] = pq.top();
      pq.pop();
      if (d > dist[u]) continue;
      const double cand = w[u] + d;
      if (!(cand < inf)) continue;
      const int r = int(u / cols), c = int(u % cols), par = r & 1;
      for (int k = 0; k < ndir; ++k) {
        const int nr = r + off[(par * ndir + k) * 2], nc = c + off[(par * ndir + k) * 2 + 1];
        if (nr < 0 || nr >= rows || nc < 0 || nc >= cols) continue;
        const int64_t i = int64_t(nr) * cols + nc;
        if (cand < dist[i]) { dist[i] = cand; pq.push({cand, i}); }
      }
    }
    double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (secs < best) best = secs;
    check = dist[origin];
  }
  std::printf("%.9f %.17g\n", best, check);
  return 0;
}
