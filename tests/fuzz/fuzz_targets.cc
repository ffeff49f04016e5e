#include "fuzz/fuzz_targets.h"

#include <gdcmAttribute.h>
#include <gdcmImageWriter.h>
#include <gdcmTrace.h>
#include <unistd.h>
#include <zlib.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/core/memory.h"
#include "vdbscan/geometry/mesh.h"
#include "vdbscan/io/camera_io.h"
#include "vdbscan/io/image_io.h"
#include "vdbscan/io/laser_io.h"
#include "vdbscan/io/mesh_io.h"
#include "vdbscan/io/opencv_calibration.h"
#include "vdbscan/io/volume_io.h"

namespace fs = std::filesystem;

namespace vdbscan::fuzz {
namespace {

/// This process's scratch folder (inputs are files: the readers take paths).
const std::string& scratch() {
  static const std::string dir = [] {
    const fs::path p = fs::temp_directory_path() / ("vdbscan-fuzz-" + std::to_string(::getpid()));
    fs::remove_all(p);
    fs::create_directories(p);
    return p.string();
  }();
  return dir;
}

/// A fresh empty sub-folder of the scratch folder.
std::string freshFolder(const std::string& name) {
  const std::string dir = scratch() + "/" + name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

std::string put(const std::string& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), std::streamsize(bytes.size()));
  return path;
}

std::string put(const std::string& path, const std::uint8_t* data, std::size_t size) {
  return put(path, std::string(reinterpret_cast<const char*>(data), size));
}

/// The parts of `bytes` between kFileSplit markers (at most `most`; the last keeps the rest).
std::vector<std::string> splitFiles(const std::uint8_t* data, std::size_t size, std::size_t most) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  const std::string marker = kFileSplit;
  std::vector<std::string> parts;
  std::size_t p = 0;
  while (parts.size() + 1 < most) {
    const std::size_t q = bytes.find(marker, p);
    if (q == std::string::npos) break;
    parts.push_back(bytes.substr(p, q - p));
    p = q + marker.size();
  }
  parts.push_back(bytes.substr(p));
  return parts;
}

std::string join(const std::vector<std::string>& parts) {
  std::string out;
  for (std::size_t i = 0; i < parts.size(); ++i) out += (i ? kFileSplit : "") + parts[i];
  return out;
}

/// A file written by `write(path)` in the scratch folder, as bytes.
template <typename F>
std::string bytesOf(const std::string& name, F&& write) {
  const std::string path = freshFolder("seed") + "/" + name;
  write(path);
  return readTextFile(path);
}

// ---- meshes ---------------------------------------------------------------------------

Mesh tetrahedron() {
  Mesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  m.triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  return m;
}

template <int Ext>
constexpr const char* meshName() {
  constexpr const char* names[] = {"f.ply", "f.obj", "f.stl", "f.off"};
  return names[Ext];
}

template <int Ext>
void runMesh(const std::uint8_t* data, std::size_t size) {
  parseMesh(std::string(reinterpret_cast<const char*>(data), size), meshName<Ext>());
}

template <int Ext>
std::vector<std::string> meshSeeds() {
  std::vector<std::string> seeds;
  if (Ext != 3) {  // OFF is read only: its seeds are written by hand
    const Mesh m = tetrahedron();
    seeds.push_back(bytesOf(meshName<Ext>(), [&](const std::string& p) { writeMesh(p, m); }));
  }
  if (Ext == 0) {
    seeds.push_back(
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
        "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  } else if (Ext == 1) {
    seeds.push_back("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//1\nf -3 -2 -1\n");
  } else if (Ext == 2) {
    seeds.push_back(
        "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n"
        "endloop\nendfacet\nendsolid t\n");
  } else {
    seeds.push_back("COFF\n3 1 0\n0 0 0 255 0 0 255\n1 0 0 0 255 0 255\n0 1 0 0 0 255 255\n3 0 1 2\n");
    seeds.push_back("OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n4 0 1 2 3\n");
  }
  return seeds;
}

// ---- CT volumes -----------------------------------------------------------------------

/// The fixed raw layouts the first byte chooses from.
RawLayout rawLayout(std::uint8_t selector) {
  RawLayout L;
  switch (selector % 4) {
    case 0:
      L.dims = openvdb::Coord(4, 3, 2);
      L.setType("int16le");
      break;
    case 1:
      L.dims = openvdb::Coord(8, 8, 1);
      L.setType("uint8");
      L.header_bytes = 16;
      break;
    case 2:
      L.dims = openvdb::Coord(2, 2, 2);
      L.setType("float64be");
      break;
    default:
      L.dims = openvdb::Coord(3, 5, 7);
      L.setType("uint32");
      break;
  }
  return L;
}

void runRaw(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return;
  VolumeReadOptions opt;
  opt.format = VolumeFormat::Raw;
  opt.raw = rawLayout(data[0]);
  readVolume(put(freshFolder("raw") + "/v.raw", data + 1, size - 1), opt);
}

std::vector<std::string> rawSeeds() {
  std::vector<std::string> seeds;
  for (std::uint8_t s = 0; s < 4; ++s) {
    const RawLayout L = rawLayout(s);
    std::vector<float> v(std::size_t(L.dims.x()) * L.dims.y() * L.dims.z());
    for (std::size_t n = 0; n < v.size(); ++n) v[n] = float(n % 11);
    const std::string body =
        bytesOf("v.raw", [&](const std::string& p) { writeRawVolume(p, v.data(), L.dims, L.type, L.order); });
    seeds.push_back(std::string(1, char(s)) + std::string(L.header_bytes, 'h') + body);
  }
  return seeds;
}

void runNrrd(const std::uint8_t* data, std::size_t size) {
  readVolume(put(freshFolder("nrrd") + "/v.nrrd", data, size));
}

/// A small int16 NRRD: header lines, then the blank line and the samples when `attached`.
std::string nrrdHeader(const std::string& encoding, const std::string& data_file) {
  return "NRRD0004\n# fuzz seed\ntype: short\ndimension: 3\nsizes: 4 3 2\nendian: little\nencoding: " +
         encoding + "\nspace directions: (0.5,0,0) (0,0.5,0) (0,0,1.25)\nspace origin: (1,2,3)\n" +
         (data_file.empty() ? "" : "data file: " + data_file + "\n");
}

std::string int16Samples() {
  std::string s;
  for (int n = 0; n < 24; ++n) {
    const std::int16_t v = std::int16_t(n * 100 - 1000);
    s += char(v & 0xff);
    s += char((v >> 8) & 0xff);
  }
  return s;
}

std::string gzipOf(const std::string& bytes) {
  const std::string path = freshFolder("gz") + "/g.gz";
  gzFile gz = gzopen(path.c_str(), "wb");
  gzwrite(gz, bytes.data(), unsigned(bytes.size()));
  gzclose(gz);
  return readTextFile(path);
}

std::vector<std::string> nrrdSeeds() {
  openvdb::initialize();
  auto grid = openvdb::FloatGrid::create(0.0f);
  grid->tree().setValue(openvdb::Coord(1, 1, 1), 7.0f);
  grid->setTransform(openvdb::math::Transform::createLinearTransform(0.5));
  return {nrrdHeader("raw", "") + "\n" + int16Samples(), bytesOf("w.nrrd", [&](const std::string& p) {
            writeNrrdVolume(p, *grid, openvdb::Coord(3, 3, 3), SampleType::UInt8);
          })};
}

std::vector<std::string> nrrdGzipSeeds() { return {nrrdHeader("gzip", "") + "\n" + gzipOf(int16Samples())}; }

/// header | data: the header is v.nhdr, the data the file "d.raw" beside it.
void runNrrdDetached(const std::uint8_t* data, std::size_t size) {
  const auto parts = splitFiles(data, size, 2);
  const std::string dir = freshFolder("nhdr");
  put(dir + "/v.nhdr", parts[0]);
  if (parts.size() > 1) put(dir + "/d.raw", parts[1]);
  readVolume(dir + "/v.nhdr");
}

std::vector<std::string> nrrdDetachedSeeds() {
  return {join({nrrdHeader("raw", "d.raw"), int16Samples()}),
          join({nrrdHeader("gzip", "d.raw"), gzipOf(int16Samples())}),
          join({nrrdHeader("raw", "d.raw") + "byte skip: 3\n", "abc" + int16Samples()})};
}

/// slice | slice | ...: the files of one DICOM series folder.
void runDicom(const std::uint8_t* data, std::size_t size) {
  const auto parts = splitFiles(data, size, 4);
  const std::string dir = freshFolder("dicom");
  for (std::size_t i = 0; i < parts.size(); ++i) put(dir + "/s" + std::to_string(i) + ".dcm", parts[i]);
  VolumeReadOptions opt;
  opt.format = VolumeFormat::Dicom;
  readVolume(dir, opt);
}

std::string dicomSlice(double z) {
  gdcm::Trace::WarningOff();  // the writer's notes on defaults it fills in
  return bytesOf("s.dcm", [&](const std::string& path) {
    gdcm::ImageWriter w;
    gdcm::Image& im = w.GetImage();
    im.SetNumberOfDimensions(2);
    im.SetDimension(0, 4);
    im.SetDimension(1, 3);
    im.SetPixelFormat(gdcm::PixelFormat::INT16);
    im.SetPhotometricInterpretation(gdcm::PhotometricInterpretation::MONOCHROME2);
    im.SetTransferSyntax(gdcm::TransferSyntax::ExplicitVRLittleEndian);
    const std::string pixels = int16Samples().substr(0, 24);
    gdcm::DataElement pixel(gdcm::Tag(0x7fe0, 0x0010));
    pixel.SetByteValue(pixels.data(), std::uint32_t(pixels.size()));
    im.SetDataElement(pixel);
    gdcm::DataSet& ds = w.GetFile().GetDataSet();
    gdcm::Attribute<0x0020, 0x0032> ipp = {{0.0, 0.0, z}};
    ds.Replace(ipp.GetAsDataElement());
    gdcm::Attribute<0x0028, 0x0030> spacing = {{0.5, 0.5}};
    ds.Replace(spacing.GetAsDataElement());
    w.SetFileName(path.c_str());
    if (!w.Write()) throw IoError(path + ": cannot write the DICOM seed");
  });
}

std::vector<std::string> dicomSeeds() { return {dicomSlice(0.0), join({dicomSlice(0.0), dicomSlice(2.0)})}; }

/// First byte: 0 = one PNG slice in a folder, 1 = a TIFF file (multi-page stacks), 2 = a
/// folder of two PNG slices (the rest split at the marker).
void runImageStack(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return;
  const std::string dir = freshFolder("stack");
  VolumeReadOptions opt;
  opt.format = VolumeFormat::ImageStack;
  const auto parts = splitFiles(data + 1, size - 1, 2);
  switch (data[0] % 3) {
    case 0:
      put(dir + "/s1.png", parts[0]);
      readVolume(dir, opt);
      break;
    case 1:
      readVolume(put(dir + "/s.tif", data + 1, size - 1), opt);
      break;
    default:
      for (std::size_t i = 0; i < parts.size(); ++i) put(dir + "/s" + std::to_string(i) + ".png", parts[i]);
      readVolume(dir, opt);
      break;
  }
}

std::vector<std::string> imageStackSeeds() {
  cv::Mat slice(6, 5, CV_16UC1);
  for (int y = 0; y < slice.rows; ++y)
    for (int x = 0; x < slice.cols; ++x) slice.at<std::uint16_t>(y, x) = std::uint16_t(x * 1000 + y);
  const std::string png = bytesOf("s.png", [&](const std::string& p) { writeImage(p, slice); });
  std::vector<uchar> tif;
  cv::imencode(".tif", slice, tif);
  return {std::string(1, '\0') + png, std::string(1, '\1') + std::string(tif.begin(), tif.end()),
          std::string(1, '\2') + join({png, png})};
}

// ---- cameras and calibration files ----------------------------------------------------

CameraSet twoCameras() {
  Eigen::Matrix3d K;
  K << 800, 0.5, 320, 0, 810, 240, 0, 0, 1;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() = Eigen::Vector3d(0.1, -0.2, 3.0);
  Camera a(K, pose, 640, 480, {-0.1, 0.01, 0.001, -0.001, 0.0});
  a.setName("view0001");
  pose.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitY()).toRotationMatrix();
  Camera b(K, pose, 640, 480);
  b.setName("view0002");
  return {a, b};
}

void runCamerasJson(const std::uint8_t* data, std::size_t size) {
  const std::string path = put(freshFolder("json") + "/cameras.json", data, size);
  readViews(path);  // readCamerasJson and the view fields
}

std::vector<std::string> camerasJsonSeeds() {
  const CameraSet cams = twoCameras();
  std::vector<View> views(2);
  for (int i = 0; i < 2; ++i) {
    views[i].camera = cams[i];
    views[i].name = cams[i].name();
    views[i].image = "rig";
    views[i].region = cv::Rect(i * 320, 0, 320, 480);
  }
  return {bytesOf("c.json", [&](const std::string& p) { writeCamerasJson(p, cams, "mm"); }),
          bytesOf("v.json", [&](const std::string& p) { writeViews(p, views); })};
}

void runMiddleburyPar(const std::uint8_t* data, std::size_t size) {
  readMiddleburyPar(put(freshFolder("par") + "/dino_par.txt", data, size), 640, 480);
}

std::vector<std::string> middleburyParSeeds() {
  CameraSet cams = twoCameras();
  for (Camera& c : cams) c = Camera(c.K(), c.camFromWorld(), c.width(), c.height());
  for (std::size_t i = 0; i < cams.size(); ++i) cams[i].setName("view000" + std::to_string(i + 1));
  return {bytesOf("d_par.txt", [&](const std::string& p) { writeMiddleburyPar(p, cams); })};
}

void runProjectionMatrices(const std::uint8_t* data, std::size_t size) {
  readProjectionMatrices(put(freshFolder("pm") + "/P.txt", data, size), 640, 480);
}

std::vector<std::string> projectionMatrixSeeds() {
  return {"# two cameras\n800 0 320 0 0 800 240 0 0 0 1 0\n\n810 0.5 330 10\n0 805 250 -5\n0 0 1 2\n"};
}

void runOpenCvYaml(const std::uint8_t* data, std::size_t size) {
  readOpenCvIntrinsics(put(freshFolder("yml") + "/calib.yml", data, size));
}

void runOpenCvXml(const std::uint8_t* data, std::size_t size) {
  readOpenCvIntrinsics(put(freshFolder("xml") + "/calib.xml", data, size));
}

template <bool Xml>
std::vector<std::string> openCvSeeds() {
  OpenCvCalibration c;
  c.camera = twoCameras().front();
  c.board_width = 9;
  c.board_height = 6;
  c.square_size = 25;
  c.camera_names = {"view0001"};
  return {bytesOf(Xml ? "c.xml" : "c.yml", [&](const std::string& p) { writeOpenCvCalibration(p, c); })};
}

// ---- laser logs, point files, Caltech toolbox intrinsics ------------------------------

void runLaserLog(const std::uint8_t* data, std::size_t size) {
  readLaserScan(put(freshFolder("log") + "/000_hokuyo.log", data, size));
}

std::vector<std::string> laserLogSeeds() { return {"1200\n1210\n0\n1225.5\n\n1300\n"}; }

void runPointFile(const std::uint8_t* data, std::size_t size) {
  readPointFile(put(freshFolder("xyz") + "/scan.xyz", data, size));
}

std::vector<std::string> pointFileSeeds() { return {"# scan\n1 2 3\n4.5 -5 6e2 255 0 0\n\n-1 -2 -3\n"}; }

void runBouguet(const std::uint8_t* data, std::size_t size) {
  readBouguetIntrinsics(put(freshFolder("kc") + "/camera_intrinsics.txt", data, size), 640, 480, size % 2);
}

std::vector<std::string> bouguetSeeds() {
  return {
      "K = [ 646.3459 0 312.5318;\n 0 645.6505 244.9611;\n 0 0 1.0000];\n\n"
      "kc = [ -0.0023 ; 0.0420 ; -0.00028 ; 0.00128 ; 0.0 ]';\n",
      "%-- Focal length:\nfc = [ 657.3 ; 657.7 ];\nK = [657.3 0 302.7; 0 657.7 242.3; 0 0 1];\n"};
}

}  // namespace

const std::vector<Target>& targets() {
  static const std::vector<Target> all = {
      {"ply", runMesh<0>, meshSeeds<0>},
      {"obj", runMesh<1>, meshSeeds<1>},
      {"stl", runMesh<2>, meshSeeds<2>},
      {"off", runMesh<3>, meshSeeds<3>},
      {"raw", runRaw, rawSeeds},
      {"nrrd", runNrrd, nrrdSeeds},
      {"nrrd_gzip", runNrrd, nrrdGzipSeeds},
      {"nrrd_detached", runNrrdDetached, nrrdDetachedSeeds},
      {"dicom", runDicom, dicomSeeds},
      {"image_stack", runImageStack, imageStackSeeds},
      {"cameras_json", runCamerasJson, camerasJsonSeeds},
      {"middlebury_par", runMiddleburyPar, middleburyParSeeds},
      {"projection_matrices", runProjectionMatrices, projectionMatrixSeeds},
      {"opencv_yaml", runOpenCvYaml, openCvSeeds<false>},
      {"opencv_xml", runOpenCvXml, openCvSeeds<true>},
      {"laser_log", runLaserLog, laserLogSeeds},
      {"point_file", runPointFile, pointFileSeeds},
      {"bouguet", runBouguet, bouguetSeeds},
  };
  return all;
}

const Target* findTarget(const std::string& name) {
  for (const Target& t : targets())
    if (name == t.name) return &t;
  return nullptr;
}

bool runTarget(const Target& target, const std::uint8_t* data, std::size_t size) {
  ScopedMemoryBudget budget(kFuzzMemoryBudget);
  try {
    target.run(data, size);
    return true;
  } catch (const InputError&) {
  } catch (const IoError&) {
  }
  return false;
}

}  // namespace vdbscan::fuzz
