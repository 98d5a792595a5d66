// The hrad command line as a user drives it: exit codes, messages, output files.
#include <doctest/doctest.h>

#include <nlohmann/json.hpp>
#include "cli_util.h"

#include "test_util.h"

#include <sys/wait.h>
#include <array>
#include <cstdio>
#include <fstream>
#include <sstream>

namespace {

using hrad::test::Run;
using hrad::test::runHrad;

std::string readAll(const std::string &path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

bool exists(const std::string &path) {
  return std::filesystem::exists(path);
}

const std::string kMtl = "newmtl light\nKd 0 0 0\nKe 5 5 5\nnewmtl white\nKd 0.5 0.5 0.5\n";
const std::string kScene =
    "mtllib s.mtl\nusemtl white\nv 0 0 0\nv 0 0 1\nv 1 0 1\nv 1 0 0\nf 1 2 3 4\n"
    "usemtl light\nv 0.25 1 0.25\nv 0.75 1 0.25\nv 0.75 1 0.75\nv 0.25 1 0.75\nf 5 6 7 8\n";

}  // namespace

TEST_CASE("solve writes the element CSV with the documented columns and a stats JSON") {
  hrad::test::writeFile("cli/s.mtl", kMtl);
  std::string obj = hrad::test::writeFile("cli/s.obj", kScene);
  std::string csv = (hrad::test::tempDir() / "cli/el.csv").string();
  std::string stats = (hrad::test::tempDir() / "cli/st.json").string();
  Run r = runHrad("solve " + obj + " --quiet --export-elements " + csv + " --stats " + stats);
  REQUIRE(r.exitCode == 0);
  std::string text = readAll(csv);
  std::string header = text.substr(0, text.find('\n'));
  for (const char *col : {"patch", "material", "depth", "area", "cx", "cy", "cz", "nx", "ny", "nz",
                          "rad_r", "rad_g", "rad_b", "irr_r", "irr_g", "irr_b", "links"}) {
    CAPTURE(col);
    CHECK((',' + header + ',').find(std::string(",") + col + ",") != std::string::npos);
  }
  CHECK(text.find("nan") == std::string::npos);
  std::string js = readAll(stats);
  for (const char *key : {"\"counts\"", "\"leaves\"", "\"links\"", "\"rays\"", "\"energy\"",
                          "\"peak_rss\"", "\"time_seconds\""})
    CHECK(js.find(key) != std::string::npos);
  nlohmann::json j = nlohmann::json::parse(js);
  const auto &t = j["time_seconds"], &m = j["memory_bytes"];
  CHECK(t["linking_enclosure_test"].get<double>() <= t["linking"].get<double>());
  CHECK(m["link_struct_bytes"].get<double>() == 36.0);
  // Per link, the whole solver's memory (elements included) exceeds one link's size
  CHECK(m["bytes_per_link"].get<double>() > m["link_struct_bytes"].get<double>());
  CHECK(m["bytes_per_link"].get<double>() ==
        doctest::Approx(m["solver"].get<double>() / j["counts"]["links"].get<double>()));
}

TEST_CASE("--quality medium inherits visibility; high with the same eps and samples does not") {
  // The Cornell box: enough shadowing for unoccluded links to be split and their children
  // confirmed by fewer rays (docs/algorithms.md)
  const std::string scene = hrad::test::sourceDir() + "/scenes/cornell-box/cornell_box.obj";
  auto rays = [&](const std::string &options) {
    std::string stats = (hrad::test::tempDir() / "quality_stats.json").string();
    Run r = runHrad("solve " + scene + " --quiet " + options + " --stats " + stats);
    REQUIRE(r.exitCode == 0);
    return nlohmann::json::parse(readAll(stats))["rays"].get<double>();
  };
  const double medium = rays("--quality medium");
  const double explicitHigh =
      rays("--quality high --eps 2e-4 --min-area 3e-5 --visibility-samples 4");
  CHECK(medium < 0.95 * explicitHigh);
}

TEST_CASE("--no-clusters links every pair of patches; stats and the CSV count cluster links") {
  // A closed room of 6 x 6 quads per face: distant groups of quads get cluster links
  hrad::test::ObjBuilder b;
  b.material("white", glm::dvec3(0.7));
  b.material("light", glm::dvec3(0.0), glm::dvec3(10.0));
  hrad::test::addClosedBox(b, "white", 1.0, 6);
  b.rect("light", glm::dvec3(0.4, 0.95, 0.4), glm::dvec3(0.2, 0, 0), glm::dvec3(0, 0, 0.2));
  const std::string scene = b.write("cli_room");
  struct Result {
    nlohmann::json stats;
    size_t csvLinksTotal = 0;
  };
  auto solve = [&](const std::string &options) {
    const std::string stats = (hrad::test::tempDir() / "cli_room_stats.json").string();
    const std::string csv = (hrad::test::tempDir() / "cli_room.csv").string();
    Run r = runHrad("solve " + scene + " --quiet --quality draft " + options + " --stats " + stats +
                    " --export-elements " + csv);
    REQUIRE(r.exitCode == 0);
    Result out;
    out.stats = nlohmann::json::parse(readAll(stats));
    // links_total, the last column, summed over the leaves
    std::istringstream in(readAll(csv));
    std::string line;
    std::getline(in, line);
    while (std::getline(in, line))
      out.csvLinksTotal += std::stoul(line.substr(line.rfind(',') + 1));
    return out;
  };
  const Result on = solve(""), off = solve("--no-clusters");
  CHECK(on.stats["options"]["clusters"] == true);
  CHECK(off.stats["options"]["clusters"] == false);
  const size_t clusterLinks = on.stats["counts"]["cluster_links"].get<size_t>();
  CHECK(clusterLinks > 0);
  CHECK(off.stats["counts"]["cluster_links"].get<size_t>() == 0);
  // Every cluster link's geometric visibility is drawn once at least
  CHECK(on.stats["cluster_visibility_draws"].get<size_t>() >= clusterLinks);
  CHECK(off.stats["cluster_visibility_draws"].get<size_t>() == 0);
  CHECK(on.stats["counts"]["links"].get<size_t>() < off.stats["counts"]["links"].get<size_t>());
  // Every leaf counts the cluster links of its patch: at least one per cluster link
  CHECK(on.csvLinksTotal >= clusterLinks);
}

TEST_CASE("solve warns, even when quiet, when the energy balance is far off") {
  // A closed room of reflectance 0.99 with a lamp a hair under the ceiling, an L-shaped
  // polygon there (contact splitting cuts only convex patches along the lamp's outline): the
  // gap between the lamp's black back and the ceiling loses light the draft mesh cannot
  // account for
  const std::string dir = (hrad::test::tempDir() / "cli").string();
  std::filesystem::create_directories(dir);
  hrad::test::writeFile("cli/bright.mtl",
                        "newmtl white\nKd 0.99 0.99 0.99\nnewmtl light\nKd 0 0 0\nKe 5 5 5\n");
  const std::string room =
      "mtllib bright.mtl\nusemtl white\n"
      "v 0 0 0\nv 5 0 0\nv 5 0 5\nv 0 0 5\nv 0 4 0\nv 5 4 0\nv 5 4 5\nv 0 4 5\n"
      "f 1 4 3 2\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n"
      "v 2.5 4 0\nv 2.5 4 2.5\nv 0 4 2.5\nf 5 9 10 11\nf 9 6 7 8 11 10\nusemtl light\n"
      "v 2 3.999 2\nv 3 3.999 2\nv 3 3.999 3\nv 2 3.999 3\nf 12 13 14 15\n";
  const std::string obj = hrad::test::writeFile("cli/bright.obj", room);
  Run r = runHrad("solve " + obj + " --quiet --quality draft");
  CHECK(r.exitCode == 0);
  CHECK(r.output.find("warning: the energy balance is off by") != std::string::npos);
  CHECK(r.output.find("up to 0.990") != std::string::npos);
  // with where the light is lost, as measured on the links
  CHECK(r.output.find("Measured: the links of closed surroundings deliver") != std::string::npos);
  CHECK(r.output.find("bright.obj:") != std::string::npos);
  // The bundled Cornell box balances: no warning
  Run cb = runHrad("solve " + std::string(HRAD_SOURCE_DIR) +
                   "/scenes/cornell-box/cornell_box.obj --quiet --quality draft");
  CHECK(cb.exitCode == 0);
  CHECK(cb.output.find("energy balance") == std::string::npos);
}

TEST_CASE("a solution absorbing more than is emitted is an error naming the duplicates") {
  // 200 copies of one floor quad facing the light: each receives the light, so the solve
  // absorbs it 35 times over. Refused (exit 2) with the count, an example and hrad check; no
  // output written
  hrad::test::writeFile("cli/s.mtl", kMtl);
  std::string floor =
      "mtllib s.mtl\nusemtl light\nv 0.25 1 0.25\nv 0.75 1 0.25\nv 0.75 1 0.75\n"
      "v 0.25 1 0.75\nf 1 2 3 4\nusemtl white\nv -1 0 -1\nv -1 0 1\nv 1 0 1\n"
      "v 1 0 -1\n";
  const std::string single = hrad::test::writeFile("cli/floor1.obj", floor + "f 5 6 7 8\n");
  for (int i = 0; i < 200; ++i) floor += "f 5 6 7 8\n";
  const std::string obj = hrad::test::writeFile("cli/floor200.obj", floor);
  const std::string dir = (hrad::test::tempDir() / "cli").string();
  const std::string stats = dir + "/floor200.json", saved = dir + "/floor200.hrad";
  std::filesystem::remove(stats);
  std::filesystem::remove(saved);
  for (const char *solver : {"gather", "shoot"}) {
    CAPTURE(solver);
    Run r = runHrad("solve " + obj + " --quiet --quality draft --solver " + solver + " --stats " +
                    stats + " --save " + saved);
    CHECK(r.exitCode == 2);
    CHECK_MESSAGE(r.output.find("more than is emitted") != std::string::npos, r.output);
    CHECK(r.output.find("199 faces repeat another face's vertices") != std::string::npos);
    CHECK(r.output.find("floor200.obj:14 repeats " + obj + ":13") != std::string::npos);
    CHECK(r.output.find("hrad check") != std::string::npos);
    CHECK(r.output.find("warning: the energy balance") == std::string::npos);  // said once
    CHECK_FALSE(exists(stats));
    CHECK_FALSE(exists(saved));
  }
  Run render = runHrad("render " + obj + " --quiet --quality draft -o " + dir + "/floor200.png");
  CHECK(render.exitCode == 2);
  CHECK_FALSE(exists(dir + "/floor200.png"));
  // One floor balances
  Run one = runHrad("solve " + single + " --quiet --quality draft --stats " + stats);
  CHECK(one.exitCode == 0);
  CHECK(one.output.empty());
  CHECK(exists(stats));
}

TEST_CASE("probe reads points and writes irradiance; bad point files name the line") {
  hrad::test::writeFile("cli/s.mtl", kMtl);
  std::string obj = hrad::test::writeFile("cli/s.obj", kScene);
  std::string pts = hrad::test::writeFile("cli/p.csv", "x,y,z,nx,ny,nz\n0.5,0,0.5,0,1,0\n");
  std::string out = (hrad::test::tempDir() / "cli/irr.csv").string();
  Run r = runHrad("probe " + obj + " --quiet --points " + pts + " -o " + out);
  REQUIRE(r.exitCode == 0);
  std::string text = readAll(out);
  CHECK(text.rfind("x,y,z,nx,ny,nz,irr_r,irr_g,irr_b,lux\n", 0) == 0);

  std::string bad =
      hrad::test::writeFile("cli/bad.csv", "x,y,z,nx,ny,nz\n0.5,0,0.5,0,1,0\n1,2,oops,0,1,0\n");
  std::string out2 = (hrad::test::tempDir() / "cli/irr2.csv").string();
  Run b = runHrad("probe " + obj + " --quiet --points " + bad + " -o " + out2);
  CHECK(b.exitCode == 2);
  CHECK(b.output.find("bad.csv:3") != std::string::npos);
  CHECK_FALSE(exists(out2));  // nothing half-written
}

TEST_CASE("malformed scenes exit 2 with file and line, and write nothing") {
  hrad::test::writeFile("cli/s.mtl", kMtl);
  std::string obj =
      hrad::test::writeFile("cli/broken.obj", "mtllib s.mtl\nusemtl white\nv 0 0 0\nv 1 x 0\n");
  std::string csv = (hrad::test::tempDir() / "cli/never.csv").string();
  Run r = runHrad("solve " + obj + " --quiet --export-elements " + csv);
  CHECK(r.exitCode == 2);
  CHECK(r.output.find("broken.obj:4") != std::string::npos);
  CHECK_FALSE(exists(csv));

  Run missing = runHrad("solve " + (hrad::test::tempDir() / "cli/nope.obj").string());
  CHECK(missing.exitCode == 2);
  CHECK(missing.output.find("nope.obj") != std::string::npos);

  Run option = runHrad("solve " + obj + " --no-such-option");
  CHECK(option.exitCode == 2);
}

TEST_CASE("check: McGuire's Cornell box has warnings (exit 1) named by line") {
  std::string path = hrad::test::sourceDir() +
                     "/../shared/scenes-wild/cornell-box-mcguire/CornellBox-Original.obj";
  if (!exists(path)) {
    MESSAGE("skipped: " << path << " is absent");
    return;
  }
  Run r = runHrad("check " + path);
  CHECK(r.exitCode == 1);
  CHECK(r.output.find("non-planar") != std::string::npos);
  CHECK(r.output.find("duplicate-face") != std::string::npos);
  CHECK(r.output.find("CornellBox-Original.obj:107") != std::string::npos);
  CHECK(r.output.find("CornellBox-Original.obj:155") != std::string::npos);
}

TEST_CASE("render writes a PNG and an EXR of the requested size") {
  hrad::test::writeFile("cli/s.mtl", kMtl);
  std::string obj = hrad::test::writeFile("cli/s.obj", kScene);
  std::string png = (hrad::test::tempDir() / "cli/r.png").string();
  std::string exr = (hrad::test::tempDir() / "cli/r.exr").string();
  Run r = runHrad("render " + obj + " --quiet --quality draft --width 24 --height 16 --spp 1 -o " +
                  png + " -o " + exr);
  REQUIRE(r.exitCode == 0);
  CHECK(exists(png));
  CHECK(exists(exr));
}
