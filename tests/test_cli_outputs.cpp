// The hrad command line against hostile input: overflowing emissions, non-finite options and
// pixels, outputs that are inputs or special files, Ctrl-C and SIGTERM.
#include <doctest/doctest.h>

#include "cli_util.h"

#include "core/csv.h"
#include "core/stats.h"
#include "image/exr.h"
#include "test_util.h"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <thread>

extern char **environ;

namespace {

namespace fs = std::filesystem;

using hrad::test::Run;
using hrad::test::runHrad;

std::string readAll(const std::string &path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

bool has(const Run &r, const std::string &text) {
  return r.output.find(text) != std::string::npos;
}

const std::string kScene =
    "mtllib s.mtl\nusemtl white\nv 0 0 0\nv 0 0 1\nv 1 0 1\nv 1 0 0\nf 1 2 3 4\n"
    "usemtl light\nv 0.25 1 0.25\nv 0.75 1 0.25\nv 0.75 1 0.75\nv 0.25 1 0.75\nf 5 6 7 8\n";

// A two-quad scene in its own folder: dir/s.obj with dir/s.mtl
std::string scene(const std::string &dir, const std::string &ke = "5 5 5",
                  const std::string &kd = "0.5 0.5 0.5") {
  hrad::test::writeFile(dir + "/s.mtl",
                        "newmtl light\nKd 0 0 0\nKe " + ke + "\nnewmtl white\nKd " + kd + "\n");
  return hrad::test::writeFile(dir + "/s.obj", kScene);
}

std::string tmp(const std::string &name) {
  return (hrad::test::tempDir() / name).string();
}

size_t temporaries(const fs::path &dir) {
  size_t n = 0;
  for (const auto &e : fs::directory_iterator(dir))
    n += e.path().filename().string().find(".tmp.") != std::string::npos;
  return n;
}

// RFC 4180 record splitting (quoted fields may hold commas, quotes and line breaks)
std::vector<std::vector<std::string>> parseCsv(const std::string &text) {
  std::vector<std::vector<std::string>> rows(1);
  std::string field;
  bool quoted = false, fieldStarted = false;
  for (size_t i = 0; i < text.size(); ++i) {
    char c = text[i];
    if (quoted) {
      if (c == '"' && i + 1 < text.size() && text[i + 1] == '"')
        field += '"', ++i;
      else if (c == '"')
        quoted = false;
      else
        field += c;
    } else if (c == '"' && !fieldStarted) {
      quoted = fieldStarted = true;
    } else if (c == ',') {
      rows.back().push_back(field), field.clear(), fieldStarted = false;
    } else if (c == '\n') {
      rows.back().push_back(field), field.clear(), fieldStarted = false;
      rows.emplace_back();
    } else {
      field += c, fieldStarted = true;
    }
  }
  if (rows.back().empty()) rows.pop_back();
  return rows;
}

// hrad in the background: its pid
pid_t spawnHrad(const std::vector<std::string> &args, const std::string &log) {
  std::vector<std::string> all{std::string(HRAD_BINARY_DIR) + "/hrad"};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char *> argv;
  for (std::string &a : all) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 2, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  pid_t pid = -1;
  REQUIRE(posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), environ) == 0);
  posix_spawn_file_actions_destroy(&actions);
  return pid;
}

// Waits up to `seconds` for pid; returns its status, or kills it and returns -1
int waitFor(pid_t pid, double seconds) {
  auto start = std::chrono::steady_clock::now();
  for (;;) {
    int status = 0;
    if (waitpid(pid, &status, WNOHANG) == pid) return status;
    if (std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() > seconds) {
      kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
      return -1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

// Waits until the log shows the task has started (after the solve)
void waitForLog(const std::string &log, const std::string &text, double seconds) {
  auto start = std::chrono::steady_clock::now();
  while (readAll(log).find(text) == std::string::npos &&
         std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() < seconds)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
}

}  // namespace

TEST_CASE("an emission whose power overflows is an error for solve, check and relight") {
  const std::string obj = scene("cli-ovf", "1e308 1e308 1e308");
  Run solve = runHrad("solve " + obj + " -q --export-elements " + tmp("cli-ovf/e.csv"));
  CHECK(solve.exitCode == 2);
  CHECK(has(solve, "s.mtl:1: material 'light'"));
  CHECK(has(solve, "not a finite number of watts"));
  CHECK_FALSE(fs::exists(tmp("cli-ovf/e.csv")));
  Run check = runHrad("check " + obj);
  CHECK(check.exitCode == 2);
  CHECK(has(check, "not a finite number of watts"));

  // Each finite on its own, the sum of two emitters overflows
  hrad::test::writeFile("cli-ovf2/s.mtl",
                        "newmtl light\nKd 0 0 0\nKe 5e307 5e307 5e307\nnewmtl white\nKd 0.5 0.5 "
                        "0.5\nKe 5e307 5e307 5e307\n");
  Run sum = runHrad("solve " + hrad::test::writeFile("cli-ovf2/s.obj", kScene) + " -q");
  CHECK(sum.exitCode == 2);
  CHECK(has(sum, "not a finite number of watts"));

  // JSON: the error names the scene file and the material's line
  scene("cli-ovf3");
  const std::string json =
      hrad::test::writeFile("cli-ovf3/scene.json",
                            "{\n  \"hrad_scene\": 1,\n  \"geometry\": [{\"file\": \"s.obj\"}],\n  "
                            "\"materials\": {\n    \"light\": "
                            "{\"emission\": 1e308}\n  }\n}\n");
  Run js = runHrad("solve " + json + " -q");
  CHECK(js.exitCode == 2);
  CHECK(has(js, "scene.json:5"));
  CHECK(has(js, "not a finite number of watts"));
  Run big =
      runHrad("solve " +
              hrad::test::writeFile("cli-ovf3/big.json",
                                    "{\"hrad_scene\": 1, \"geometry\": [{\"file\": \"s.obj\"}], "
                                    "\"materials\": {\"light\": {\"emission\": "
                                    "1e999}}}\n") +
              " -q");
  CHECK(big.exitCode == 2);
  CHECK(has(big, "big.json:1"));

  // relight: the flag is named
  const std::string good = scene("cli-ovf4");
  const std::string sol = tmp("cli-ovf4/s.hrad");
  REQUIRE(runHrad("solve " + good + " -q --quality draft --save " + sol).exitCode == 0);
  const std::string csv = tmp("cli-ovf4/relit.csv");
  for (const char *spec : {"light=1e308", "light=1e308,0,0", "white=1e308,1,1"}) {
    CAPTURE(spec);
    Run r = runHrad("relight " + sol + " -q --emission " + spec + " --export-elements " + csv);
    CHECK(r.exitCode == 2);
    CHECK(has(r, std::string("--emission '") + spec));
    CHECK(has(r, "not a finite number of watts"));
    CHECK_FALSE(fs::exists(csv));
  }
  // Each finite, together beyond double range
  Run sum2 = runHrad("relight " + sol + " -q --emission light=5e307,5e307,5e307 --emission " +
                     "white=5e307,5e307,5e307 --export-elements " + csv);
  CHECK(sum2.exitCode == 2);
  CHECK(has(sum2, "total power is not a finite number of watts"));
  CHECK_FALSE(fs::exists(csv));
}

TEST_CASE("compare counts NaN and inf pixels, reports them and fails") {
  fs::create_directories(tmp("cli-cmp"));
  hrad::Image a(4, 4), b(4, 4);
  for (float &v : a.rgb) v = 1.0f;
  for (float &v : b.rgb) v = 1.0f;
  const std::string pa = tmp("cli-cmp/a.exr"), pb = tmp("cli-cmp/b.exr");
  hrad::writeEXR(pa, a, false);
  hrad::writeEXR(pb, b, false);
  Run same = runHrad("compare " + pa + " " + pb);
  CHECK(same.exitCode == 0);
  CHECK(has(same, "0.000%"));

  b.rgb[0] = std::numeric_limits<float>::quiet_NaN();
  b.rgb[7] = std::numeric_limits<float>::infinity();
  hrad::writeEXR(pb, b, false);
  Run bad = runHrad("compare " + pa + " " + pb + " --error-image " + tmp("cli-cmp/err.png"));
  CHECK(bad.exitCode == 1);
  CHECK(has(bad, "2 of 16 pixels are not finite"));
  CHECK(has(bad, "the comparison fails"));
  // The finite pixels agree: the figures are of them, not NaN
  CHECK_FALSE(has(bad, "nan"));
  CHECK(fs::exists(tmp("cli-cmp/err.png")));
  Run swapped = runHrad("compare " + pb + " " + pa);
  CHECK(swapped.exitCode == 1);
  // An output that is one of the images is refused
  Run over = runHrad("compare " + pa + " " + pb + " --error-image " + pa);
  CHECK(over.exitCode == 2);
  CHECK(has(over, "--error-image"));
}

TEST_CASE("bake refuses a texel size whose charts cannot fit, before casting to int") {
  const std::string obj = scene("cli-texel");
  const std::string out = tmp("cli-texel/maps");
  for (const char *opt : {"--texel-size 1e-12", "--texels-per-unit 1e12", "--texel-size 1e-300"}) {
    CAPTURE(opt);
    Run r = runHrad("bake " + obj + " -q -o " + out + " " + opt);
    CHECK(r.exitCode == 2);
    CHECK(has(r, "texels plus 2 padding, more than a 2048-texel page"));
    CHECK_FALSE(fs::exists(out));
  }
  for (const char *opt : {"--texel-size inf", "--texel-size nan", "--texels-per-unit 1e999"}) {
    CAPTURE(opt);
    Run r = runHrad("bake " + obj + " -q -o " + out + " " + opt);
    CHECK(r.exitCode == 2);
    CHECK(has(r, "finite"));
  }
}

TEST_CASE("element CSV: names with commas and quotes keep every row to the header's columns") {
  hrad::test::writeFile("cli-csv/s.mtl",
                        "newmtl light\nKd 0 0 0\nKe 5 5 5\nnewmtl a,b\nKd 0.5 0.5 "
                        "0.5\n");
  std::string body = kScene;
  body.replace(body.find("usemtl white"), 12, "o wall,left \"x\"\nusemtl a,b");
  const std::string obj = hrad::test::writeFile("cli-csv/s.obj", body);
  const std::string csv = tmp("cli-csv/e.csv");
  REQUIRE(runHrad("solve " + obj + " -q --quality draft --export-elements " + csv).exitCode == 0);
  auto rows = parseCsv(readAll(csv));
  REQUIRE(rows.size() > 2);
  bool sawWall = false;
  for (const auto &row : rows) {
    CHECK(row.size() == rows.front().size());
    sawWall |= row.size() > 2 && row[1] == "wall,left \"x\"" && row[2] == "a,b";
  }
  CHECK(sawWall);
}

TEST_CASE("numbers on the command line must be finite; settings that cannot fit are refused") {
  const std::string obj = scene("cli-opt");
  for (const char *opt : {"--tolerance 0", "--tolerance -1", "--tolerance nan", "--tolerance inf",
                          "--eps inf", "--eps nan", "--eps 0", "--eps 1e999", "--min-area nan",
                          "--min-area -1", "--fov nan", "--exposure inf"}) {
    CAPTURE(opt);
    Run r = runHrad("render " + obj + " -q --quality draft -o " + tmp("cli-opt/x.png") + " " + opt);
    CHECK(r.exitCode == 2);
    CHECK(r.output.find(std::string(opt).substr(0, std::string(opt).find(' '))) !=
          std::string::npos);
  }
  CHECK_FALSE(fs::exists(tmp("cli-opt/x.png")));
  // Below the estimates' precision with a link bound beyond memory; a min-area too small
  auto started = std::chrono::steady_clock::now();
  Run eps = runHrad("solve " + obj + " -q --eps 1e-300");
  CHECK(eps.exitCode == 2);
  CHECK(has(eps, "--eps 1e-300"));
  CHECK(has(eps, "use --eps 1e-10 or larger"));
  Run area = runHrad("solve " + obj + " -q --min-area 1e-15");
  CHECK(area.exitCode == 2);
  CHECK(has(area, "--min-area 1e-15 allows up to"));
  CHECK(has(area, "use --min-area"));
  CHECK(std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count() < 20.0);
  // The same from a scene file names the setting, not a flag
  const std::string json =
      hrad::test::writeFile("cli-opt/scene.json",
                            "{\"hrad_scene\": 1, \"geometry\": [{\"file\": \"s.obj\"}], "
                            "\"solver\": {\"min_area\": 1e-15}}\n");
  Run js = runHrad("solve " + json + " -q");
  CHECK(js.exitCode == 2);
  CHECK(has(js, "the min-area setting 1e-15"));
}

TEST_CASE("an image size that cannot fit in memory is refused before the solve") {
  // 32768 x 32768 (the largest --width and --height) keeps three RGB float images: 36 GiB
  const double need = 32768.0 * 32768.0 * 36.0;
  if (double(hrad::physicalMemoryBytes()) >= need) return;  // this machine could render it
  const std::string obj = scene("cli-big");
  const std::string big = " -q --quality draft --width 32768 --height 32768 ";
  Run render = runHrad("render " + obj + big + "-o " + tmp("cli-big/x.png"));
  CHECK(render.exitCode == 2);
  CHECK(has(render, "--width 32768 --height 32768 needs at least 36 GiB"));
  CHECK_FALSE(has(render, "solved:"));
  CHECK_FALSE(fs::exists(tmp("cli-big/x.png")));
}

TEST_CASE("help texts state the code's defaults") {
  Run r = runHrad("solve --help");
  CHECK(has(r, "(default: the preset's, high: 8)"));
  CHECK(has(r, "(default: the preset's, high: 5e-05)"));
  CHECK(has(r, "(default 0.0001)"));
  CHECK_FALSE(has(r, "default 4)"));
  Run render = runHrad("render --help");
  CHECK(has(render, "(default 8 for gather, 4 for flat, 4 for smooth)"));
}

TEST_CASE("solve and render mention the loader's warnings in one line") {
  const std::string obj = scene("cli-warn", "5 5 5", "1.5 0.5 0.5");
  Run solve = runHrad("solve " + obj + " --quality draft");
  CHECK(solve.exitCode == 0);
  CHECK(has(solve, "1 warning while loading"));
  CHECK(has(solve, "`hrad check " + obj + "` lists them"));
  Run render = runHrad("render " + obj + " --quality draft --width 16 --height 16 -o " +
                       tmp("cli-warn/x.png"));
  CHECK(render.exitCode == 0);
  CHECK(has(render, "1 warning while loading"));
  // A clean scene says nothing of warnings
  Run clean = runHrad("solve " + scene("cli-warn2") + " --quality draft");
  CHECK(clean.exitCode == 0);
  CHECK_FALSE(has(clean, "warning"));
}

TEST_CASE("PNG outputs on a full disk fail instead of leaving an empty file") {
  const std::string obj = scene("cli-full");
  const fs::path link = tmp("cli-full/full.png");
  fs::create_symlink("/dev/full", link);
  const std::string small = " -q --quality draft --width 16 --height 16 ";
  Run render = runHrad("render " + obj + small + "-o " + link.string());
  CHECK(render.exitCode == 2);
  CHECK(has(render, "No space left on device"));
  Run mesh = runHrad("mesh " + obj + small + "--image " + link.string());
  CHECK(mesh.exitCode == 2);
  CHECK(has(mesh, "No space left on device"));
  Run bake =
      runHrad("bake " + obj + small + "-o " + tmp("cli-full/maps") + " --view " + link.string());
  CHECK(bake.exitCode == 2);
  CHECK(has(bake, "No space left on device"));
  fs::create_directories(tmp("cli-full"));
  hrad::Image img(4, 4);
  hrad::writeEXR(tmp("cli-full/a.exr"), img, false);
  Run compare = runHrad("compare " + tmp("cli-full/a.exr") + " " + tmp("cli-full/a.exr") +
                        " --error-image " + link.string());
  CHECK(compare.exitCode == 2);
  CHECK(has(compare, "No space left on device"));
  Run stats = runHrad("solve " + obj + " -q --quality draft --stats /dev/full");
  CHECK(stats.exitCode == 2);
  CHECK(fs::is_symlink(link));
}

TEST_CASE("an output that is an input is refused, by file identity, before any work") {
  const std::string dir = tmp("cli-same");
  const std::string obj = scene("cli-same");
  const std::string mtl = dir + "/s.mtl";
  const std::string json = hrad::test::writeFile(
      "cli-same/scene.json", "{\"hrad_scene\": 1, \"geometry\": [{\"file\": \"s.obj\"}]}\n");
  const std::string points =
      hrad::test::writeFile("cli-same/p.csv", "x,y,z,nx,ny,nz\n0.5,0,0.5,0,1,0\n");
  fs::create_hard_link(obj, dir + "/hard.obj");
  fs::create_symlink("s.mtl", dir + "/soft.mtl");
  const std::string objText = readAll(obj), mtlText = readAll(mtl), jsonText = readAll(json);
  struct Case {
    std::string args, flag;
  };
  const std::string draft = " -q --quality draft ";
  std::vector<Case> cases{
      {"solve " + obj + draft + "--export-elements " + obj, "--export-elements"},
      {"solve " + obj + draft + "--stats " + mtl, "--stats"},
      {"solve " + obj + draft + "--stats " + dir + "/soft.mtl", "--stats"},
      {"solve " + obj + draft + "--stats " + dir + "/hard.obj", "--stats"},
      {"solve " + json + draft + "--save " + json, "--save"},
      {"solve " + json + draft + "--export-elements " + obj, "--export-elements"},
      {"check " + obj + " --json " + obj, "--json"},
      {"mesh " + json + draft + "--export " + dir + "/../cli-same/scene.json", "--export"},
      {"render " + obj + draft + "--width 8 --height 8 -o x.png --stats " + mtl, "--stats"},
      {"probe " + obj + draft + "--points " + points + " -o " + points, "--output"},
      {"probe " + obj + draft + "--points " + points + " -o " + mtl, "--output"}};
  for (const Case &c : cases) {
    CAPTURE(c.args);
    Run r = runHrad(c.args);
    CHECK(r.exitCode == 2);
    CHECK(has(r, c.flag));
    CHECK(has(r, "is an input of this run"));
    CHECK_FALSE(has(r, "solved:"));  // refused before the solve
  }
  CHECK(readAll(obj) == objText);
  CHECK(readAll(mtl) == mtlText);
  CHECK(readAll(json) == jsonText);
  // relight: the saved solution itself
  const std::string sol = dir + "/s.hrad";
  REQUIRE(runHrad("solve " + obj + draft + "--save " + sol).exitCode == 0);
  const std::string solText = readAll(sol);
  Run relight = runHrad("relight " + sol + " -q --emission light=2 --export-elements " + sol);
  CHECK(relight.exitCode == 2);
  CHECK(has(relight, "--export-elements"));
  CHECK(readAll(sol) == solText);
  Run render = runHrad("render " + sol + " -q --width 8 --height 8 -o x.png --stats " + sol);
  CHECK(render.exitCode == 2);
  CHECK(readAll(sol) == solText);
}

TEST_CASE("two outputs of one run naming the same file are refused") {
  const std::string obj = scene("cli-twice");
  const std::string out = tmp("cli-twice/out.json");
  Run r = runHrad("solve " + obj + " -q --quality draft --stats " + out + " --export-elements " +
                  tmp("cli-twice/./out.json"));
  CHECK(r.exitCode == 2);
  CHECK(has(r, "name the same file"));
  CHECK_FALSE(fs::exists(out));
  Run png = runHrad("render " + obj + " -q --quality draft --width 8 --height 8 -o " +
                    tmp("cli-twice/a.png") + " -o " + tmp("cli-twice/a.png"));
  CHECK(png.exitCode == 2);
  CHECK(has(png, "name the same file"));
  // Devices take any number of writes
  CHECK(runHrad("solve " + obj + " -q --quality draft --stats /dev/null --export-elements " +
                "/dev/null")
            .exitCode == 0);
}

TEST_CASE("special files given as outputs: devices and FIFOs are written, links followed") {
  const std::string obj = scene("cli-special");
  Run null = runHrad("solve " + obj + " -q --quality draft --stats /dev/null");
  CHECK(null.exitCode == 0);
  struct stat st;
  REQUIRE(stat("/dev/null", &st) == 0);
  CHECK(S_ISCHR(st.st_mode));

  const std::string fifo = tmp("cli-special/stats.fifo");
  REQUIRE(mkfifo(fifo.c_str(), 0600) == 0);
  std::string received;
  std::thread reader([&] { received = readAll(fifo); });
  Run f = runHrad("solve " + obj + " -q --quality draft --stats " + fifo);
  reader.join();
  CHECK(f.exitCode == 0);
  CHECK(received.find("\"counts\"") != std::string::npos);
  CHECK(fs::is_fifo(fifo));

  const std::string target = tmp("cli-special/real.json"), link = tmp("cli-special/link.json");
  hrad::test::writeFile("cli-special/real.json", "old");
  fs::create_symlink("real.json", link);
  CHECK(runHrad("solve " + obj + " -q --quality draft --stats " + link).exitCode == 0);
  CHECK(fs::is_symlink(link));
  CHECK(readAll(target).find("\"counts\"") != std::string::npos);
  CHECK(temporaries(tmp("cli-special")) == 0);
}

TEST_CASE("a bake directory is replaced as a whole; other directories are refused") {
  const std::string obj = scene("cli-bakedir");
  const std::string out = tmp("cli-bakedir/maps");
  const std::string draft = " -q --quality draft ";
  REQUIRE(runHrad("bake " + obj + draft + "-o " + out + " --texel-size 0.05").exitCode == 0);
  CHECK(readAll(out + "/manifest.json").find("\"texel_size\": 0.05") != std::string::npos);
  REQUIRE(runHrad("bake " + obj + draft + "-o " + out + " --texel-size 0.1").exitCode == 0);
  CHECK(readAll(out + "/manifest.json").find("\"texel_size\": 0.1") != std::string::npos);
  CHECK(temporaries(tmp("cli-bakedir")) == 0);
  const std::string before = readAll(out + "/manifest.json");
  // The directory holding the scene is no bake directory: refused before the solve
  Run here = runHrad("bake " + obj + draft + "-o " + tmp("cli-bakedir"));
  CHECK(here.exitCode == 2);
  CHECK(has(here, "which hrad bake does not write"));
  CHECK_FALSE(has(here, "solved:"));
  CHECK(fs::exists(obj));
  CHECK(readAll(out + "/manifest.json") == before);
  // A view inside the directory would replace a page, or be lost by the next bake
  Run view = runHrad("bake " + obj + draft + "-o " + out + " --view " + out + "/page_0.png");
  CHECK(view.exitCode == 2);
  CHECK(has(view, "inside the output directory"));
  CHECK(readAll(out + "/manifest.json") == before);
}

TEST_CASE("Ctrl-C stops a gather render and a gather bake within a second, writing nothing") {
  const std::string obj = scene("cli-int");
  const std::string dir = tmp("cli-int");
  struct Case {
    std::vector<std::string> args;
    std::string started, output;
  };
  std::vector<Case> cases{{{"render", obj, "--quality", "draft", "--width", "256", "--height",
                            "256", "--spp", "4096", "-o", dir + "/x.exr"},
                           "solved:",
                           dir + "/x.exr"},
                          {{"bake", obj, "--quality", "draft", "--mode", "gather", "--texel-size",
                            "0.01", "--direct-samples", "65536", "-o", dir + "/maps"},
                           "solved:",
                           dir + "/maps"}};
  for (const Case &c : cases) {
    CAPTURE(c.args[0]);
    const std::string log = dir + "/" + c.args[0] + ".log";
    pid_t pid = spawnHrad(c.args, log);
    waitForLog(log, c.started, 60.0);
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    auto sent = std::chrono::steady_clock::now();
    kill(pid, SIGINT);
    int status = waitFor(pid, 10.0);
    double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - sent).count();
    REQUIRE(status != -1);
    CHECK(WIFEXITED(status));
    CHECK(WEXITSTATUS(status) == 130);
    CHECK(seconds < 2.0);
    CHECK(readAll(log).find("interrupted: nothing written") != std::string::npos);
    CHECK_FALSE(fs::exists(c.output));
    CHECK(temporaries(dir) == 0);

    // Twice: the process ends at once, by the signal
    pid = spawnHrad(c.args, log);
    waitForLog(log, c.started, 60.0);
    kill(pid, SIGINT);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    kill(pid, SIGINT);
    status = waitFor(pid, 5.0);
    REQUIRE(status != -1);
    CHECK(((WIFSIGNALED(status) && WTERMSIG(status) == SIGINT) ||
           (WIFEXITED(status) && WEXITSTATUS(status) == 130)));
    CHECK_FALSE(fs::exists(c.output));
    CHECK(temporaries(dir) == 0);
  }
}

TEST_CASE("Ctrl-C during a solve's linking stops it within a second, writing nothing") {
  // A closed room of 24 x 24 quads per face: seconds of linking (cluster links)
  const std::string dir = tmp("cli-link");
  fs::create_directories(dir);
  hrad::test::ObjBuilder b;
  b.material("white", glm::dvec3(0.7));
  b.material("light", glm::dvec3(0.0), glm::dvec3(10.0));
  b.rect("light", glm::dvec3(0.4, 0.95, 0.4), glm::dvec3(0.2, 0, 0), glm::dvec3(0, 0, 0.2));
  hrad::test::addClosedBox(b, "white", 1.0, 24);
  const std::string obj = b.write("cli_link_room");
  const std::string log = dir + "/solve.log", stats = dir + "/stats.json",
                    saved = dir + "/sol.hrad";
  pid_t pid = spawnHrad({"solve", obj, "--stats", stats, "--save", saved}, log);
  // Loading takes a small fraction of a second; linking then goes on for seconds
  std::this_thread::sleep_for(std::chrono::milliseconds(600));
  auto sent = std::chrono::steady_clock::now();
  kill(pid, SIGINT);
  int status = waitFor(pid, 10.0);
  double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - sent).count();
  REQUIRE(status != -1);
  CHECK(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 130);
  CHECK(seconds < 2.0);
  const std::string text = readAll(log);
  CHECK_MESSAGE(text.find("nothing written") != std::string::npos, text);
  CHECK_MESSAGE(text.find("solved:") == std::string::npos, text);
  CHECK_FALSE(fs::exists(stats));
  CHECK_FALSE(fs::exists(saved));
  CHECK(temporaries(dir) == 0);
}

TEST_CASE("SIGTERM ends a run at once and leaves no temporary file") {
  const std::string obj = scene("cli-term");
  const std::string dir = tmp("cli-term");
  const std::string log = dir + "/render.log";
  pid_t pid = spawnHrad({"render", obj, "--quality", "draft", "--width", "256", "--height", "256",
                         "--spp", "4096", "-o", dir + "/x.exr"},
                        log);
  waitForLog(log, "solved:", 60.0);
  kill(pid, SIGTERM);
  int status = waitFor(pid, 5.0);
  REQUIRE(status != -1);
  CHECK(WIFSIGNALED(status));
  CHECK(WTERMSIG(status) == SIGTERM);
  CHECK_FALSE(fs::exists(dir + "/x.exr"));
  CHECK(temporaries(dir) == 0);
}
