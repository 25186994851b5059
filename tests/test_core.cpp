// Core types other than SE2: sensor traits, scan image, bilinear and polar sampling, Cartesian grid.
#include <gtest/gtest.h>

#include <random>

#include "drtr/core/bilinear.hpp"
#include "drtr/core/cartesian_grid.hpp"
#include "drtr/core/scan_image.hpp"
#include "drtr/core/sensor_traits.hpp"

namespace drtr {
namespace {

// The table of ALGORITHMS.md section 1 and the offsets of section 0, restated independently.
TEST(SensorTraits, MatchTheSpecificationTable) {
  const SensorParameters ras6 = sensor_by_name("RAS6");
  EXPECT_DOUBLE_EQ(ras6.range_resolution, 0.04381);
  EXPECT_EQ(ras6.bins, 6848);
  EXPECT_EQ(ras6.encoder_size, 5600);
  EXPECT_EQ(ras6.azimuths, 400);
  EXPECT_DOUBLE_EQ(ras6.rotation_hz, 4.0);
  EXPECT_TRUE(ras6.alternating_chirp);
  EXPECT_DOUBLE_EQ(ras6.range_offset, -0.31);
  EXPECT_EQ(ras6.azimuth_flag, AzimuthFlag::kChirp);
  EXPECT_STREQ(ras6.configuration, "Boreas-RT");

  const SensorParameters ras3 = sensor_by_name("ras3");
  EXPECT_DOUBLE_EQ(ras3.range_resolution, 0.040308);
  EXPECT_EQ(ras3.encoder_size, 16000);
  EXPECT_EQ(ras3.azimuths, 400);
  EXPECT_FALSE(ras3.alternating_chirp);
  EXPECT_DOUBLE_EQ(ras3.range_offset, -0.32);
  EXPECT_NEAR(ras3.range_of_bin(ras3.bins - 1), 69.0, 0.5);  // high-res mode reaches about 69 m

  const SensorParameters cir = sensor_by_name("cir204h");
  EXPECT_DOUBLE_EQ(cir.range_resolution, 0.0596);
  EXPECT_EQ(cir.bins, 3360);
  EXPECT_EQ(cir.encoder_size, 5600);
  EXPECT_FALSE(cir.alternating_chirp);
  EXPECT_EQ(cir.azimuth_flag, AzimuthFlag::kValid);

  // One model, two configurations (section 1): Oxford 3768 x 0.0432 m (the Oxford SDK's
  // resolution), RADIATE 576 x 0.173611 m (the RADIATE SDK's range_res), without metadata.
  const SensorParameters cts = sensor_by_name("CTS350-X");
  EXPECT_STREQ(cts.configuration, "Oxford");
  EXPECT_DOUBLE_EQ(cts.range_resolution, 0.0432);
  EXPECT_EQ(cts.bins, 3768);
  EXPECT_EQ(cts.encoder_size, 5600);
  EXPECT_EQ(cts.azimuth_flag, AzimuthFlag::kValid);
  EXPECT_TRUE(cts.azimuth_metadata);
  const SensorParameters radiate = sensor_by_name("CTS350-X/RADIATE");
  EXPECT_STREQ(radiate.name, "CTS350-X");
  EXPECT_STREQ(radiate.configuration, "RADIATE");
  EXPECT_DOUBLE_EQ(radiate.range_resolution, 0.173611);
  EXPECT_EQ(radiate.bins, 576);
  EXPECT_EQ(radiate.azimuths, 400);
  EXPECT_FALSE(radiate.azimuth_metadata);
  const SensorParameters mulran = sensor_by_name("mulran");
  EXPECT_STREQ(mulran.name, "CIR204-H");
  EXPECT_DOUBLE_EQ(mulran.range_resolution, 0.0595238);
  EXPECT_EQ(mulran.bins, 3360);
  EXPECT_FALSE(mulran.azimuth_metadata);
  EXPECT_TRUE(cir.azimuth_metadata);

  // beta = kappa (f_t + df/2) / (df f_m): about 0.0505 s for the Boreas-RT kappa 0.944.
  EXPECT_NEAR(DopplerConstants::beta(ras6.doppler_kappa), 0.0505, 0.0001);
  EXPECT_DOUBLE_EQ(DopplerConstants::beta(0.80) / DopplerConstants::beta(0.944), 0.80 / 0.944);
}

TEST(SensorTraits, LookupByNameAndBins) {
  EXPECT_STREQ(sensor_by_name("cts350x").name, "CTS350-X");
  EXPECT_STREQ(sensor_by_name("Cir204-H").name, "CIR204-H");
  EXPECT_STREQ(sensor_by_bins(6848).name, "RAS6");
  EXPECT_STREQ(sensor_by_bins(3360).name, "CIR204-H");
  EXPECT_STREQ(sensor_by_bins(3360).configuration, "Boreas-legacy");  // the model's default first
  EXPECT_STREQ(sensor_by_bins(576).configuration, "RADIATE");
  EXPECT_STREQ(sensor_by_name("radiate").configuration, "RADIATE");
  EXPECT_STREQ(sensor_by_name("cir204h/MulRan").configuration, "MulRan");
  EXPECT_STREQ(sensor_by_name("warthog").name, "RAS3");
  EXPECT_TRUE(same_configuration(sensor_by_name("oxford"), sensor_parameters<CTS350X>()));
  EXPECT_FALSE(same_configuration(sensor_by_name("radiate"), sensor_parameters<CTS350X>()));
  try {
    sensor_by_name("ras7");
    FAIL() << "unknown name accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kInvalidArgument);
    EXPECT_NE(std::string(e.what()).find("ras7"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("RAS6"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("CTS350-X/RADIATE"), std::string::npos);
  }
  EXPECT_THROW(sensor_by_bins(1234), Error);
}

TEST(SensorTraits, OverridesReplaceOnlyWhatIsSetAndAreChecked) {
  SensorOverrides o;
  EXPECT_TRUE(o.empty());
  o.set("range_resolution=0.0438");
  o.set("rotation_hz=4.25");
  o.set("bins=3000");
  EXPECT_FALSE(o.empty());
  const SensorParameters s = o.apply(sensor_parameters<CTS350X>());
  EXPECT_DOUBLE_EQ(s.range_resolution, 0.0438);
  EXPECT_DOUBLE_EQ(s.rotation_hz, 4.25);
  EXPECT_EQ(s.bins, 3000);
  EXPECT_EQ(s.encoder_size, 5600);          // untouched
  EXPECT_STREQ(s.configuration, "Oxford");  // an override keeps the label
  EXPECT_EQ(o.describe(), "range_resolution=0.0438, bins=3000, rotation_hz=4.25");
  for (const char* bad : {"range_resolution", "range_resolution=abc", "bins=1.5", "colour=red", "=3"})
    EXPECT_THROW(SensorOverrides().set(bad), Error) << bad;
  SensorOverrides negative;
  negative.set("range_resolution=-1");
  EXPECT_THROW(negative.apply(sensor_parameters<CTS350X>()), Error);
  SensorOverrides inverted;
  inverted.set("min_range=50");
  inverted.set("max_range=40");
  EXPECT_THROW(inverted.apply(sensor_parameters<CTS350X>()), Error);
}

TEST(SensorTraits, RangeOfBinAndInverse) {
  const SensorParameters s = sensor_parameters<RAS6>();
  EXPECT_DOUBLE_EQ(s.range_of_bin(0), 0.5 * 0.04381 - 0.31);
  EXPECT_DOUBLE_EQ(s.range_of_bin(100), 100.5 * 0.04381 - 0.31);
  EXPECT_NEAR(s.bin_of_range(s.range_of_bin(1234.25)), 1234.25, 1e-9);
}

ScanImagef make_scan(int azimuths = 400, int bins = 64) {
  auto scan = ScanImagef::zeros(sensor_parameters<RAS6>(), azimuths, bins);
  for (int n = 0; n < azimuths; ++n) scan.time_us[n] = 1000000 + 625 * n;
  return scan;
}

TEST(ScanImage, ZerosHasUniformEncoderAndValidates) {
  ScanImagef scan = make_scan();
  EXPECT_EQ(scan.azimuths(), 400);
  EXPECT_EQ(scan.bins(), 64);
  EXPECT_EQ(scan.encoder[1], 14);
  EXPECT_EQ(scan.encoder[399], 5586);
  EXPECT_NEAR(scan.angle[100], M_PI / 2, 1e-6);
  EXPECT_NO_THROW(scan.validate());
  EXPECT_EQ(scan.name_time(ScanNaming::kMidScan), 1000000 + 625 * 199);
  EXPECT_EQ(scan.name_time(ScanNaming::kFirstAzimuth), 1000000);
  EXPECT_EQ(scan.naming, ScanNaming::kFirstAzimuth);  // the default of a scan nobody named
  EXPECT_EQ(scan.name_time(), 1000000);
  scan.naming = ScanNaming::kMidScan;
  EXPECT_EQ(scan.name_time(), 1000000 + 625 * 199);
  EXPECT_EQ(scan.cast<double>().naming, ScanNaming::kMidScan);
}

TEST(ScanImage, ValidateNamesTheProblem) {
  auto expect_error = [](const ScanImagef& scan, ErrorCode code, const char* text) {
    try {
      scan.validate("f.png");
      ADD_FAILURE() << "accepted: " << text;
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), code);
      EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("f.png"), std::string::npos) << e.what();
    }
  };
  ScanImagef a = make_scan();
  a.time_us[10] = a.time_us[9];
  expect_error(a, ErrorCode::kInconsistent, "not increasing at row 10");
  ScanImagef b = make_scan();
  b.encoder[3] = 5600;
  expect_error(b, ErrorCode::kInconsistent, "encoder count 5600");
  ScanImagef c = make_scan();
  c.encoder[100] = 0;
  c.encoder[200] = 0;
  expect_error(c, ErrorCode::kInconsistent, "backwards 2 times");
  ScanImagef d = make_scan();
  d.intensity(5, 5) = std::numeric_limits<float>::quiet_NaN();
  expect_error(d, ErrorCode::kNumerical, "NaN");
  for (const float bad : {std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity()}) {
    ScanImagef inf = make_scan();
    inf.intensity(inf.azimuths() - 1, inf.bins() - 1) = bad;  // the last bin of the last row
    expect_error(inf, ErrorCode::kNumerical, "Inf");
  }
  ScanImagef e = make_scan();
  e.valid.pop_back();
  expect_error(e, ErrorCode::kInconsistent, "one entry per image row");
}

TEST(Bilinear, ReproducesPixelsAndLinearFunctionsExactly) {
  ImageX<double> img(5, 7);
  for (int r = 0; r < 5; ++r)
    for (int c = 0; c < 7; ++c) img(r, c) = 2.0 * r - 3.0 * c + 1.0;
  for (double r : {0.0, 0.3, 2.0, 3.99, 4.0})
    for (double c : {0.0, 1.5, 5.25, 6.0}) {
      const auto s = sample_bilinear(img, r, c);
      ASSERT_TRUE(s.inside) << r << "," << c;
      EXPECT_NEAR(s.value, 2.0 * r - 3.0 * c + 1.0, 1e-12);
      EXPECT_NEAR(s.d_row, 2.0, 1e-12);
      EXPECT_NEAR(s.d_col, -3.0, 1e-12);
    }
  EXPECT_FALSE(sample_bilinear(img, -0.01, 1.0).inside);
  EXPECT_FALSE(sample_bilinear(img, 4.01, 1.0).inside);
  EXPECT_FALSE(sample_bilinear(img, 1.0, 6.01).inside);
  EXPECT_FALSE(sample_bilinear(img, std::nan(""), 1.0).inside);
  EXPECT_DOUBLE_EQ(sample_bilinear(img, 1.0, 2.0).weight_sq_sum, 1.0);
  EXPECT_DOUBLE_EQ(sample_bilinear(img, 1.5, 2.5).weight_sq_sum, 0.25);
}

TEST(Bilinear, GradientMatchesFiniteDifferencesAndWrapsRows) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  ImageX<double> img(6, 6);
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 6; ++c) img(r, c) = u(rng);
  const double h = 1e-6;
  for (int k = 0; k < 50; ++k) {
    // Stay away from cell borders where the interpolant's derivative jumps.
    const double r = std::floor(u(rng) * 5) + 0.1 + 0.8 * u(rng);
    const double c = std::floor(u(rng) * 5) + 0.1 + 0.8 * u(rng);
    const auto s = sample_bilinear(img, r, c);
    const double dr = (sample_bilinear(img, r + h, c).value - sample_bilinear(img, r - h, c).value) / (2 * h);
    const double dc = (sample_bilinear(img, r, c + h).value - sample_bilinear(img, r, c - h).value) / (2 * h);
    EXPECT_NEAR(s.d_row, dr, 1e-7);
    EXPECT_NEAR(s.d_col, dc, 1e-7);
  }
  // Between the last and the first row when wrapping; the same row modulo the row count.
  const auto mid = sample_bilinear(img, 5.5, 2.0, RowWrap::kWrap);
  ASSERT_TRUE(mid.inside);
  EXPECT_NEAR(mid.value, 0.5 * (img(5, 2) + img(0, 2)), 1e-12);
  EXPECT_NEAR(mid.d_row, img(0, 2) - img(5, 2), 1e-12);
  EXPECT_NEAR(sample_bilinear(img, -0.5, 2.0, RowWrap::kWrap).value, mid.value, 1e-12);
  EXPECT_NEAR(sample_bilinear(img, 13.25, 3.0, RowWrap::kWrap).value,
              sample_bilinear(img, 1.25, 3.0).value, 1e-12);
}

TEST(PolarSample, FindsATargetAtItsAzimuthAndRange) {
  ScanImagef scan = make_scan(400, 200);
  scan.intensity(100, 50) = 80.0f;
  const AzimuthIndex<float> index(scan);
  const float alpha = scan.angle[100];
  const float r = scan.range_of_bin(50);
  const auto s = sample_polar(scan, index, alpha, r);
  ASSERT_TRUE(s.inside);
  EXPECT_NEAR(s.value, 80.0f, 1e-3f);
  // Half a bin and half an azimuth away: a quarter of the peak.
  const float half_az = float(M_PI) / 400.0f;
  const auto q = sample_polar(scan, index, alpha + half_az, r + 0.5f * float(scan.sensor.range_resolution));
  EXPECT_NEAR(q.value, 20.0f, 0.05f);
  // Gradient in metric units against finite differences (double for precision).
  const ScanImaged sd = scan.cast<double>();
  const AzimuthIndex<double> id(sd);
  const double a0 = sd.angle[100] + 0.3 * 2 * M_PI / 400, r0 = sd.range_of_bin(50.4);
  const auto g = sample_polar(sd, id, a0, r0);
  const double h = 1e-7;
  EXPECT_NEAR(g.d_alpha, (sample_polar(sd, id, a0 + h, r0).value - sample_polar(sd, id, a0 - h, r0).value) / (2 * h), 1e-3);
  EXPECT_NEAR(g.d_range, (sample_polar(sd, id, a0, r0 + h).value - sample_polar(sd, id, a0, r0 - h).value) / (2 * h), 1e-3);
}

TEST(PolarSample, WrapsAcrossTwoPiAndRefusesLostAzimuths) {
  ScanImagef scan = make_scan(400, 32);
  scan.intensity(399, 10) = 100.0f;
  scan.intensity(0, 10) = 0.0f;
  const AzimuthIndex<float> index(scan);
  const float between = 0.5f * (scan.angle[399] + float(2 * M_PI));
  const auto s = sample_polar(scan, index, between, scan.range_of_bin(10));
  ASSERT_TRUE(s.inside);
  EXPECT_NEAR(s.value, 50.0f, 0.01f);
  EXPECT_NEAR(sample_polar(scan, index, between - float(2 * M_PI), scan.range_of_bin(10)).value, 50.0f, 0.01f);

  // Drop azimuths 200-204: their angles are no longer covered.
  ScanImagef lost = make_scan(400, 32);
  auto erase = [](auto& v) { v.erase(v.begin() + 200, v.begin() + 205); };
  erase(lost.time_us), erase(lost.encoder), erase(lost.angle), erase(lost.up_chirp), erase(lost.valid);
  ImageX<float> kept(395, 32);
  kept << lost.intensity.topRows(200), lost.intensity.bottomRows(195);
  lost.intensity = kept;
  const AzimuthIndex<float> lost_index(lost);
  EXPECT_FALSE(sample_polar(lost, lost_index, float(M_PI) + 0.01f, 1.0f).inside);
  EXPECT_TRUE(sample_polar(lost, lost_index, float(M_PI) - 0.05f, 1.0f).inside);
}

TEST(CartesianGrid, PixelsAndPointsFollowTheRadarFrame) {
  const auto grid = CartesianGrid<double>::from_radius(150.0, 0.1);
  EXPECT_EQ(grid.size(), 3001);
  EXPECT_DOUBLE_EQ(grid.center(), 1500.0);
  const auto forward = grid.point(1400, 1500);  // up in the image is +x
  EXPECT_DOUBLE_EQ(forward.x(), 10.0);
  EXPECT_DOUBLE_EQ(forward.y(), 0.0);
  const auto right = grid.point(1500, 1550);  // right in the image is +y
  EXPECT_DOUBLE_EQ(right.y(), 5.0);
  const auto px = grid.pixel(Eigen::Vector2d(3.25, -7.5));
  EXPECT_NEAR(grid.point(px.x(), px.y()).x(), 3.25, 1e-12);
  EXPECT_NEAR(grid.point(px.x(), px.y()).y(), -7.5, 1e-12);
  EXPECT_THROW(CartesianGrid<double>::from_radius(-1.0, 0.1), Error);
}

TEST(CartesianGrid, PolarToCartesianPlacesTargetsAtRCosAlphaRSinAlpha) {
  ScanImagef scan = make_scan(400, 400);
  // A target at azimuth 90 deg (radar +y, to the right) and one at 0 deg (ahead), 10 m away.
  const int m = static_cast<int>(std::lround(scan.sensor.bin_of_range(10.0)));
  for (int dm = -2; dm <= 2; ++dm) {
    for (int dn = -2; dn <= 2; ++dn) {
      scan.intensity(100 + dn, m + dm) = 200.0f;
      scan.intensity((400 + dn) % 400, m + dm) = 100.0f;
    }
  }
  const auto grid = CartesianGrid<float>::from_radius(15.0f, 0.1f);
  const ImageX<float> cart = polar_to_cartesian(scan, grid);
  const float r = scan.range_of_bin(float(m));
  const auto right_px = grid.pixel(Eigen::Vector2f(0.0f, r));
  const auto ahead_px = grid.pixel(Eigen::Vector2f(r, 0.0f));
  EXPECT_NEAR(cart(int(std::lround(right_px.x())), int(std::lround(right_px.y()))), 200.0f, 1e-3f);
  EXPECT_NEAR(cart(int(std::lround(ahead_px.x())), int(std::lround(ahead_px.y()))), 100.0f, 1e-3f);
  EXPECT_LT(ahead_px.x(), grid.center());   // ahead is up
  EXPECT_GT(right_px.y(), grid.center());   // right is right
  // Nothing where there is no target, and nothing beyond max_range.
  EXPECT_EQ(cart(int(grid.center()), int(grid.center()) - 100), 0.0f);
  const ImageX<float> near_only = polar_to_cartesian(scan, grid, 5.0f);
  EXPECT_EQ(near_only.maxCoeff(), 0.0f);
}

}  // namespace
}  // namespace drtr
