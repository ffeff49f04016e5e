// Readers: exact round trips against values we wrote, errors on malformed input, and the
// real data sets with their published facts (data/README.md).
#include <gdcmAttribute.h>
#include <gdcmImageWriter.h>
#include <gdcmReader.h>
#include <gdcmWriter.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <opencv2/imgcodecs.hpp>

#include "support/test_support.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/core/memory.h"
#include "vdbscan/ct/threshold.h"
#include "vdbscan/io/volume_io.h"
#include "vdbscan/synth/ct_phantom.h"
#include "vdbscan/synth/scenes.h"

namespace fs = std::filesystem;

namespace vdbscan {
namespace {

const openvdb::Coord kDims(5, 4, 3);

void expectInputErrorNaming(const std::string& path, const std::string& needle) {
  try {
    readVolume(path);
    ADD_FAILURE() << "accepted " << path;
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

/// Values that fit every type: 0..119 with a sign pattern for signed types.
std::vector<float> pattern(bool is_signed, double scale = 1.0) {
  std::vector<float> v(std::size_t(kDims.x() * kDims.y() * kDims.z()));
  for (std::size_t n = 0; n < v.size(); ++n) {
    const double x = double(n) * scale;
    v[n] = float(is_signed && n % 3 == 1 ? -x : x);
  }
  return v;
}

void expectGridEquals(const openvdb::FloatGrid::Ptr& grid, const std::vector<float>& values,
                      double background) {
  ASSERT_TRUE(grid);
  EXPECT_EQ(grid->getName(), "density");
  EXPECT_EQ(grid->getGridClass(), openvdb::GRID_FOG_VOLUME);
  auto acc = grid->getConstAccessor();
  std::size_t n = 0, active = 0;
  for (int k = 0; k < kDims.z(); ++k) {
    for (int j = 0; j < kDims.y(); ++j) {
      for (int i = 0; i < kDims.x(); ++i, ++n) {
        const openvdb::Coord c(i, j, k);
        if (values[n] > background) {
          ASSERT_TRUE(acc.isValueOn(c)) << c;
          ASSERT_EQ(acc.getValue(c), values[n]) << c;
          ++active;
        } else {
          ASSERT_FALSE(acc.isValueOn(c)) << c;
          ASSERT_EQ(acc.getValue(c), float(background)) << c;
        }
      }
    }
  }
  EXPECT_EQ(std::size_t(grid->activeVoxelCount()), active);
}

TEST(VolumeIo, RawTypeNames) {
  RawLayout l;
  EXPECT_EQ(l.typeName(), "int16le");  // the default layout
  l.setType("int16be");
  EXPECT_EQ(l.type, SampleType::Int16);
  EXPECT_EQ(l.order, ByteOrder::Big);
  EXPECT_EQ(l.typeName(), "int16be");
  l.setType("uint16le");
  EXPECT_EQ(l.type, SampleType::UInt16);
  EXPECT_EQ(l.order, ByteOrder::Little);
  l.setType("float32");
  EXPECT_EQ(l.type, SampleType::Float32);
  EXPECT_EQ(l.order, ByteOrder::Little);
  l.setType("uint8");
  EXPECT_EQ(l.typeName(), "uint8");
  EXPECT_THROW(l.setType("int12be"), InputError);
  EXPECT_THROW(l.setType(""), InputError);
  EXPECT_THROW(l.setType("int16xe"), InputError);
  EXPECT_NE(test::inputErrorOf([&] { l.setType("int12be"); }).find("int12be"), std::string::npos);
  // Every type and order round-trips through its name.
  for (const auto& [t, name] : EnumNames<SampleType>::table) {
    for (ByteOrder o : {ByteOrder::Little, ByteOrder::Big}) {
      RawLayout a;
      a.type = t;
      a.order = o;
      RawLayout b;
      b.setType(a.typeName());
      EXPECT_EQ(b.type, t) << name;
      if (sampleBytes(t) > 1) {
        EXPECT_EQ(b.order, o) << name;
      }
    }
  }
  EXPECT_EQ(parseEnum<VolumeFormat>("image"), VolumeFormat::ImageStack);
  EXPECT_EQ(toString(VolumeFormat::Auto), "auto");
  // The read defaults are valid; a raw layout has no default dims (0 = not raw input).
  EXPECT_NO_THROW(VolumeReadOptions{}.validate());
  EXPECT_THROW(RawLayout{}.validate(), InputError);
}

TEST(VolumeIo, RawRoundTripEveryTypeAndByteOrder) {
  const std::string dir = test::tempDir("ct_raw");
  struct Case {
    const char* name;
    bool is_signed;
    double scale;
  };
  const Case cases[] = {{"int8", true, 1.0},       {"uint8", false, 2.0},      {"int16le", true, 250.0},
                        {"int16be", true, 250.0},  {"uint16le", false, 500.0}, {"uint16be", false, 500.0},
                        {"int32le", true, 1e5},    {"int32be", true, 1e5},     {"float32le", true, 0.37},
                        {"float32be", true, 0.37}, {"uint32le", false, 3e7},   {"uint32be", false, 3e7},
                        {"float64le", true, 0.37}, {"float64be", true, 0.37}};
  for (const auto& c : cases) {
    SCOPED_TRACE(c.name);
    VolumeReadOptions opt;
    opt.raw.setType(c.name);
    const std::vector<float> values = pattern(c.is_signed, c.scale);
    const std::string path = dir + "/" + c.name + ".raw";
    writeRawVolume(path, values.data(), kDims, opt.raw.type, opt.raw.order);
    EXPECT_EQ(fs::file_size(path), values.size() * sampleBytes(opt.raw.type));
    opt.raw.dims = kDims;
    opt.raw.spacing = openvdb::Vec3d(0.5, 0.75, 2.0);
    VolumeSummary s;
    const auto grid = readVolume(path, opt, &s);
    EXPECT_EQ(s.format, "raw");
    EXPECT_EQ(s.sample_type, opt.raw.typeName());
    EXPECT_EQ(s.dims, kDims);
    // Default background: the type's floor, below every value written.
    expectGridEquals(grid, values, s.background);
    EXPECT_DOUBLE_EQ(grid->voxelSize()[0], 0.5);
    EXPECT_DOUBLE_EQ(grid->voxelSize()[1], 0.75);
    EXPECT_DOUBLE_EQ(grid->voxelSize()[2], 2.0);
    // Sample (i,j,k) sits at world (i sx, j sy, k sz).
    const openvdb::Vec3d w = grid->transform().indexToWorld(openvdb::Coord(4, 3, 2));
    EXPECT_NEAR((w - openvdb::Vec3d(2.0, 2.25, 4.0)).length(), 0.0, 1e-12);
    // An explicit background keeps air sparse: values <= 10 * scale are inactive.
    opt.background = 10.0 * c.scale;
    const auto sparse = readVolume(path, opt, &s);
    expectGridEquals(sparse, values, *opt.background);
    EXPECT_EQ(sparse->background(), float(*opt.background));
  }
}

TEST(VolumeIo, RawNumberedStackInNumericOrder) {
  const std::string dir = test::tempDir("ct_stack");
  const std::vector<float> values = pattern(false, 3.0);
  const std::size_t slice = std::size_t(kDims.x()) * std::size_t(kDims.y());
  // Numbers 1, 2, 10: numeric order differs from the alphabetical one.
  const int numbers[] = {1, 2, 10};
  for (int k = 0; k < 3; ++k) {
    writeRawVolume(dir + "/head." + std::to_string(numbers[k]), values.data() + k * slice,
                   openvdb::Coord(kDims.x(), kDims.y(), 1), SampleType::UInt16, ByteOrder::Big);
  }
  std::ofstream(dir + "/README.txt") << "not a slice";
  VolumeReadOptions opt;
  opt.raw.dims = kDims;
  opt.raw.type = SampleType::UInt16;
  opt.raw.order = ByteOrder::Big;
  opt.raw.spacing = openvdb::Vec3d(1, 1, 2);
  for (const std::string& path : {dir, dir + "/head.1"}) {
    VolumeSummary s;
    const auto grid = readVolume(path, opt, &s);
    EXPECT_EQ(s.format, "raw stack");
    EXPECT_EQ(s.files, 3u);
    expectGridEquals(grid, values, s.background);
  }
  // Wrong slice count.
  opt.raw.dims = openvdb::Coord(kDims.x(), kDims.y(), 4);
  EXPECT_THROW(readVolume(dir, opt), InputError);
  // One slice of another size: the error names it.
  opt.raw.dims = kDims;
  writeRawVolume(dir + "/head.2", values.data(), openvdb::Coord(kDims.x(), kDims.y() - 1, 1),
                 SampleType::UInt16, ByteOrder::Big);
  try {
    readVolume(dir, opt);
    FAIL() << "mixed slice sizes accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("head.2"), std::string::npos) << e.what();
  }
}

TEST(VolumeIo, RawSizeErrorsNameTheFile) {
  const std::string dir = test::tempDir("ct_raw_err");
  const std::vector<float> values = pattern(false);
  const std::string path = dir + "/v.raw";
  writeRawVolume(path, values.data(), kDims, SampleType::UInt8, ByteOrder::Little);
  VolumeReadOptions opt;
  opt.raw.type = SampleType::UInt8;
  // Truncated: asks for one more slice than the file holds.
  opt.raw.dims = openvdb::Coord(5, 4, 4);
  try {
    readVolume(path, opt);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("v.raw: truncated"), std::string::npos) << e.what();
  }
  // Wrong dimensions: file too long.
  opt.raw.dims = openvdb::Coord(5, 4, 2);
  EXPECT_THROW(readVolume(path, opt), InputError);
  opt.raw.dims = openvdb::Coord(5, 0, 3);
  EXPECT_THROW(readVolume(path, opt), InputError);
  opt.raw.dims = kDims;
  opt.raw.spacing = openvdb::Vec3d(1, -1, 1);
  EXPECT_THROW(readVolume(path, opt), InputError);
  opt.raw.spacing = openvdb::Vec3d(1);
  EXPECT_THROW(readVolume(dir + "/missing.raw", opt), IoError);
  // Header bytes are skipped.
  {
    std::ofstream f(dir + "/h.raw", std::ios::binary);
    f << "HDR!";
    const std::string body = readTextFile(path);
    f << body;
  }
  opt.raw.header_bytes = 4;
  expectGridEquals(readVolume(dir + "/h.raw", opt), values, 0.0);  // uint8 floor
}

std::string writeNrrdBody(const std::vector<float>& values, bool big) {
  std::string bytes(values.size() * 2, '\0');
  for (std::size_t n = 0; n < values.size(); ++n) {
    const auto v = std::uint16_t(std::int16_t(values[n]));
    bytes[2 * n + (big ? 1 : 0)] = char(v & 0xff);
    bytes[2 * n + (big ? 0 : 1)] = char(v >> 8);
  }
  return bytes;
}

TEST(VolumeIo, NrrdAttachedAndDetached) {
  const std::string dir = test::tempDir("ct_nrrd");
  const std::vector<float> values = pattern(true, 100.0);
  const std::string header =
      "NRRD0004\n# a comment\ntype: short\ndimension: 3\nsizes: 5 4 3\nendian: big\n"
      "encoding: raw\nspace: left-posterior-superior\n"
      "space directions: (0.5,0,0) (0,0.5,0) (0,0,1.25)\nspace origin: (10,20,30)\n"
      "kinds: domain domain domain\n";
  {
    std::ofstream f(dir + "/a.nrrd", std::ios::binary);
    f << header << "\n" << writeNrrdBody(values, true);
  }
  VolumeSummary s;
  const auto a = readVolume(dir + "/a.nrrd", {}, &s);
  EXPECT_EQ(s.format, "nrrd");
  expectGridEquals(a, values, -32768.0);
  EXPECT_NEAR((a->voxelSize() - openvdb::Vec3d(0.5, 0.5, 1.25)).length(), 0.0, 1e-12);
  const openvdb::Vec3d w = a->transform().indexToWorld(openvdb::Coord(2, 2, 2));
  EXPECT_NEAR((w - openvdb::Vec3d(11, 21, 32.5)).length(), 0.0, 1e-12);

  // Detached: header .nhdr, data in a .raw file beside it, little-endian, spacings field.
  {
    std::ofstream h(dir + "/d.nhdr");
    h << "NRRD0004\ntype: int16\ndimension: 3\nsizes: 5 4 3\nendian: little\nencoding: raw\n"
         "spacings: 0.7 0.7 5\ndata file: d.raw\n";
    std::ofstream d(dir + "/d.raw", std::ios::binary);
    d << writeNrrdBody(values, false);
  }
  const auto d = readVolume(dir + "/d.nhdr", {}, &s);
  expectGridEquals(d, values, -32768.0);
  EXPECT_NEAR((d->voxelSize() - openvdb::Vec3d(0.7, 0.7, 5)).length(), 0.0, 1e-12);
  EXPECT_EQ(s.files, 2u);

  // Rotated axes (a quarter turn about z) are kept in the transform, not resampled.
  {
    std::ofstream f(dir + "/r.nrrd", std::ios::binary);
    f << "NRRD0005\ntype: short\ndimension: 3\nsizes: 5 4 3\nendian: big\nencoding: raw\n"
         "space directions: (0,0.5,0) (-0.5,0,0) (0,0,1.25)\nspace origin: (1,2,3)\n\n"
      << writeNrrdBody(values, true);
  }
  const auto r = readVolume(dir + "/r.nrrd");
  expectGridEquals(r, values, -32768.0);
  const openvdb::Vec3d wi = r->transform().indexToWorld(openvdb::Vec3d(1, 0, 0));
  const openvdb::Vec3d wj = r->transform().indexToWorld(openvdb::Vec3d(0, 1, 0));
  EXPECT_NEAR((wi - openvdb::Vec3d(1, 2.5, 3)).length(), 0.0, 1e-12);
  EXPECT_NEAR((wj - openvdb::Vec3d(0.5, 2, 3)).length(), 0.0, 1e-12);
  EXPECT_NEAR((r->voxelSize() - openvdb::Vec3d(0.5, 0.5, 1.25)).length(), 0.0, 1e-12);
}

TEST(VolumeIo, NrrdGzip) {
  const std::string dir = test::tempDir("ct_nrrd_gz");
  const std::vector<float> values = pattern(true, 100.0);
  // gzip the body with the system's gzip-compatible zlib through a tiny writer: gzopen.
  const std::string body = writeNrrdBody(values, false);
  {
    std::ofstream f(dir + "/g.nhdr");
    f << "NRRD0004\ntype: short\ndimension: 3\nsizes: 5 4 3\nendian: little\nencoding: gzip\n"
         "data file: g.raw.gz\n";
  }
  const std::string cmd = "gzip -c > '" + dir + "/g.raw.gz'";
  FILE* p = popen(cmd.c_str(), "w");
  ASSERT_NE(p, nullptr);
  fwrite(body.data(), 1, body.size(), p);
  ASSERT_EQ(pclose(p), 0);
  expectGridEquals(readVolume(dir + "/g.nhdr"), values, -32768.0);
  // Attached header with gzip data after it.
  {
    std::ofstream f(dir + "/att.nrrd", std::ios::binary);
    f << "NRRD0004\ntype: short\ndimension: 3\nsizes: 5 4 3\nendian: little\nencoding: gz\n\n"
      << readTextFile(dir + "/g.raw.gz");
  }
  expectGridEquals(readVolume(dir + "/att.nrrd"), values, -32768.0);
  // Truncated gzip stream.
  const std::string gz = readTextFile(dir + "/g.raw.gz");
  {
    std::ofstream f(dir + "/g.raw.gz", std::ios::binary | std::ios::trunc);
    f << gz.substr(0, gz.size() / 2);
  }
  EXPECT_THROW(readVolume(dir + "/g.nhdr"), InputError);
}

TEST(VolumeIo, NrrdMalformed) {
  const std::string dir = test::tempDir("ct_nrrd_bad");
  const std::vector<float> values = pattern(true, 100.0);
  auto write = [&](const std::string& name, const std::string& header, std::size_t body_bytes) {
    std::ofstream f(dir + "/" + name, std::ios::binary);
    f << header << "\n" << writeNrrdBody(values, true).substr(0, body_bytes);
  };
  const std::string good = "NRRD0004\ntype: short\ndimension: 3\nsizes: 5 4 3\nendian: big\nencoding: raw\n";
  write("trunc.nrrd", good, 100);
  expectInputErrorNaming(dir + "/trunc.nrrd", "trunc.nrrd: truncated");
  write("magic.nrrd", "PNRD0004\ntype: short\n", 120);
  EXPECT_THROW(readVolume(dir + "/magic.nrrd"), InputError);
  write("sizes.nrrd", "NRRD0004\ntype: short\ndimension: 3\nsizes: 5 4\nendian: big\n", 120);
  EXPECT_THROW(readVolume(dir + "/sizes.nrrd"), InputError);
  write("type.nrrd", "NRRD0004\ntype: block\ndimension: 3\nsizes: 5 4 3\n", 120);
  expectInputErrorNaming(dir + "/type.nrrd", "type.nrrd:2");
  write("nan.nrrd", "NRRD0004\ntype: short\ndimension: 3\nsizes: 5 4 3\nendian: big\nspacings: 1 nan 1\n",
        120);
  expectInputErrorNaming(dir + "/nan.nrrd", "nan.nrrd:6");
  write("dim.nrrd", "NRRD0004\ntype: short\ndimension: 3d\nsizes: 5 4 3\nendian: big\n", 120);
  expectInputErrorNaming(dir + "/dim.nrrd", "dim.nrrd:3");
  write("enc.nrrd", "NRRD0004\ntype: short\ndimension: 3\nsizes: 5 4 3\nendian: big\nencoding: hex\n", 120);
  EXPECT_THROW(readVolume(dir + "/enc.nrrd"), InputError);
  write("noendian.nrrd", "NRRD0004\ntype: short\ndimension: 3\nsizes: 5 4 3\n", 120);
  EXPECT_THROW(readVolume(dir + "/noendian.nrrd"), InputError);
  {
    std::ofstream h(dir + "/nodata.nhdr");
    h << good << "data file: absent.raw\n";
  }
  EXPECT_THROW(readVolume(dir + "/nodata.nhdr"), IoError);
}

TEST(VolumeIo, CancelledBetweenSlices) {
  struct StopAtHalf : Progress {
    bool update(double fraction) override { return fraction < 0.5; }
  } stop;
  const std::string dir = test::tempDir("ct_cancel");
  const std::vector<float> values = pattern(false);
  writeRawVolume(dir + "/v.raw", values.data(), kDims, SampleType::UInt8, ByteOrder::Little);
  VolumeReadOptions opt;
  opt.raw.dims = kDims;
  opt.raw.type = SampleType::UInt8;
  EXPECT_THROW(readVolume(dir + "/v.raw", opt, nullptr, &stop), Cancelled);
}

TEST(VolumeIo, UnknownFormat) {
  const std::string dir = test::tempDir("ct_unknown");
  std::ofstream(dir + "/x.bin") << "data";
  EXPECT_THROW(readVolume(dir + "/x.bin"), InputError);
  EXPECT_THROW(readVolume(dir + "/absent.bin"), IoError);
  // A folder of non-DICOM files.
  EXPECT_THROW(readVolume(dir), InputError);
}

TEST(VolumeIo, PngStackAndMultiPageTiff) {
  const std::string dir = test::tempDir("ct_images");
  // Three 16-bit PNG slices numbered 1, 2, 10 (numeric order differs from alphabetical).
  std::vector<cv::Mat> slices;
  for (int k = 0; k < 3; ++k) {
    cv::Mat m(4, 5, CV_16U);
    for (int j = 0; j < 4; ++j)
      for (int i = 0; i < 5; ++i) m.at<std::uint16_t>(j, i) = std::uint16_t(1000 * k + 40 * j + i + 1);
    slices.push_back(m);
  }
  const int numbers[] = {1, 2, 10};
  for (int k = 0; k < 3; ++k) {
    ASSERT_TRUE(cv::imwrite(dir + "/slice_" + std::to_string(numbers[k]) + ".png", slices[k]));
  }
  VolumeReadOptions opt;
  opt.raw.spacing = openvdb::Vec3d(0.2, 0.2, 1.5);
  VolumeSummary s;
  const auto grid = readVolume(dir, opt, &s);
  EXPECT_EQ(s.format, "image stack");
  EXPECT_EQ(s.sample_type, "uint16");
  EXPECT_EQ(s.dims, openvdb::Coord(5, 4, 3));
  EXPECT_NEAR((grid->voxelSize() - openvdb::Vec3d(0.2, 0.2, 1.5)).length(), 0.0, 1e-12);
  auto acc = grid->getConstAccessor();
  for (int k = 0; k < 3; ++k)
    for (int j = 0; j < 4; ++j)
      for (int i = 0; i < 5; ++i) {
        ASSERT_EQ(acc.getValue(openvdb::Coord(i, j, k)), float(slices[k].at<std::uint16_t>(j, i)));
      }
  // Multi-page 8-bit TIFF, read page by page.
  std::vector<cv::Mat> pages;
  for (const auto& m : slices) {
    cv::Mat b;
    m.convertTo(b, CV_8U, 0.1);
    pages.push_back(b);
  }
  const std::string tif = test::tempDir("ct_tiff") + "/stack.tif";
  ASSERT_TRUE(cv::imwritemulti(tif, pages));
  const auto t = readVolume(tif, opt, &s);
  EXPECT_EQ(s.dims, openvdb::Coord(5, 4, 3));
  EXPECT_EQ(s.sample_type, "uint8");
  auto tacc = t->getConstAccessor();
  for (int k = 0; k < 3; ++k)
    EXPECT_EQ(tacc.getValue(openvdb::Coord(4, 3, k)), float(pages[k].at<std::uint8_t>(3, 4)));
  // A slice of another size, then an undecodable one: errors naming the file.
  ASSERT_TRUE(cv::imwrite(dir + "/slice_2.png", cv::Mat(3, 5, CV_16U, cv::Scalar(7))));
  expectInputErrorNaming(dir, "slice_2.png");
  std::ofstream(dir + "/slice_2.png", std::ios::trunc) << "not a png";
  expectInputErrorNaming(dir, "slice_2.png");
}

// ---- real data -------------------------------------------------------------------------

TEST(VolumeIoData, CTheadStack) {
  VDBSCAN_REQUIRE_DATA(dir, "ct/CThead");
  VolumeReadOptions opt;
  opt.raw.dims = openvdb::Coord(256, 256, 113);
  opt.raw.setType("int16be");
  opt.raw.spacing = openvdb::Vec3d(1, 1, 2);  // aspect 1:1:2; absolute mm not recorded
  VolumeSummary s;
  const auto grid = readVolume(dir + "/CThead.1", opt, &s);
  EXPECT_EQ(s.files, 113u);
  // Published: values 0..3272.
  EXPECT_EQ(s.min_value, 0.0);
  EXPECT_EQ(s.max_value, 3272.0);
  EXPECT_EQ(s.active_voxels, std::size_t(256) * 256 * 113);  // floor -32768: nothing dropped
  EXPECT_DOUBLE_EQ(grid->voxelSize()[2] / grid->voxelSize()[0], 2.0);
}

/// The mode of the histogram within [lo, hi] (one bin per integer).
double modeWithin(const Histogram& h, double lo, double hi) {
  std::uint64_t best = 0;
  double mode = 0;
  for (std::size_t b = 0; b < h.counts.size(); ++b) {
    if (h.center(b) >= lo && h.center(b) <= hi && h.counts[b] > best) {
      best = h.counts[b];
      mode = h.center(b);
    }
  }
  return mode;
}

TEST(VolumeIoData, DicomPhantom) {
  VDBSCAN_REQUIRE_DATA(dir, "ct/egsnrc-dicom-phantom");
  VolumeSummary s;
  VolumeReadOptions opt;
  opt.background = -1400.0;  // the padding outside the field of view is -1500
  const auto grid = readVolume(dir, opt, &s);
  EXPECT_EQ(s.format, "dicom");
  EXPECT_EQ(s.files, 10u);
  EXPECT_EQ(s.skipped_files, 3u);  // README.md, LICENCE.md, slice_names
  EXPECT_EQ(s.dims, openvdb::Coord(512, 512, 10));
  EXPECT_NEAR(s.spacing[0], 0.69, 1e-6);
  EXPECT_NEAR(s.spacing[1], 0.69, 1e-6);
  EXPECT_NEAR(s.spacing[2], 5.0, 1e-6);
  const openvdb::Vec3d vs = grid->voxelSize();
  EXPECT_NEAR(vs[0], 0.69, 1e-6);
  EXPECT_NEAR(vs[2], 5.0, 1e-6);
  // Slice 0 is the first of slice_names (the data set's z order) at its ImagePositionPatient.
  EXPECT_NEAR((s.origin - openvdb::Vec3d(-176.295, -176.295, s.origin[2])).length(), 0.0, 1e-3);
  // HU: air about -1000, tissue about 8, bone about 408 (data/README.md).
  const Histogram h = computeHistogram(*grid);
  const double air = modeWithin(h, -1300, -700), tissue = modeWithin(h, -200, 200);
  // Bone has no histogram peak (a broad spread from the partial volume of 5 mm slices): its
  // median in [150, 1300) HU stands for it (measured 441; a separate small cluster near
  // 1400 HU is left out).
  std::uint64_t above = 0, seen = 0;
  for (std::size_t b = 0; b < h.counts.size(); ++b)
    above += h.center(b) >= 150 && h.center(b) < 1300 ? h.counts[b] : 0;
  double bone = 0;
  for (std::size_t b = 0; b < h.counts.size(); ++b) {
    if (h.center(b) < 150 || h.center(b) >= 1300) continue;
    seen += h.counts[b];
    if (2 * seen >= above) {
      bone = h.center(b);
      break;
    }
  }
  std::cout << "modes: air " << air << ", tissue " << tissue << ", bone " << bone << "\n";
  EXPECT_NEAR(air, -1000.0, 50.0);
  EXPECT_NEAR(tissue, 8.0, 30.0);
  EXPECT_NEAR(bone, 408.0, 0.1 * 408.0);
}

TEST(VolumeIoData, DicomSliceOrderFollowsPositions) {
  VDBSCAN_REQUIRE_DATA(dir, "ct/egsnrc-dicom-phantom");
  // slice_names lists the files in increasing z; reading a copy holding only its first two
  // files, the lower one is slice 0 whatever the file names.
  std::ifstream names(dir + "/slice_names");
  std::string first, second;
  names >> first >> second;
  first = fs::path(first).filename().string();
  second = fs::path(second).filename().string();
  const std::string tmp = test::tempDir("ct_dicom_order");
  fs::copy_file(dir + "/" + first, tmp + "/b.ct");
  fs::copy_file(dir + "/" + second, tmp + "/a.ct");
  VolumeSummary two;
  readVolume(tmp, {}, &two);
  VolumeSummary full;
  readVolume(dir, {}, &full);
  EXPECT_NEAR((two.origin - full.origin).length(), 0.0, 1e-9);
  EXPECT_NEAR(two.spacing[2], 5.0, 1e-6);
}

/// Copies the phantom's DICOM files into a fresh folder.
std::string copyPhantom(const std::string& dir, const std::string& tag) {
  const std::string tmp = test::tempDir(tag);
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.path().extension() == ".ct") fs::copy_file(e.path(), tmp + "/" + e.path().filename().string());
  }
  return tmp;
}

/// Replaces the first occurrence of `from` by `to` (same length) in a file.
void patchFile(const std::string& path, const std::string& from, const std::string& to) {
  std::string bytes = readTextFile(path);
  const auto p = bytes.find(from);
  ASSERT_NE(p, std::string::npos);
  ASSERT_EQ(from.size(), to.size());
  bytes.replace(p, from.size(), to);
  std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
}

TEST(VolumeIoData, DicomInconsistentSeriesRejected) {
  VDBSCAN_REQUIRE_DATA(dir, "ct/egsnrc-dicom-phantom");
  const std::string a = "1998052815582995.ct", b = "1998052815584358.ct";
  {  // duplicate position: one slice twice under another name
    const std::string tmp = copyPhantom(dir, "ct_dicom_dup");
    fs::copy_file(tmp + "/" + a, tmp + "/zz_copy.ct");
    expectInputErrorNaming(tmp, "duplicate slice position");
  }
  {  // a missing slice in the middle: uneven spacing
    const std::string tmp = copyPhantom(dir, "ct_dicom_gap");
    fs::remove(tmp + "/1998052815591152.ct");
    expectInputErrorNaming(tmp, "uneven slice spacing");
  }
  {  // truncated pixel data
    const std::string tmp = copyPhantom(dir, "ct_dicom_trunc");
    fs::resize_file(tmp + "/" + b, 300000);
    expectInputErrorNaming(tmp, b);
  }
  {  // mixed orientation: one slice's row and column directions swapped
    const std::string tmp = copyPhantom(dir, "ct_dicom_orient");
    patchFile(tmp + "/" + b, "1.000000\\0.000000\\0.000000\\0.000000\\1.000000",
              "0.000000\\1.000000\\0.000000\\1.000000\\0.000000");
    expectInputErrorNaming(tmp, "orientation");
  }
  {  // mixed sizes: one slice claims 256 columns (0028,0011 US 512 -> 256)
    const std::string tmp = copyPhantom(dir, "ct_dicom_size");
    patchFile(tmp + "/" + b, std::string("\x28\x00\x11\x00\x02\x00\x00\x00\x00\x02", 10),
              std::string("\x28\x00\x11\x00\x02\x00\x00\x00\x00\x01", 10));
    expectInputErrorNaming(tmp, "pixels in a series of 512x512");
  }
}

}  // namespace
}  // namespace vdbscan

namespace vdbscan {
namespace {

// writeNrrdVolume -> readVolume gives the same samples and transform: a noisy phantom (values
// of every sign, a non-trivial origin, anisotropic spacing) in float32 bit for bit, and in
// int16 rounded.
TEST(VolumeIo, NrrdWriterRoundTripsAPhantom) {
  const std::string dir = test::tempDir("nrrd_write");
  CtPhantomOptions po;
  po.spacing = openvdb::Vec3d(0.7e-3, 0.6e-3, 1.1e-3);
  po.blur_sigma = 0.5e-3;
  po.noise_sigma = 15.0;
  po.background_value = -1000.0;
  po.material_value = 1200.0;
  po.grid_background = -1000.0 - 6 * 15.0;
  CtPhantomSummary ps;
  const auto phantom = makeCtPhantom(makeScene("torus", SceneOptions{0.3, 24, 3}), po, &ps);
  const auto& grid = *phantom;
  for (SampleType type : {SampleType::Float32, SampleType::Int16}) {
    const std::string path = dir + "/phantom_" + toString(type) + ".nrrd";
    writeNrrdVolume(path, grid, ps.dims, type);
    VolumeReadOptions ro;
    ro.background = *po.grid_background;
    VolumeSummary vs;
    const auto back = readVolume(path, ro, &vs);
    EXPECT_EQ(vs.dims, ps.dims);
    for (int a = 0; a < 3; ++a) {
      EXPECT_NEAR(vs.spacing[a], po.spacing[a], 1e-15);
      EXPECT_NEAR(vs.origin[a], ps.origin[a], 1e-15);
    }
    const auto& g = *back;
    auto acc = g.getConstAccessor();
    std::size_t mismatched = 0;
    for (int k = 0; k < ps.dims.z(); ++k)
      for (int j = 0; j < ps.dims.y(); ++j)
        for (int i = 0; i < ps.dims.x(); ++i) {
          const openvdb::Coord c(i, j, k);
          const float want =
              type == SampleType::Float32 ? grid.tree().getValue(c) : std::round(grid.tree().getValue(c));
          if (acc.getValue(c) != want) ++mismatched;
        }
    EXPECT_EQ(mismatched, 0u) << toString(type);
    if (type == SampleType::Float32) {
      EXPECT_EQ(g.activeVoxelCount(), grid.activeVoxelCount());
    }
  }
  EXPECT_NE(test::inputErrorOf([&] {
              writeNrrdVolume(dir + "/bad.nrrd", grid, openvdb::Coord(0, 4, 4));
            }).find("dims"),
            std::string::npos);
}

// ---------------------------------------------------------------------------------------
// Hostile headers (#19): each is refused before anything of the declared size is allocated
// or read, with an InputError naming the file.

/// Writes `text` to `path` (binary).
void writeBytes(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary);
  f << text;
}

/// The gzip stream of `bytes`, through the system's gzip.
std::string gzipOf(const std::string& dir, const std::string& bytes) {
  writeBytes(dir + "/plain.tmp", bytes);
  const std::string cmd = "gzip -c '" + dir + "/plain.tmp' > '" + dir + "/plain.tmp.gz'";
  EXPECT_EQ(std::system(cmd.c_str()), 0);
  return readTextFile(dir + "/plain.tmp.gz");
}

TEST(VolumeIoHostile, NrrdGzipSizesAreCheckedBeforeAllocating) {
  // 100 bytes of header declaring 100000 x 100000 float samples (80 GB) over a tiny gzip
  // stream: the old reader zero-filled two slice buffers of 40 GB each before reading.
  const std::string dir = test::tempDir("ct_hostile_gz");
  const std::string gz = gzipOf(dir, std::string(64, '\0'));
  writeBytes(dir + "/bomb.nrrd",
             "NRRD0004\ntype: float\ndimension: 3\nsizes: 100000 100000 1\nendian: little\n"
             "encoding: gzip\n\n" +
                 gz);
  const std::string e = test::inputErrorOf([&] { readVolume(dir + "/bomb.nrrd"); });
  EXPECT_NE(e.find("bomb.nrrd: truncated"), std::string::npos) << e;
  EXPECT_NE(e.find("cannot hold"), std::string::npos) << e;

  // A size that a short stream could hold but the budget cannot: refused by the budget, with
  // the size it would need.
  // Pseudo-random bytes, which deflate cannot shrink: the stream could hold the samples.
  std::string noise(4000000, '\0');
  for (std::size_t n = 0; n < noise.size(); ++n) noise[n] = char((n * 2654435761u) >> 13);
  ScopedMemoryBudget budget(1 << 20);
  writeBytes(dir + "/big.nrrd",
             "NRRD0004\ntype: float\ndimension: 3\nsizes: 1000 1000 1\nendian: little\nencoding: gzip\n\n" +
                 gzipOf(dir, noise));
  const std::string b = test::inputErrorOf([&] { readVolume(dir + "/big.nrrd"); });
  EXPECT_NE(b.find("would need 7.6 MB, more than the memory budget of 1.0 MB (--max-memory)"),
            std::string::npos)
      << b;
}

TEST(VolumeIoHostile, NrrdGzipDataMustBeGzip) {
  // zlib's transparent mode would read a file without the gzip magic as plain bytes.
  const std::string dir = test::tempDir("ct_hostile_gzmagic");
  const std::vector<float> values = pattern(true, 100.0);
  writeBytes(dir + "/g.nhdr",
             "NRRD0004\ntype: short\ndimension: 3\nsizes: 5 4 3\nendian: little\nencoding: gzip\n"
             "data file: g.raw\n");
  writeBytes(dir + "/g.raw", writeNrrdBody(values, false));
  const std::string e = test::inputErrorOf([&] { readVolume(dir + "/g.nhdr"); });
  EXPECT_NE(e.find("g.raw: the data is not gzip-compressed"), std::string::npos) << e;
}

TEST(VolumeIoHostile, NrrdDataFileRelativeToHeaderRegularAndOfItsSize) {
  const std::string dir = test::tempDir("ct_hostile_datafile");
  const std::vector<float> values = pattern(true, 100.0);
  const std::string header =
      "NRRD0004\ntype: short\ndimension: 3\nsizes: 5 4 3\nendian: little\nencoding: raw\n";
  fs::create_directories(dir + "/data");
  writeBytes(dir + "/data/v.raw", writeNrrdBody(values, false));
  // Relative to the header's folder, not to the working directory.
  writeBytes(dir + "/rel.nhdr", header + "data file: data/v.raw\n");
  expectGridEquals(readVolume(dir + "/rel.nhdr"), values, -32768.0);

  // An absolute path is refused unless allowed.
  const std::string abs = fs::absolute(dir + "/data/v.raw").string();
  writeBytes(dir + "/abs.nhdr", header + "data file: " + abs + "\n");
  const std::string e = test::inputErrorOf([&] { readVolume(dir + "/abs.nhdr"); });
  EXPECT_NE(e.find("abs.nhdr:7"), std::string::npos) << e;
  EXPECT_NE(e.find("is an absolute path"), std::string::npos) << e;
  VolumeReadOptions allow;
  allow.allow_absolute_data_file = true;
  expectGridEquals(readVolume(dir + "/abs.nhdr", allow), values, -32768.0);

  // Not a regular file: a device (endless zeros) or a folder, even when absolute paths are allowed.
  writeBytes(dir + "/dev.nhdr", header + "data file: /dev/zero\n");
  EXPECT_NE(test::inputErrorOf([&] { readVolume(dir + "/dev.nhdr", allow); }).find("is not a regular file"),
            std::string::npos);
  writeBytes(dir + "/dir.nhdr", header + "data file: data\n");
  EXPECT_NE(test::inputErrorOf([&] { readVolume(dir + "/dir.nhdr"); }).find("is not a regular file"),
            std::string::npos);

  // Detached raw data must be exactly the declared samples (plus its byte skip).
  writeBytes(dir + "/data/long.raw", writeNrrdBody(values, false) + "extra");
  writeBytes(dir + "/long.nhdr", header + "data file: data/long.raw\n");
  const std::string l = test::inputErrorOf([&] { readVolume(dir + "/long.nhdr"); });
  EXPECT_NE(l.find("long.raw: wrong size: the detached data should be 120 bytes"), std::string::npos) << l;
  writeBytes(dir + "/skip.nhdr", header + "byte skip: 2\ndata file: data/long.raw\n");
  EXPECT_NE(test::inputErrorOf([&] { readVolume(dir + "/skip.nhdr"); }).find("wrong size"),
            std::string::npos);
}

TEST(VolumeIoHostile, NrrdDirectionsAndOriginMustBeFinite) {
  const std::string dir = test::tempDir("ct_hostile_dirs");
  const std::vector<float> values = pattern(true, 100.0);
  const std::string head = "NRRD0004\ntype: short\ndimension: 3\nsizes: 5 4 3\nendian: big\nencoding: raw\n";
  const std::string body = "\n" + writeNrrdBody(values, true);
  // Each component finite, but the determinant overflows to inf (the old check `<= 0` let it
  // through, as it let NaN through).
  writeBytes(dir + "/huge.nrrd", head + "space directions: (1e200,0,0) (0,1e200,0) (0,0,1e200)\n" + body);
  EXPECT_NE(test::inputErrorOf([&] { readVolume(dir + "/huge.nrrd"); }).find("not finite"),
            std::string::npos);
  for (const char* bad : {"nan", "inf", "-inf", "1e999"}) {
    writeBytes(dir + "/o.nrrd", head + "space origin: (0," + std::string(bad) + ",0)\n" + body);
    EXPECT_NE(test::inputErrorOf([&] { readVolume(dir + "/o.nrrd"); }).find("o.nrrd:7"), std::string::npos)
        << bad;
    writeBytes(dir + "/d.nrrd",
               head + "space directions: (1,0,0) (0," + std::string(bad) + ",0) (0,0,1)\n" + body);
    EXPECT_NE(test::inputErrorOf([&] { readVolume(dir + "/d.nrrd"); }).find("d.nrrd:7"), std::string::npos)
        << bad;
  }
}

TEST(VolumeIoHostile, SizeProductsThatOverflowAreRefused) {
  const std::string dir = test::tempDir("ct_hostile_overflow");
  // 2^30 x 2^30 x 8 int16 samples: 2^64 bytes, which wrapped to 0 and matched an empty file,
  // then a slice buffer of 2^61 bytes was allocated.
  writeBytes(dir + "/empty.raw", "");
  VolumeReadOptions opt;
  opt.raw.dims = openvdb::Coord(1073741824, 1073741824, 8);
  opt.raw.type = SampleType::Int16;
  const std::string e = test::inputErrorOf([&] { readVolume(dir + "/empty.raw", opt); });
  EXPECT_NE(e.find("empty.raw: raw 1073741824x1073741824x8 int16 volume: the size does not fit in 64 bits"),
            std::string::npos)
      << e;
  // The same product in a NRRD header.
  writeBytes(dir + "/o.nrrd",
             "NRRD0004\ntype: double\ndimension: 3\nsizes: 1000000000 1000000000 1000000000\n"
             "endian: little\nencoding: raw\n\n");
  const std::string n = test::inputErrorOf([&] { readVolume(dir + "/o.nrrd"); });
  EXPECT_NE(n.find("does not fit in 64 bits"), std::string::npos) << n;
  // Products that fit but exceed the file are truncation errors, not allocations.
  writeBytes(
      dir + "/t.nrrd",
      "NRRD0004\ntype: float\ndimension: 3\nsizes: 100000 100000 1\nendian: little\nencoding: raw\n\n");
  EXPECT_NE(test::inputErrorOf([&] { readVolume(dir + "/t.nrrd"); }).find("t.nrrd: truncated"),
            std::string::npos);
}

TEST(VolumeIoHostile, MemoryBudgetReadsWhatFitsAndRefusesWhatDoesNot) {
  // A 300 x 300 x 2 float32 volume: one slice is 90000 samples, 4 + 4 bytes each as stored
  // and as float = 720000 bytes (703.1 KB) of dense buffers.
  const std::string dir = test::tempDir("ct_budget");
  const openvdb::Coord dims(300, 300, 2);
  std::vector<float> values(std::size_t(dims.x()) * dims.y() * dims.z());
  for (std::size_t n = 0; n < values.size(); ++n) values[n] = float(n % 7);
  writeRawVolume(dir + "/v.raw", values.data(), dims, SampleType::Float32, ByteOrder::Little);
  VolumeReadOptions opt;
  opt.raw.dims = dims;
  opt.raw.type = SampleType::Float32;
  {
    ScopedMemoryBudget budget(720000);  // exactly what it needs
    const auto grid = readVolume(dir + "/v.raw", opt);
    // Every sample is above the float32 floor, so every one is active.
    EXPECT_EQ(std::size_t(grid->activeVoxelCount()), values.size());
    EXPECT_EQ(grid->tree().getValue(openvdb::Coord(299, 299, 1)), float((values.size() - 1) % 7));
  }
  {
    ScopedMemoryBudget budget(719999);
    const std::string e = test::inputErrorOf([&] { readVolume(dir + "/v.raw", opt); });
    EXPECT_NE(e.find("v.raw: one slice of 90000 samples"), std::string::npos) << e;
    EXPECT_NE(e.find("would need 703.1 KB, more than the memory budget of 703.1 KB (--max-memory)"),
              std::string::npos)
        << e;
  }
}

// DICOM, written with GDCM here so that no real data is needed.

/// One uint16 MONOCHROME2 slice at z, `pixels` as its pixel data (whatever its length).
void writeDicomSlice(const std::string& path, unsigned cols, unsigned rows, double z,
                     const std::vector<std::uint16_t>& pixels,
                     gdcm::TransferSyntax::TSType syntax = gdcm::TransferSyntax::ExplicitVRLittleEndian) {
  gdcm::ImageWriter w;
  gdcm::Image& im = w.GetImage();
  im.SetNumberOfDimensions(2);
  im.SetDimension(0, cols);
  im.SetDimension(1, rows);
  im.SetPixelFormat(gdcm::PixelFormat::UINT16);
  im.SetPhotometricInterpretation(gdcm::PhotometricInterpretation::MONOCHROME2);
  im.SetTransferSyntax(syntax);
  gdcm::DataElement pixel(gdcm::Tag(0x7fe0, 0x0010));
  pixel.SetByteValue(reinterpret_cast<const char*>(pixels.data()), std::uint32_t(pixels.size() * 2));
  im.SetDataElement(pixel);
  gdcm::DataSet& ds = w.GetFile().GetDataSet();
  gdcm::Attribute<0x0020, 0x0032> ipp = {{0.0, 0.0, z}};
  ds.Replace(ipp.GetAsDataElement());
  w.SetFileName(path.c_str());
  ASSERT_TRUE(w.Write()) << path;
}

/// Rewrites Rows / Columns of `path` as a hostile header would carry them.
void setRowsColumns(const std::string& path, std::uint16_t rows, std::uint16_t cols) {
  gdcm::Reader r;
  r.SetFileName(path.c_str());
  ASSERT_TRUE(r.Read());
  gdcm::DataSet& ds = r.GetFile().GetDataSet();
  gdcm::Attribute<0x0028, 0x0010> a_rows;
  a_rows.SetValue(rows);
  ds.Replace(a_rows.GetAsDataElement());
  gdcm::Attribute<0x0028, 0x0011> a_cols;
  a_cols.SetValue(cols);
  ds.Replace(a_cols.GetAsDataElement());
  gdcm::Writer w;
  w.SetFile(r.GetFile());
  w.SetFileName(path.c_str());
  ASSERT_TRUE(w.Write());
}

// libFuzzer found a 549-byte file with the 'DICM' prefix but no group-0002 meta information
// that made GDCM allocate 2.2 GB (tests/fuzz/regressions/dicom/oom-d529...): refused up front.
TEST(VolumeIoHostile, DicomWithoutFileMetaInformationIsRefused) {
  const std::string dir = test::tempDir("ct_hostile_nometa");
  std::string bytes(128, '\0');
  bytes += "DICM";
  // (0082,0000) UL 4: a first element outside group 0002, then an OB element.
  const unsigned char rest[] = {0x82, 0x00, 0x00, 0x00, 'U', 'L',  0x04, 0x00, 0xee, 0x00, 0x00, 0x08, 0x02,
                                0x00, 0x01, 0x00, 'O',  'B', 0x00, 0x00, 0x02, 0x00, 0x00, 0x00, 0x00, 0x01};
  bytes.append(reinterpret_cast<const char*>(rest), sizeof rest);
  writeBytes(dir + "/nometa.dcm", bytes);
  const std::string msg = test::inputErrorOf([&] { readVolume(dir); });
  EXPECT_NE(msg.find("nometa.dcm: DICOM file corrupt: no File Meta Information"), std::string::npos) << msg;
}

TEST(VolumeIoHostile, DicomRowsColumnsAreCheckedBeforeAllocating) {
  const std::string dir = test::tempDir("ct_hostile_dicom");
  std::vector<std::uint16_t> pixels(4 * 3);
  for (std::size_t n = 0; n < pixels.size(); ++n) pixels[n] = std::uint16_t(100 + n);
  // A good series of two slices first: the writer above makes readable files.
  writeDicomSlice(dir + "/s0.dcm", 4, 3, 0.0, pixels);
  writeDicomSlice(dir + "/s1.dcm", 4, 3, 1.0, pixels);
  VolumeSummary s;
  const auto grid = readVolume(dir, {}, &s);
  EXPECT_EQ(s.format, "dicom");
  EXPECT_EQ(s.dims, openvdb::Coord(4, 3, 2));
  EXPECT_EQ(grid->tree().getValue(openvdb::Coord(3, 2, 1)), 111.0f);

  // 65535 x 65535 (the largest a header can say) over 24 bytes of pixels: the old reader
  // zero-filled a 17 GB float slice before reading any pixel. Refused by the budget.
  fs::remove(dir + "/s1.dcm");
  setRowsColumns(dir + "/s0.dcm", 65535, 65535);
  {
    ScopedMemoryBudget budget(std::uint64_t(16) << 30);
    const std::string e = test::inputErrorOf([&] { readVolume(dir); });
    EXPECT_NE(e.find("s0.dcm: one 65535x65535 slice would need 24.0 GB"), std::string::npos) << e;
  }
  // 2000 x 2000 fits the budget but not the 24 bytes of pixel data the file holds.
  setRowsColumns(dir + "/s0.dcm", 2000, 2000);
  const std::string t = test::inputErrorOf([&] { readVolume(dir); });
  EXPECT_NE(t.find("s0.dcm: pixel data holds 24 bytes, 8000000 needed"), std::string::npos) << t;
  // Rows or Columns of 0.
  setRowsColumns(dir + "/s0.dcm", 0, 4);
  const std::string z = test::inputErrorOf([&] { readVolume(dir); });
  EXPECT_NE(z.find("s0.dcm: DICOM image of 4x0 pixels"), std::string::npos) << z;
}

std::string bytesOf(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}

/// Replaces the Transfer Syntax UID (0002,0010) of a Part 10 file by `uid` (padded to even
/// length with NUL), adjusting the meta group length (0002,0000).
void setTransferSyntax(const std::string& path, std::string uid) {
  std::string b = bytesOf(path);
  if (uid.size() % 2) uid += '\0';
  const std::string tag("\x02\x00\x10\x00UI", 6);
  const std::size_t at = b.find(tag, 132);
  ASSERT_NE(at, std::string::npos) << path;
  const std::size_t old_len = std::uint8_t(b[at + 6]) | (std::uint8_t(b[at + 7]) << 8);
  b.replace(at + 8, old_len, uid);
  b[at + 6] = char(uid.size() & 0xff);
  b[at + 7] = char(uid.size() >> 8);
  // (0002,0000) UL: the first meta element.
  ASSERT_EQ(b.compare(132, 6, std::string("\x02\x00\x00\x00UL", 6)), 0) << path;
  std::uint32_t group = 0;
  std::memcpy(&group, b.data() + 140, 4);
  group = std::uint32_t(group + uid.size() - old_len);
  std::memcpy(b.data() + 140, &group, 4);
  writeBytes(path, b);
}

// libFuzzer found a 641-byte file with a well-formed meta group on which GDCM asked for more
// than 2 GB: the element walk returned the file to GDCM unchecked for transfer syntaxes it did
// not follow (big endian, deflated, missing or not a UID). Big endian is now walked in its
// byte order, the others are refused before GDCM guesses.
TEST(VolumeIoHostile, DicomTransferSyntaxesTheWalkCannotFollowAreRefused) {
  const std::string dir = test::tempDir("ct_hostile_syntax");
  std::vector<std::uint16_t> pixels(4 * 3);
  for (std::size_t n = 0; n < pixels.size(); ++n) pixels[n] = std::uint16_t(100 + n);
  // Explicit big endian, written by GDCM: read, values as written.
  fs::create_directories(dir + "/be");
  writeDicomSlice(dir + "/be/s.dcm", 4, 3, 0.0, pixels, gdcm::TransferSyntax::ExplicitVRBigEndian);
  {
    const std::string b = bytesOf(dir + "/be/s.dcm");
    ASSERT_NE(b.find(std::string("1.2.840.10008.1.2.2")), std::string::npos)
        << "GDCM did not write big endian";
    VolumeSummary s;
    const auto grid = readVolume(dir + "/be", {}, &s);
    EXPECT_EQ(s.dims, openvdb::Coord(4, 3, 1));
    EXPECT_EQ(grid->tree().getValue(openvdb::Coord(3, 2, 0)), 111.0f);
    // A big-endian length running far past the end (the walk used to hand big-endian files
    // to GDCM unchecked): the 2-byte length of Rows (0028,0010) US becomes 0x7f02.
    std::string hostile = b;
    const std::string rows_tag("\x00\x28\x00\x10US", 6);
    const std::size_t at = hostile.find(rows_tag, 132);
    ASSERT_NE(at, std::string::npos);
    hostile[at + 6] = char(0x7f);  // big-endian length 0x7f02: past the end of the file
    fs::create_directories(dir + "/hostile");
    writeBytes(dir + "/hostile/be.dcm", hostile);
    const std::string e = test::inputErrorOf([&] { readVolume(dir + "/hostile"); });
    EXPECT_NE(e.find("be.dcm: DICOM file truncated or corrupt"), std::string::npos) << e;
  }
  fs::create_directories(dir + "/ts");
  writeDicomSlice(dir + "/ts/ts.dcm", 4, 3, 0.0, pixels);
  setTransferSyntax(dir + "/ts/ts.dcm", "1.2.840.10008.1.2.1.99");
  std::string e = test::inputErrorOf([&] { readVolume(dir + "/ts"); });
  EXPECT_NE(e.find("ts.dcm: deflated DICOM (transfer syntax 1.2.840.10008.1.2.1.99) is not supported"),
            std::string::npos)
      << e;
  setTransferSyntax(dir + "/ts/ts.dcm", "");
  e = test::inputErrorOf([&] { readVolume(dir + "/ts"); });
  EXPECT_NE(e.find("ts.dcm: DICOM file corrupt: no Transfer Syntax UID (0002,0010)"), std::string::npos) << e;
  setTransferSyntax(dir + "/ts/ts.dcm", "1.2.8x0");
  e = test::inputErrorOf([&] { readVolume(dir + "/ts"); });
  EXPECT_NE(e.find("ts.dcm: DICOM file corrupt: the Transfer Syntax UID (0002,0010) is not a UID"),
            std::string::npos)
      << e;
  setTransferSyntax(dir + "/ts/ts.dcm", "1.2.3.4");
  e = test::inputErrorOf([&] { readVolume(dir + "/ts"); });
  EXPECT_NE(e.find("ts.dcm: DICOM transfer syntax '1.2.3.4' is not a DICOM transfer syntax"),
            std::string::npos)
      << e;
  // The explicit little-endian original still reads after a round trip through the helper.
  fs::create_directories(dir + "/ok");
  writeDicomSlice(dir + "/ok/ok.dcm", 4, 3, 0.0, pixels);
  setTransferSyntax(dir + "/ok/ok.dcm", "1.2.840.10008.1.2.1");
  EXPECT_EQ(readVolume(dir + "/ok")->tree().getValue(openvdb::Coord(3, 2, 0)), 111.0f);
}

TEST(VolumeIo, NrrdByteSkipAndLineSkip) {
  // Untested paths before: `byte skip` N and -1, `line skip` (lines of a vendor header in the
  // data file before the samples).
  const std::string dir = test::tempDir("ct_nrrd_skip");
  const std::vector<float> values = pattern(true, 100.0);
  const std::string body = writeNrrdBody(values, false);
  const std::string header =
      "NRRD0004\ntype: short\ndimension: 3\nsizes: 5 4 3\nendian: little\nencoding: raw\n";
  writeBytes(dir + "/b.raw", "VENDOR" + body);
  writeBytes(dir + "/b.nhdr", header + "byte skip: 6\ndata file: b.raw\n");
  expectGridEquals(readVolume(dir + "/b.nhdr"), values, -32768.0);
  // -1: the samples are the last bytes of the file, whatever precedes them.
  writeBytes(dir + "/e.raw", "a header of any length" + body);
  writeBytes(dir + "/e.nhdr", header + "byte skip: -1\ndata file: e.raw\n");
  expectGridEquals(readVolume(dir + "/e.nhdr"), values, -32768.0);
  // Two text lines, then 2 bytes, then the samples.
  writeBytes(dir + "/l.raw", "line one\nline two\nXY" + body);
  writeBytes(dir + "/l.nhdr", header + "line skip: 2\nbyte skip: 2\ndata file: l.raw\n");
  expectGridEquals(readVolume(dir + "/l.nhdr"), values, -32768.0);
  writeBytes(dir + "/s.nhdr", header + "line skip: 1000\ndata file: l.raw\n");
  EXPECT_NE(test::inputErrorOf([&] { readVolume(dir + "/s.nhdr"); }).find("shorter than its line skip"),
            std::string::npos);
}

TEST(VolumeIoHostile, DicomPaddingValueIsTheBackground) {
  // The background rule: every slice declares the same PixelPaddingValue -> it is the
  // background (samples <= it inactive); a slice without it -> the type's floor.
  const std::string dir = test::tempDir("ct_dicom_padding");
  std::vector<std::uint16_t> pixels(4 * 3);
  for (std::size_t n = 0; n < pixels.size(); ++n) pixels[n] = std::uint16_t(100 * n);
  for (int z = 0; z < 2; ++z) {
    const std::string f = dir + "/s" + std::to_string(z) + ".dcm";
    writeDicomSlice(f, 4, 3, double(z), pixels);
    gdcm::Reader r;
    r.SetFileName(f.c_str());
    ASSERT_TRUE(r.Read());
    gdcm::DataElement pad(gdcm::Tag(0x0028, 0x0120));
    pad.SetVR(gdcm::VR::US);
    const std::uint16_t v = 300;  // little-endian US
    pad.SetByteValue(reinterpret_cast<const char*>(&v), 2);
    r.GetFile().GetDataSet().Replace(pad);
    gdcm::Writer w;
    w.SetFile(r.GetFile());
    w.SetFileName(f.c_str());
    ASSERT_TRUE(w.Write());
  }
  VolumeSummary s;
  auto grid = readVolume(dir, {}, &s);
  EXPECT_EQ(s.background, 300.0);
  // 12 samples 0, 100, ..., 1100 per slice: 8 above 300 in each of the 2 slices.
  EXPECT_EQ(s.active_voxels, 16u);
  EXPECT_FALSE(grid->tree().isValueOn(openvdb::Coord(3, 0, 0)));  // 300: the padding itself
  EXPECT_EQ(grid->tree().getValue(openvdb::Coord(0, 1, 0)), 400.0f);
  // One slice without the padding value: the uint16 floor (0), only the zeros inactive.
  writeDicomSlice(dir + "/s1.dcm", 4, 3, 1.0, pixels);
  grid = readVolume(dir, {}, &s);
  EXPECT_EQ(s.background, 0.0);
  EXPECT_EQ(s.active_voxels, 22u);
}

}  // namespace
}  // namespace vdbscan
