#include "vdbscan/io/ply_stream.h"

#include <cstring>
#include <filesystem>
#include <vector>

#include "vdbscan/core/error.h"

namespace vdbscan {

namespace {

constexpr std::uint64_t kMaxCount = 9999999999999999999ull;  // 19 digits: the reserved width

template <typename T>
void appendLe(std::vector<unsigned char>& buf, T v) {
  unsigned char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  // The writer's targets are little-endian hosts (x86-64, arm64); big-endian would swap here.
  buf.insert(buf.end(), b, b + sizeof(T));
}

}  // namespace

PlyStreamWriter::PlyStreamWriter(const std::string& path, const PlyStreamOptions& options)
    : path_(path), faces_path_(path + ".faces"), options_(options) {
  out_ = std::fopen(path.c_str(), "wb");
  if (!out_) throw IoError(path + ": cannot open for writing");
  faces_file_ = std::fopen(faces_path_.c_str(), "w+b");
  if (!faces_file_) {
    std::fclose(out_);
    out_ = nullptr;
    throw IoError(faces_path_ + ": cannot open for writing");
  }
  // Room for the longest counts plus a comment line ("comment \n", 9 bytes) that pads the
  // final header to this length.
  const std::string h = header(kMaxCount, kMaxCount) + "comment \n";
  header_size_ = h.size();
  write(out_, h.data(), h.size(), path_);
}

PlyStreamWriter::~PlyStreamWriter() {
  if (out_) std::fclose(out_);
  if (faces_file_) std::fclose(faces_file_);
  std::error_code ec;
  std::filesystem::remove(faces_path_, ec);
}

std::string PlyStreamWriter::header(std::uint64_t vertices, std::uint64_t faces) const {
  const char* real = options_.double_precision ? "double" : "float";
  std::string h = "ply\nformat binary_little_endian 1.0\ncomment written by vdbscan\n";
  h += "element vertex " + std::to_string(vertices) + "\n";
  for (const char* c : {"x", "y", "z"}) h += std::string("property ") + real + " " + c + "\n";
  if (options_.normals) h += "property float nx\nproperty float ny\nproperty float nz\n";
  h += "element face " + std::to_string(faces) + "\n";
  h += "property list uchar int vertex_indices\n";
  h += "end_header\n";
  return h;
}

void PlyStreamWriter::write(std::FILE* f, const void* data, std::size_t n, const std::string& what) {
  if (n > 0 && std::fwrite(data, 1, n, f) != n) throw IoError(what + ": write failed (disk full?)");
}

void PlyStreamWriter::addPart(const Mesh& part) {
  if (finished_) throw Error(path_ + ": PLY stream already finished");
  if (options_.normals && part.normals.size() != part.vertices.size()) {
    throw InputError(path_ + ": PLY stream part without normals");
  }
  const std::uint64_t limit = vertices_ + part.vertices.size();
  std::vector<unsigned char> buf;
  buf.reserve(part.vertices.size() * (options_.double_precision ? 36 : 24));
  for (std::size_t i = 0; i < part.vertices.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      if (options_.double_precision) {
        appendLe(buf, part.vertices[i][k]);
      } else {
        appendLe(buf, static_cast<float>(part.vertices[i][k]));
      }
    }
    if (options_.normals) {
      for (int k = 0; k < 3; ++k) appendLe(buf, part.normals[i][k]);
    }
  }
  write(out_, buf.data(), buf.size(), path_);
  buf.clear();
  auto index = [&](int v) {
    if (v < 0 || std::uint64_t(v) >= limit) {
      throw InputError(path_ + ": PLY stream face index " + std::to_string(v) + " outside the " +
                       std::to_string(limit) + " vertices written so far");
    }
    appendLe(buf, static_cast<std::int32_t>(v));
  };
  for (const auto& t : part.triangles) {
    appendLe(buf, std::uint8_t{3});
    for (int k = 0; k < 3; ++k) index(t[k]);
  }
  for (const auto& q : part.quads) {
    appendLe(buf, std::uint8_t{4});
    for (int k = 0; k < 4; ++k) index(q[k]);
  }
  write(faces_file_, buf.data(), buf.size(), faces_path_);
  vertices_ = limit;
  triangles_ += part.triangles.size();
  quads_ += part.quads.size();
  faces_ += part.triangles.size() + part.quads.size();
}

void PlyStreamWriter::finish() {
  if (finished_) return;
  if (std::fflush(faces_file_) != 0 || std::fseek(faces_file_, 0, SEEK_SET) != 0)
    throw IoError(faces_path_ + ": cannot read back");
  std::vector<char> chunk(1 << 20);
  std::size_t n = 0;
  while ((n = std::fread(chunk.data(), 1, chunk.size(), faces_file_)) > 0)
    write(out_, chunk.data(), n, path_);
  if (std::ferror(faces_file_)) throw IoError(faces_path_ + ": read failed");
  // The final header, padded to the reserved length with a comment line.
  std::string h = header(vertices_, faces_);
  const std::size_t room = header_size_ - h.size();  // >= 9: the reserved comment line
  const std::string pad = "comment " + std::string(room - 9, ' ') + "\n";
  h.insert(h.find("element vertex"), pad);
  if (std::fseek(out_, 0, SEEK_SET) != 0) throw IoError(path_ + ": cannot seek to the header");
  write(out_, h.data(), h.size(), path_);
  if (std::fclose(out_) != 0) {
    out_ = nullptr;
    throw IoError(path_ + ": write failed (disk full?)");
  }
  out_ = nullptr;
  finished_ = true;
}

}  // namespace vdbscan
