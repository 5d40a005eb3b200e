// The OctoMap peer of the octree insertion bench: the same scans, inserted with
// OcTree::insertPointCloud (OctoMap's computeUpdate with de-duplicated endpoints, the
// default lazy_eval = false, so pruning as it goes) at the same resolution and range;
// with --discretize, insertPointCloud's discretize = true (one ray per distinct end cell,
// to its centre).
//
//   octomap_insert SCANS.bin RESOLUTION MAX_RANGE [--discretize] [OUT.bt]
//
// SCANS.bin (little endian): "SCN1", u32 scan count, then per scan f32 origin x y z,
// u32 point count, f32 x y z per point. Prints one line of key=value figures: points,
// seconds, points_per_s, size (nodes), leaves, inner, memory_bytes (memoryUsage()),
// bytes_per_node; and writes OUT.bt with writeBinary (max-likelihood, pruned) when given.
#include <octomap/octomap.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <vector>

static bool read_u32(std::ifstream& in, uint32_t& v) {
    return bool(in.read(reinterpret_cast<char*>(&v), 4));
}

int main(int argc, char** argv) {
    if (argc < 4) {
        std::fprintf(stderr, "usage: %s SCANS.bin RESOLUTION MAX_RANGE [--discretize] [OUT.bt]\n",
                     argv[0]);
        return 1;
    }
    bool discretize = false;
    const char* out_bt = nullptr;
    for (int i = 4; i < argc; ++i) {
        if (std::strcmp(argv[i], "--discretize") == 0) {
            discretize = true;
        } else {
            out_bt = argv[i];
        }
    }
    std::ifstream in(argv[1], std::ios::binary);
    char magic[4];
    uint32_t scans = 0;
    if (!in.read(magic, 4) || std::memcmp(magic, "SCN1", 4) != 0 || !read_u32(in, scans)) {
        std::fprintf(stderr, "%s: not a SCN1 scan file\n", argv[1]);
        return 1;
    }
    struct Scan {
        octomap::point3d origin;
        octomap::Pointcloud cloud;
    };
    std::vector<Scan> all(scans);
    size_t points = 0;
    for (auto& s : all) {
        float o[3];
        uint32_t n = 0;
        if (!in.read(reinterpret_cast<char*>(o), 12) || !read_u32(in, n)) return 1;
        s.origin = octomap::point3d(o[0], o[1], o[2]);
        std::vector<float> xyz(3 * size_t(n));
        if (!in.read(reinterpret_cast<char*>(xyz.data()), 12 * std::streamsize(n))) return 1;
        s.cloud.reserve(n);
        for (uint32_t i = 0; i < n; ++i) s.cloud.push_back(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
        points += n;
    }
    octomap::OcTree tree(std::atof(argv[2]));
    double max_range = std::atof(argv[3]);
    auto t0 = std::chrono::steady_clock::now();
    for (auto& s : all) tree.insertPointCloud(s.cloud, s.origin, max_range, false, discretize);
    double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    size_t size = tree.size(), leaves = tree.getNumLeafNodes(), mem = tree.memoryUsage();
    std::printf(
        "points=%zu seconds=%.4f points_per_s=%.0f size=%zu leaves=%zu inner=%zu memory_bytes=%zu "
        "bytes_per_node=%.3f\n",
        points, sec, points / sec, size, leaves, size - leaves, mem, double(mem) / double(size));
    if (out_bt != nullptr && !tree.writeBinary(out_bt)) {
        std::fprintf(stderr, "could not write %s\n", out_bt);
        return 1;
    }
    return 0;
}
