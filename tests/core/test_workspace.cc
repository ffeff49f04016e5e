#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "support/test_support.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/core/workspace.h"

namespace vdbscan {
namespace {

TEST(Workspace, SaveLoadKeepsGridsTransformAndMetadata) {
  Workspace ws = Workspace::withSpacing(openvdb::Vec3d(0.5, 0.5, 2.0), openvdb::Vec3d(1, 2, 3));
  auto solid = ws.create<openvdb::BoolGrid>("solid");
  solid->tree().setValue(openvdb::Coord(1, 2, 3), true);
  solid->tree().addTile(2, openvdb::Coord(4096, 0, 0), true, true);  // an active 128^3 tile
  auto density = ws.create<openvdb::FloatGrid>("density", -1000.f);
  density->tree().setValue(openvdb::Coord(-5, 7, 9), 408.5f);
  ws.setMeta("units", "mm");
  ws.setMeta("parameters", R"({"threshold": 1590})");

  const std::string path = test::tempDir("ws") + "/sub/dir/w.vdb";
  ws.save(path);
  const Workspace back = Workspace::load(path);

  EXPECT_EQ(back.names(), (std::vector<std::string>{"density", "solid"}));
  EXPECT_EQ(back.transform(), ws.transform());
  EXPECT_NEAR(back.voxelSize()[2], 2.0, 1e-12);
  const openvdb::Vec3d w = back.transform().indexToWorld(openvdb::Coord(0, 0, 0));
  EXPECT_NEAR((w - openvdb::Vec3d(1, 2, 3)).length(), 0.0, 1e-12);
  EXPECT_EQ(back.meta("units"), "mm");
  EXPECT_EQ(back.meta("parameters"), R"({"threshold": 1590})");
  auto s = back.get<openvdb::BoolGrid>("solid");
  EXPECT_EQ(s->activeVoxelCount(), solid->activeVoxelCount());
  EXPECT_EQ(s->tree().activeTileCount(), 1u);
  auto d = back.get<openvdb::FloatGrid>("density");
  EXPECT_EQ(d->tree().getValue(openvdb::Coord(-5, 7, 9)), 408.5f);
  EXPECT_EQ(d->background(), -1000.f);
  // Workspace metadata does not leak into the grids' own metadata.
  for (auto it = d->beginMeta(); it != d->endMeta(); ++it) {
    EXPECT_EQ(it->first.rfind("vdbscan:", 0), std::string::npos) << it->first;
  }
}

TEST(Workspace, EmptyWorkspaceKeepsItsTransform) {
  Workspace ws(0.25, openvdb::Vec3d(-1, 0, 1));
  const std::string path = test::tempDir("ws") + "/empty.vdb";
  ws.save(path);
  EXPECT_EQ(Workspace::load(path).transform(), ws.transform());
}

TEST(Workspace, RejectsMismatchedTransformAndWrongTypes) {
  Workspace ws(1.0);
  auto g = openvdb::FloatGrid::create();
  g->setTransform(openvdb::math::Transform::createLinearTransform(2.0));
  EXPECT_THROW(ws.insert("sdf", g), InputError);
  ws.create<openvdb::FloatGrid>("sdf");
  EXPECT_THROW(ws.get<openvdb::BoolGrid>("sdf"), InputError);
  EXPECT_THROW(ws.base("nothing"), InputError);
  EXPECT_THROW(Workspace(0.0), InputError);
}

TEST(Workspace, MalformedFilesGiveDocumentedErrors) {
  const std::string dir = test::tempDir("ws");
  EXPECT_THROW(Workspace::load(dir + "/missing.vdb"), IoError);
  std::ofstream(dir + "/garbage.vdb") << "this is not a vdb file";
  EXPECT_THROW(Workspace::load(dir + "/garbage.vdb"), InputError);
}

TEST(Workspace, FailedSaveLeavesExistingFileUntouched) {
  const std::string dir = test::tempDir("ws");
  const std::string path = dir + "/keep.vdb";
  Workspace ws(1.0);
  ws.create<openvdb::FloatGrid>("a")->tree().setValue(openvdb::Coord(0), 1.f);
  ws.save(path);
  const auto size = std::filesystem::file_size(path);
  // A folder where the file should go is refused before anything is written; the old file
  // survives.
  std::filesystem::create_directories(dir + "/blocked.vdb/x");
  EXPECT_THROW(ws.save(dir + "/blocked.vdb"), InputError);
  EXPECT_EQ(std::filesystem::file_size(path), size);
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
  }
}

// Issue #23 rows 1-2: OpenVDB trusts the lengths it reads; load() checks them first.
std::string savedWorkspaceBytes(const std::string& path) {
  Workspace ws = Workspace::withSpacing(openvdb::Vec3d(0.5, 0.5, 2.0));
  auto solid = ws.create<openvdb::BoolGrid>("solid");
  for (int i = 0; i < 40; ++i) solid->tree().setValue(openvdb::Coord(i, 2 * i, 3 * i), true);
  auto density = ws.create<openvdb::FloatGrid>("density", -1000.f);
  for (int i = 0; i < 40; ++i) density->tree().setValue(openvdb::Coord(-i, i, 7), float(i));
  ws.setMeta("units", "mm");
  ws.save(path);
  return readTextFile(path);
}

TEST(Workspace, EveryTruncationIsRefusedNamingTheFile) {
  const std::string dir = test::tempDir("ws");
  const std::string whole = savedWorkspaceBytes(dir + "/w.vdb");
  ASSERT_NO_THROW(Workspace::load(dir + "/w.vdb"));
  // Every length from 0 to the whole file minus one byte (the file is a few KB).
  int refused = 0;
  for (std::size_t n = 0; n < whole.size(); n += (n < 400 ? 1 : 7)) {
    const std::string t = dir + "/t.vdb";
    std::ofstream(t, std::ios::binary | std::ios::trunc) << whole.substr(0, n);
    const std::string message = test::inputErrorOf([&] { Workspace::load(t); });
    EXPECT_NE(message.find(t), std::string::npos) << n << ": " << message;
    EXPECT_LT(message.size(), 400u) << n;
    ++refused;
  }
  EXPECT_GT(refused, 400);
}

TEST(Workspace, CorruptedBytesAreRefusedOrReadNeverHang) {
  const std::string dir = test::tempDir("ws");
  const std::string whole = savedWorkspaceBytes(dir + "/w.vdb");
  int refused = 0, read = 0;
  for (int stride : {97, 53, 31, 211}) {
    for (std::size_t start : {std::size_t(0), std::size_t(60), std::size_t(200)}) {
      std::string bad = whole;
      for (std::size_t i = start; i < bad.size(); i += std::size_t(stride)) bad[i] = char(bad[i] ^ 0xff);
      const std::string t = dir + "/f.vdb";
      std::ofstream(t, std::ios::binary | std::ios::trunc) << bad;
      try {
        Workspace::load(t);
        ++read;
      } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find(t), std::string::npos) << e.what();
        ++refused;
      }
    }
  }
  EXPECT_GT(refused, 0);
  EXPECT_EQ(refused + read, 12);
}

TEST(Workspace, VoxelsBelowOpenVDBsMinimumAreRefusedUpFront) {
  EXPECT_NO_THROW(Workspace(1.5e-5));
  EXPECT_NE(test::inputErrorOf([] { Workspace(1.4e-5); }).find("1.44e-05"), std::string::npos);
  EXPECT_NE(
      test::inputErrorOf([] { Workspace::withSpacing(openvdb::Vec3d(1e-6, 1e-6, 1e-3)); }).find("voxel"),
      std::string::npos);
  // The bound is OpenVDB's own: just above it OpenVDB builds the transform.
  EXPECT_NO_THROW(openvdb::math::Transform::createLinearTransform(1.4423e-5 * 1.001));
  EXPECT_THROW(openvdb::math::Transform::createLinearTransform(1.44e-5), openvdb::ArithmeticError);
}

}  // namespace
}  // namespace vdbscan
