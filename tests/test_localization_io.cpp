// Localization file (io/localization_file.hpp): exact round trip with and without the inverse
// covariance, the 6x6 layout, every bad input with file:line, atomic writes. Localization error
// (eval/localization_error.hpp): signs of the errors in the live frame, the statistics and the
// correlation on hand-computed values.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/se2.hpp"
#include "drtr/eval/localization_error.hpp"
#include "drtr/io/localization_file.hpp"
#include "expect_error.hpp"
#include "test_data.hpp"

namespace drtr {
namespace {

namespace fs = std::filesystem;
using test::ScratchDir;
using test::expect_error;

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

void write_text(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  ASSERT_TRUE(out.good()) << path;
}

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

// A symmetric positive definite information matrix with entries of every magnitude.
Eigen::Matrix3d random_information(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0), exponent(-3.0, 6.0);
  Eigen::Matrix3d A;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) A(r, c) = u(rng) * std::pow(10.0, exponent(rng));
  return A * A.transpose() + 1e-3 * Eigen::Matrix3d::Identity();
}

std::vector<LocalizationRecord> random_records(int n, bool with_information, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> angle(-kPi, kPi), position(-50.0, 50.0),
      exponent(-30.0, 3.0), tiny(0.0, 1e-12);
  std::vector<LocalizationRecord> records;
  std::int64_t t = 1630597331060160;
  for (int k = 0; k < n; ++k) {
    t += 1 + static_cast<std::int64_t>(rng() % 500000);
    LocalizationRecord r;
    r.live_us = t;
    r.ref_us = 1630590000000000 + static_cast<std::int64_t>(rng() % 4000000000);
    const double x = k % 3 == 0 ? position(rng) : std::pow(10.0, exponent(rng));
    // Angles near +-pi every fourth record.
    const double theta = k % 4 == 1 ? kPi - tiny(rng) : k % 4 == 2 ? -kPi + tiny(rng) : angle(rng);
    r.T_ref_live = SE2d::from_xytheta(x, -position(rng) / 3.0, theta);
    if (with_information) r.information = random_information(rng);
    records.push_back(r);
  }
  records[0].T_ref_live = SE2d::from_xytheta(0.0, 0.0, kPi);
  records[1].live_us = records[0].live_us + 1;
  records[1].ref_us = -1;  // any integer
  return records;
}

void expect_same_records(const std::vector<LocalizationRecord>& a,
                         const std::vector<LocalizationRecord>& b) {
  ASSERT_EQ(a.size(), b.size());
  int mismatches = 0;
  for (std::size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].live_us, b[k].live_us) << k;
    EXPECT_EQ(a[k].ref_us, b[k].ref_us) << k;
    for (int i = 0; i < 2; ++i) {
      mismatches += !same_bits(a[k].T_ref_live.unit_complex()[i], b[k].T_ref_live.unit_complex()[i]);
      mismatches += !same_bits(a[k].T_ref_live.translation()[i], b[k].T_ref_live.translation()[i]);
    }
    ASSERT_EQ(a[k].information.has_value(), b[k].information.has_value()) << k;
    if (a[k].information)
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c)
          mismatches += !same_bits((*a[k].information)(r, c), (*b[k].information)(r, c));
  }
  EXPECT_EQ(mismatches, 0);
}

// ---------------------------------------------------------------------------------------------
// Localization file.

TEST(LocalizationFile, RoundTripIsBitExactWithAndWithoutInformation) {
  ScratchDir dir("loc_roundtrip");
  for (bool with_information : {false, true}) {
    SCOPED_TRACE(with_information ? "with information" : "without information");
    const std::vector<LocalizationRecord> records = random_records(300, with_information, 20261214);
    const std::string path = dir.file(with_information ? "loc_cov.txt" : "loc.txt");
    write_localization_file(path, records);
    const std::vector<LocalizationRecord> back = read_localization_file(path);
    expect_same_records(records, back);
    // The text is a fixed point: writing what was read gives the same bytes.
    EXPECT_EQ(format_localization(back, path), format_localization(records, path));
    // 14 or 50 values on every line.
    std::ifstream in(path);
    std::string line;
    int lines = 0;
    while (std::getline(in, line)) {
      std::size_t values = 0;
      for (std::size_t i = 0; i < line.size(); ++i)
        values += line[i] != ' ' && (i == 0 || line[i - 1] == ' ');
      EXPECT_EQ(values, with_information ? 50u : 14u) << line;
      ++lines;
    }
    EXPECT_EQ(lines, 300);
  }
}

TEST(LocalizationFile, TextLayoutAndSixBySixPlacement) {
  LocalizationRecord r;
  r.live_us = 1630597331310779;
  r.ref_us = 1630597001060160;
  r.T_ref_live =
      SE2d::from_unit_complex(SE2d::UnitComplex(0.0, 1.0), SE2d::Point(2.5, -0.125));
  EXPECT_EQ(format_localization({r}),
            "1630597331310779 1630597001060160 0 -1 0 2.5 1 0 0 -0.125 0 0 1 0\n");

  Eigen::Matrix3d information;
  information << 11, 12, 13,  //
      12, 22, 23,             //
      13, 23, 33;
  r.information = information;
  const Eigen::Matrix<double, 6, 6> m6 = lift_information_to_6x6(information);
  Eigen::Matrix<double, 6, 6> expected;
  expected << 11, 12, 0, 0, 0, 13,  //
      12, 22, 0, 0, 0, 23,          //
      0, 0, 0, 0, 0, 0,             //
      0, 0, 0, 0, 0, 0,             //
      0, 0, 0, 0, 0, 0,             //
      13, 23, 0, 0, 0, 33;
  EXPECT_EQ(m6, expected);
  EXPECT_EQ(format_localization({r}),
            "1630597331310779 1630597001060160 0 -1 0 2.5 1 0 0 -0.125 0 0 1 0"
            " 11 12 0 0 0 13"
            " 12 22 0 0 0 23"
            " 0 0 0 0 0 0"
            " 0 0 0 0 0 0"
            " 0 0 0 0 0 0"
            " 13 23 0 0 0 33\n");
  // And the reader takes the 3x3 back from rows/columns 0, 1, 5.
  const std::vector<LocalizationRecord> back = parse_localization(format_localization({r}), "t");
  ASSERT_EQ(back.size(), 1u);
  ASSERT_TRUE(back[0].information.has_value());
  EXPECT_EQ(*back[0].information, information);
  EXPECT_EQ(back[0].ref_us, r.ref_us);
}

// The 36 values of a 6x6 matrix, row-major, each preceded by a space.
std::string six_by_six_text(const Eigen::Matrix<double, 6, 6>& m) {
  std::string out;
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 6; ++c) {
      char buffer[32];
      std::snprintf(buffer, sizeof buffer, " %.17g", m(r, c));
      out += buffer;
    }
  return out;
}

TEST(LocalizationFile, ReaderAcceptsTabsCrLfTrailingBlankLinesAndSmallOffBlockEntries) {
  ScratchDir dir("loc_lenient");
  const std::string path = dir.file("loc.txt");
  // Entry (2, 2) of 1e-10 against a largest entry of 1: within 1e-9 relative, dropped.
  Eigen::Matrix<double, 6, 6> first = lift_information_to_6x6(Eigen::Matrix3d::Identity());
  first(2, 2) = 1e-10;
  Eigen::Matrix3d second_information = Eigen::Matrix3d::Identity();
  second_information(2, 2) = 0.5;
  write_text(path, "1000\t7 1 0 0 0 0 1 0 0 0 0 1 0" + six_by_six_text(first) + "\r\n" +
                       "2000 7  0 -1 0 +2.5 1 0 0 -1e-3 0 0 1 0\t" +
                       six_by_six_text(lift_information_to_6x6(second_information)) +
                       "\n\n  \n");
  const std::vector<LocalizationRecord> records = read_localization_file(path);
  ASSERT_EQ(records.size(), 2u);
  EXPECT_EQ(records[1].live_us, 2000);
  EXPECT_EQ(records[1].ref_us, 7);
  EXPECT_EQ(records[1].T_ref_live.x(), 2.5);
  EXPECT_EQ(records[1].T_ref_live.y(), -1e-3);
  EXPECT_NEAR(records[1].T_ref_live.angle(), kPi / 2.0, 1e-15);
  EXPECT_EQ(*records[0].information, Eigen::Matrix3d::Identity());
  EXPECT_EQ(*records[1].information, second_information);
  // Ten times that is refused.
  first(2, 2) = 1e-8;
  write_text(path, "1000 7 1 0 0 0 0 1 0 0 0 0 1 0" + six_by_six_text(first) + "\n");
  expect_error([&] { read_localization_file(path); }, ErrorCode::kInconsistent,
               {path + ":1: ", "entry (2, 2)"});
}

// The valid line 1 of the bad-line cases, 14 and 50 values.
const std::string kPose = " 1 0 0 0 0 1 0 0 0 0 1 0";
const std::string kInfo =
    " 4 1 0 0 0 2  1 5 0 0 0 3  0 0 0 0 0 0  0 0 0 0 0 0  0 0 0 0 0 0  2 3 0 0 0 6";
std::string info_with(int index, const std::string& value) {  // kInfo with value `index` replaced
  std::vector<std::string> v;
  std::size_t i = 0;
  const std::string s = kInfo;
  while (i < s.size()) {
    const std::size_t start = s.find_first_not_of(' ', i);
    if (start == std::string::npos) break;
    const std::size_t end = std::min(s.find(' ', start), s.size());
    v.push_back(s.substr(start, end - start));
    i = end;
  }
  v.at(index) = value;
  std::string out;
  for (const std::string& x : v) out += " " + x;
  return out;
}

TEST(LocalizationFile, BadLinesNameFileAndLine) {
  ScratchDir dir("loc_bad");
  const std::string path = dir.file("loc.txt");
  struct Case {
    std::string line1, line2;
    ErrorCode code;
    std::string part;
  };
  const std::string good14 = "1000 5" + kPose + "\n";
  const std::string good50 = "1000 5" + kPose + kInfo + "\n";
  const double c = std::cos(0.1), s = std::sin(0.1);
  const auto num = [](double v) {
    char buffer[32];
    std::snprintf(buffer, sizeof buffer, "%.17g", v);
    return std::string(buffer);
  };
  // Rotation about x by 0.1 rad: a rotation, but not about z.
  const std::string about_x =
      " 1 0 0 0 0 " + num(c) + " " + num(-s) + " 0 0 " + num(s) + " " + num(c) + " 0";
  const std::vector<Case> cases = {
      {good14, "2000 5 1 0 0 0 0 1 0 0 0 0 1\n", ErrorCode::kTruncated, "13 values, expected 14"},
      {good14, "2000 5" + kPose + " 7\n", ErrorCode::kFormat, "15 values, expected 14"},
      {good50, "2000 5" + kPose + kInfo + " 7\n", ErrorCode::kFormat, "51 values"},
      {good50, "2000 5" + kPose + " 1 2 3\n", ErrorCode::kFormat, "17 values"},
      {good14, "2000 5" + kPose + kInfo + "\n", ErrorCode::kInconsistent,
       "50 values but line 1 has 14"},
      {good50, "2000 5" + kPose + "\n", ErrorCode::kInconsistent, "14 values but line 1 has 50"},
      {good14, "1000 5" + kPose + "\n", ErrorCode::kInconsistent, "not after"},
      {good14, "999 5" + kPose + "\n", ErrorCode::kInconsistent, "(line 1)"},
      {good14, "2000 5 1 0 0 nan 0 1 0 0 0 0 1 0\n", ErrorCode::kNumerical, "'nan' is not finite"},
      {good14, "2000 5 1 0 0 0 0 1 0 -inf 0 0 1 0\n", ErrorCode::kNumerical,
       "'-inf' is not finite"},
      {good14, "2000 5 1 0 0 1e999 0 1 0 0 0 0 1 0\n", ErrorCode::kNumerical,
       "'1e999' is not finite"},
      {good50, "2000 5" + kPose + info_with(35, "NaN") + "\n", ErrorCode::kNumerical,
       "value 50 'NaN' is not finite"},
      {good14, "2000 5 1 0 0 zero 0 1 0 0 0 0 1 0\n", ErrorCode::kFormat,
       "value 6 'zero' is not a number"},
      {good50, "2000 5" + kPose + info_with(7, "1.5.2") + "\n", ErrorCode::kFormat,
       "'1.5.2' is not a number"},
      {good14, "2000.5 5" + kPose + "\n", ErrorCode::kFormat, "live time '2000.5' is not an integer"},
      {good14, "2000 x5" + kPose + "\n", ErrorCode::kFormat, "reference time 'x5' is not an integer"},
      {good14, "2000 5" + about_x + "\n", ErrorCode::kInconsistent, "not about z"},
      {good14, "2000 5 1 0 0 0 0 1 0 0 0 0 1 0.5\n", ErrorCode::kInconsistent, "z translation"},
      {good14, "2000 5 1.01 0 0 0 0 1 0 0 0 0 1 0\n", ErrorCode::kNumerical, "not a rotation"},
      {good14, "2000 5 1 0 0 0 0 1 0 0 0 0 -1 0\n", ErrorCode::kNumerical, "det = -1"},
      // (2, 2): the z information; (0, 3): x-rx; (4, 5): ry-rz.
      {good50, "2000 5" + kPose + info_with(14, "0.001") + "\n", ErrorCode::kInconsistent,
       "entry (2, 2) (value 29) is 0.001000, not 0"},
      {good50, "2000 5" + kPose + info_with(3, "-1e-8") + "\n", ErrorCode::kInconsistent,
       "entry (0, 3)"},
      {good50, "2000 5" + kPose + info_with(29, "2") + "\n", ErrorCode::kInconsistent,
       "entry (4, 5)"},
      {good50, "2000 5" + kPose + info_with(1, "1.0001") + "\n", ErrorCode::kInconsistent,
       "not symmetric"},
      {good50, "2000 5" + kPose + info_with(30, "2.5") + "\n", ErrorCode::kInconsistent,
       "not symmetric"},
      {good14, "\n2000 5" + kPose + "\n", ErrorCode::kFormat, "blank line"},
  };
  for (const Case& k : cases) {
    write_text(path, k.line1 + k.line2);
    SCOPED_TRACE(k.line2);
    expect_error([&] { read_localization_file(path); }, k.code, {path + ":2: ", k.part});
  }
  // A bad first line names line 1; a leading blank line is refused.
  write_text(path, "1000 5 1 0 0 0 0 1 0 0 0 0 1\n");
  expect_error([&] { read_localization_file(path); }, ErrorCode::kTruncated,
               {path + ":1: ", "13 values"});
  write_text(path, "\n" + good14);
  expect_error([&] { read_localization_file(path); }, ErrorCode::kFormat,
               {path + ":1: ", "blank line"});
  // The lines of the cases are valid on their own: only line 2 was at fault.
  write_text(path, good50 + "2000 5" + kPose + kInfo + "\n");
  EXPECT_EQ(read_localization_file(path).size(), 2u);
}

TEST(LocalizationFile, EmptyAndMissingFiles) {
  ScratchDir dir("loc_empty");
  const std::string empty = dir.file("empty.txt");
  write_text(empty, "");
  expect_error([&] { read_localization_file(empty); }, ErrorCode::kMissing, {empty, "empty"});
  write_text(empty, "\n \t\n");
  expect_error([&] { read_localization_file(empty); }, ErrorCode::kMissing, {empty, "empty"});
  const std::string missing = dir.file("missing.txt");
  expect_error([&] { read_localization_file(missing); }, ErrorCode::kMissing,
               {missing, "does not exist"});
  expect_error([&] { read_localization_file(dir.path().string()); }, ErrorCode::kMissing,
               {"not a file"});
}

TEST(LocalizationFile, WriterFailuresLeaveNoFile) {
  ScratchDir dir("loc_writer");
  std::vector<LocalizationRecord> records(2);
  records[0].live_us = 1000;
  records[1].live_us = 2000;
  records[1].T_ref_live = SE2d::from_xytheta(1.0, 0.0, 0.1);
  const std::string no_folder = dir.file("no/such/folder/loc.txt");
  expect_error([&] { write_localization_file(no_folder, records); }, ErrorCode::kIo, {no_folder});
  EXPECT_FALSE(fs::exists(no_folder));
  // The target is a folder: the rename fails and the temporary is removed.
  const std::string folder = dir.file("loc_dir");
  fs::create_directories(folder);
  expect_error([&] { write_localization_file(folder, records); }, ErrorCode::kIo, {folder});

  // Bad input is refused before anything is written.
  const std::string path = dir.file("loc.txt");
  expect_error([&] { write_localization_file(path, {}); }, ErrorCode::kInvalidArgument,
               {path, "no records"});
  {
    auto bad = records;
    bad[1].live_us = 1000;
    expect_error([&] { write_localization_file(path, bad); }, ErrorCode::kInconsistent,
                 {path, "record 1", "strictly increase"});
  }
  {
    auto bad = records;
    bad[1].T_ref_live = SE2d::from_xytheta(NAN, 0.0, 0.0);
    expect_error([&] { write_localization_file(path, bad); }, ErrorCode::kNumerical,
                 {path, "record 1", "pose is not finite"});
  }
  {
    auto bad = records;  // sizes: information on one record only, either way round
    bad[1].information = Eigen::Matrix3d::Identity();
    expect_error([&] { write_localization_file(path, bad); }, ErrorCode::kInconsistent,
                 {path, "record 1", "has an information matrix but record 0 has none"});
    bad[1].information.reset();
    bad[0].information = Eigen::Matrix3d::Identity();
    expect_error([&] { write_localization_file(path, bad); }, ErrorCode::kInconsistent,
                 {path, "record 1", "has no information matrix"});
  }
  {
    auto bad = records;
    bad[0].information = Eigen::Matrix3d::Identity();
    bad[1].information = Eigen::Matrix3d::Identity();
    (*bad[1].information)(2, 2) = std::numeric_limits<double>::infinity();
    expect_error([&] { write_localization_file(path, bad); }, ErrorCode::kNumerical,
                 {path, "record 1", "information matrix is not finite"});
    (*bad[1].information)(2, 2) = NAN;
    expect_error([&] { write_localization_file(path, bad); }, ErrorCode::kNumerical,
                 {path, "record 1", "not finite"});
    (*bad[1].information)(2, 2) = 1.0;
    (*bad[1].information)(0, 2) = 0.5;  // (2, 0) stays 0
    expect_error([&] { write_localization_file(path, bad); }, ErrorCode::kInconsistent,
                 {path, "record 1", "not symmetric"});
    // Asymmetry at rounding level (an inverse computed by LU) is written, and read back as is.
    (*bad[1].information)(0, 2) = 1e-13;
    write_localization_file(path, bad);
    expect_same_records(read_localization_file(path), bad);
    fs::remove(path);
  }
  std::size_t entries = 0;
  for (const auto& e : fs::directory_iterator(dir.path())) {
    ++entries;
    EXPECT_EQ(e.path().filename(), "loc_dir") << "left behind: " << e.path();
  }
  EXPECT_EQ(entries, 1u);
}

// ---------------------------------------------------------------------------------------------
// Localization error.

TEST(LocalizationError, OffsetInTheLiveFrameHasTheExpectedSigns) {
  // Truth identity; the estimate 0.1 m ahead, 0.02 m to the right, turned 0.5 deg.
  const LocalizationError ahead =
      localization_error(SE2d::from_xytheta(0.1, 0.02, 0.5 * kDeg), SE2d());
  EXPECT_NEAR(ahead.longitudinal_m, 0.1, 1e-15);
  EXPECT_NEAR(ahead.lateral_m, 0.02, 1e-15);
  EXPECT_NEAR(ahead.yaw_deg, 0.5, 1e-12);
  const LocalizationError behind =
      localization_error(SE2d::from_xytheta(-0.1, 0.0, -0.5 * kDeg), SE2d());
  EXPECT_NEAR(behind.longitudinal_m, -0.1, 1e-15);
  EXPECT_NEAR(behind.lateral_m, 0.0, 1e-15);
  EXPECT_NEAR(behind.yaw_deg, -0.5, 1e-12);

  // The truth: live 10 m east of the reference, heading +90 deg (the live radar's x is the
  // reference's y). An estimate 0.1 m further along the live x (the reference's +y) is a
  // longitudinal error; one 0.1 m along the reference's +x is lateral to the left (-y of live).
  const SE2d truth = SE2d::from_xytheta(10.0, 0.0, 90.0 * kDeg);
  const LocalizationError along =
      localization_error(SE2d::from_xytheta(10.0, 0.1, 90.0 * kDeg), truth);
  EXPECT_NEAR(along.longitudinal_m, 0.1, 1e-14);
  EXPECT_NEAR(along.lateral_m, 0.0, 1e-14);
  EXPECT_NEAR(along.yaw_deg, 0.0, 1e-12);
  const LocalizationError across =
      localization_error(SE2d::from_xytheta(10.1, 0.0, 91.0 * kDeg), truth);
  EXPECT_NEAR(across.longitudinal_m, 0.0, 1e-14);
  EXPECT_NEAR(across.lateral_m, -0.1, 1e-14);
  EXPECT_NEAR(across.yaw_deg, 1.0, 1e-12);

  // The error of an exact estimate is zero; a yaw error wraps to (-180, 180].
  EXPECT_NEAR(localization_error(truth, truth).longitudinal_m, 0.0, 1e-15);
  const LocalizationError wrapped = localization_error(
      SE2d::from_xytheta(0.0, 0.0, 179.0 * kDeg), SE2d::from_xytheta(0.0, 0.0, -179.0 * kDeg));
  EXPECT_NEAR(wrapped.yaw_deg, -2.0, 1e-10);

  expect_error([&] { localization_error(SE2d::from_xytheta(NAN, 0.0, 0.0), SE2d()); },
               ErrorCode::kNumerical, {"localization_error", "not finite"});
}

TEST(LocalizationError, GroundTruthFromWorldPoses) {
  // Reference at (5, 5) facing +y (90 deg); live at (5, 7) facing +y: 2 m ahead of the reference.
  const SE2d T_world_ref = SE2d::from_xytheta(5.0, 5.0, 90.0 * kDeg);
  const SE2d T_world_live = SE2d::from_xytheta(5.0, 7.0, 90.0 * kDeg);
  const SE2d T_ref_live = ground_truth_T_ref_live(T_world_ref, T_world_live);
  EXPECT_NEAR(T_ref_live.x(), 2.0, 1e-14);
  EXPECT_NEAR(T_ref_live.y(), 0.0, 1e-14);
  EXPECT_NEAR(T_ref_live.angle(), 0.0, 1e-15);
  // The error of the estimate composed from the same world poses is zero.
  const LocalizationError e =
      localization_error(T_world_ref.inverse() * T_world_live, T_ref_live);
  EXPECT_NEAR(e.longitudinal_m, 0.0, 1e-14);
  EXPECT_NEAR(e.lateral_m, 0.0, 1e-14);
  EXPECT_NEAR(e.yaw_deg, 0.0, 1e-12);
  expect_error([&] { ground_truth_T_ref_live(SE2d::from_xytheta(0.0, INFINITY, 0.0), SE2d()); },
               ErrorCode::kNumerical, {"not finite"});
}

TEST(LocalizationError, StatisticsOnAHandComputedList) {
  // longitudinal 0.03, -0.04, 0.00, 0.05: squares 9, 16, 0, 25 (1e-4) -> RMS sqrt(12.5e-4),
  //   max 0.05, mean 0.01;
  // lateral 0.01, 0.01, -0.02, 0.00: squares 1, 1, 4, 0 (1e-4) -> RMS sqrt(1.5e-4), max 0.02,
  //   mean 0;
  // yaw 0.1, -0.3, 0.2, 0.0 deg: squares 1, 9, 4, 0 (1e-2) -> RMS sqrt(3.5e-2), max 0.3.
  const std::vector<LocalizationError> errors = {
      {0.03, 0.01, 0.1}, {-0.04, 0.01, -0.3}, {0.00, -0.02, 0.2}, {0.05, 0.00, 0.0}};
  const LocalizationErrorStats s = localization_error_stats(errors);
  EXPECT_EQ(s.frames, 4);
  EXPECT_NEAR(s.rms_longitudinal_m, std::sqrt(12.5e-4), 1e-15);
  EXPECT_NEAR(s.rms_lateral_m, std::sqrt(1.5e-4), 1e-15);
  EXPECT_NEAR(s.rms_yaw_deg, std::sqrt(3.5e-2), 1e-15);
  EXPECT_DOUBLE_EQ(s.max_longitudinal_m, 0.05);
  EXPECT_DOUBLE_EQ(s.max_lateral_m, 0.02);
  EXPECT_DOUBLE_EQ(s.max_yaw_deg, 0.3);
  EXPECT_NEAR(s.mean_longitudinal_m, 0.01, 1e-16);
  EXPECT_NEAR(s.mean_lateral_m, 0.0, 1e-17);

  const LocalizationErrorStats one = localization_error_stats({{-0.2, 0.1, -1.0}});
  EXPECT_EQ(one.frames, 1);
  EXPECT_DOUBLE_EQ(one.rms_longitudinal_m, 0.2);
  EXPECT_DOUBLE_EQ(one.max_yaw_deg, 1.0);
  EXPECT_DOUBLE_EQ(one.mean_longitudinal_m, -0.2);

  expect_error([&] { localization_error_stats({}); }, ErrorCode::kInvalidArgument, {"no frames"});
  expect_error([&] { localization_error_stats({{0.0, 0.0, 0.0}, {0.0, NAN, 0.0}}); },
               ErrorCode::kNumerical, {"frame 1", "not finite"});
}

TEST(LocalizationError, CorrelationOnHandComputedValues) {
  const std::vector<double> a = {1.0, 2.0, 3.0, 4.0, 5.0};
  EXPECT_NEAR(correlation(a, {2.0, 4.0, 6.0, 8.0, 10.0}), 1.0, 1e-15);
  EXPECT_NEAR(correlation(a, {0.5, 0.0, -0.5, -1.0, -1.5}), -1.0, 1e-15);
  // Symmetric around the centre: the covariance is 0 exactly.
  EXPECT_NEAR(correlation(a, {4.0, 1.0, 0.0, 1.0, 4.0}), 0.0, 1e-15);
  // a against {1, 3, 2, 5, 4}: centred {-2..2} and {-2, 0, -1, 2, 1}: sum 4+0+0+2+2 = 8,
  // sums of squares 10 and 10 -> r = 0.8.
  EXPECT_NEAR(correlation(a, {1.0, 3.0, 2.0, 5.0, 4.0}), 0.8, 1e-15);
  // Large offsets (times in us, positions in m) do not lose the answer.
  std::vector<double> big, big_b;
  for (double v : a) big.push_back(1.6e15 + v);
  for (double v : {1.0, 3.0, 2.0, 5.0, 4.0}) big_b.push_back(-5e6 + 1e-3 * v);
  EXPECT_NEAR(correlation(big, big_b), 0.8, 1e-6);
  // Independent noise: near 0 (|r| < 4 / sqrt(n) with overwhelming probability).
  std::mt19937_64 rng(7);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::vector<double> x(4000), y(4000);
  for (std::size_t k = 0; k < x.size(); ++k) {
    x[k] = noise(rng);
    y[k] = noise(rng);
  }
  EXPECT_LT(std::abs(correlation(x, y)), 4.0 / std::sqrt(4000.0));

  expect_error([&] { correlation(a, {1.0, 2.0}); }, ErrorCode::kInvalidArgument,
               {"5 values against 2"});
  expect_error([&] { correlation({1.0, 2.0}, {2.0, 1.0}); }, ErrorCode::kInvalidArgument,
               {"2 pairs", "at least 3"});
  expect_error([&] { correlation(a, {0.1, 0.1, 0.1, 0.1, 0.1}); }, ErrorCode::kInvalidArgument,
               {"second sequence is constant"});
  expect_error([&] { correlation({3.0, 3.0, 3.0}, {1.0, 2.0, 3.0}); },
               ErrorCode::kInvalidArgument, {"first sequence is constant"});
  expect_error([&] { correlation(a, {1.0, 2.0, NAN, 4.0, 5.0}); }, ErrorCode::kNumerical,
               {"pair 2", "not finite"});
  expect_error([&] { correlation({1e300, -1e300, 1e300}, {1.0, 2.0, 3.0}); },
               ErrorCode::kNumerical, {"overflow"});
}

}  // namespace
}  // namespace drtr
