// The drtr program as a user meets it: JSON output on real data, --help, and exit code 1 with a
// message naming the file and the problem on bad input.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <fstream>

#include "drtr/io/polar_png.hpp"
#include "run_program.hpp"

namespace drtr {
namespace {

using test::quote;
using test::run_drtr;

TEST(CliInfo, PrintsTheRealFramesMetadataAsJson) {
  DRTR_REQUIRE_FILE(test::real_ras6_frame());
  const auto r = run_drtr("info " + quote(test::real_ras6_frame()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["sensor"], "RAS6");
  EXPECT_EQ(j["azimuths"], 400);
  EXPECT_EQ(j["bins"], 6848);
  EXPECT_DOUBLE_EQ(j["range_resolution_m"].get<double>(), 0.04381);
  EXPECT_EQ(j["first_timestamp_us"].get<std::int64_t>(), 1733239501859565LL);
  EXPECT_EQ(j["last_timestamp_us"].get<std::int64_t>(), 1733239502108668LL);
  EXPECT_EQ(j["chirp_pattern"]["alternating"], true);
  EXPECT_EQ(j["chirp_pattern"]["first_row"], "down");
  EXPECT_EQ(j["intensity"]["max"].get<double>(), 160.0);
  EXPECT_EQ(j["intensity"]["min"].get<double>(), 0.0);
  EXPECT_GT(j["intensity"]["mean"].get<double>(), 10.0);
}

TEST(CliInfo, SensorOptionIsCheckedAgainstTheFile) {
  DRTR_REQUIRE_FILE(test::real_ras6_frame());
  const auto ok = run_drtr("info --sensor ras6 " + quote(test::real_ras6_frame()));
  EXPECT_EQ(ok.exit_code, 0) << ok.err;
  const auto wrong = run_drtr("info --sensor CIR204-H " + quote(test::real_ras6_frame()));
  EXPECT_EQ(wrong.exit_code, 1);
  EXPECT_NE(wrong.err.find("test_frame.png"), std::string::npos) << wrong.err;
  EXPECT_NE(wrong.err.find("CIR204-H scan has 3360 bins"), std::string::npos) << wrong.err;
  const auto unknown = run_drtr("info --sensor ras9 " + quote(test::real_ras6_frame()));
  EXPECT_EQ(unknown.exit_code, 1);
  EXPECT_NE(unknown.err.find("unknown sensor 'ras9'"), std::string::npos) << unknown.err;
}

TEST(CliInfo, BadFilesExitWithOneAndNameTheProblem) {
  DRTR_REQUIRE_FILE(test::real_ras6_frame());
  test::ScratchDir dir("cli_info");
  const auto bytes = read_file_bytes(test::real_ras6_frame());
  const std::string truncated = dir.file("truncated.png");
  write_file_atomically(truncated, bytes.data(), bytes.size() / 3);
  const std::string text = dir.file("notes.png");
  write_file_atomically(text, std::string("this is not a png\n"));

  struct Case {
    std::string file, expect;
  } cases[] = {{truncated, "truncated"},
               {text, "not a PNG file"},
               {dir.file("absent.png"), "cannot open"}};
  for (const auto& c : cases) {
    const auto r = run_drtr("info " + quote(c.file));
    EXPECT_EQ(r.exit_code, 1) << c.file;
    EXPECT_NE(r.err.find(c.file), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(c.expect), std::string::npos) << r.err;
    EXPECT_TRUE(r.out.empty()) << r.out;
  }
}

TEST(Cli, HelpAndUsageErrors) {
  for (const char* cmd : {"--help", "info --help", "convert --help"}) {
    const auto r = run_drtr(cmd);
    EXPECT_EQ(r.exit_code, 0) << cmd << r.err;
    EXPECT_NE(r.out.find("Usage"), std::string::npos) << cmd << r.out;
  }
  EXPECT_EQ(run_drtr("").exit_code, 2);
  EXPECT_EQ(run_drtr("info").exit_code, 2);
  EXPECT_EQ(run_drtr("frobnicate").exit_code, 2);
}

}  // namespace
}  // namespace drtr
